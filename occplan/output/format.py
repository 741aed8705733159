"""How numbers read in every face of occplan (terminal, Markdown, HTML, CSV headlines): one
formatter for measured values, one for intervals and one for money."""

from __future__ import annotations

import math

__all__ = ["INTERVAL_DASH", "format_cost", "format_interval", "format_number"]

#: Between the bounds of an interval, in every face: an en dash (`2.07–2.67`).
INTERVAL_DASH = "\u2013"


def format_number(
    x: float | None,
    digits: int = 3,
    *,
    fixed: bool = False,
    missing: str = "n/a",
    show_inf: bool = False,
) -> str:
    """A measured value: `digits` significant digits (`fixed=True`: `digits` decimals); `missing`
    for None, NaN and ±inf (with `show_inf`, ±inf print as `inf` / `-inf`)."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return missing
    if isinstance(x, float) and math.isinf(x):
        return ("inf" if x > 0 else "-inf") if show_inf else missing
    return f"{x:.{digits}f}" if fixed else f"{x:.{digits}g}"


def format_interval(
    lo: float | None,
    hi: float | None,
    digits: int = 3,
    *,
    fixed: bool = False,
    missing: str = "n/a",
) -> str:
    """A confidence interval as `2.07–2.67` (bounds by `format_number`, an en dash between; an
    unbounded side prints `inf`); `missing` when a bound is None or NaN (no runs)."""
    if lo is None or hi is None or math.isnan(lo) or math.isnan(hi):
        return missing
    a = format_number(lo, digits, fixed=fixed, show_inf=True)
    b = format_number(hi, digits, fixed=fixed, show_inf=True)
    return f"{a}{INTERVAL_DASH}{b}"


def format_cost(x: float, signed: bool = False) -> str:
    """A cost as a facility engineer writes it: 65,250 or 4.2 (never 6.525e+04); `signed` adds +."""
    if not math.isfinite(x):
        return str(x)
    sign = "+" if signed else ""
    if abs(x) >= 1000:
        return f"{x:{sign},.2f}".rstrip("0").rstrip(".")
    return f"{x:{sign}.4g}"
