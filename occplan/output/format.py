"""How numbers read in every face of occplan (terminal, Markdown, HTML, CSV headlines): one
formatter for measured values and one for money."""

from __future__ import annotations

import math

__all__ = ["format_cost", "format_number"]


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


def format_cost(x: float, signed: bool = False) -> str:
    """A cost as a facility engineer writes it: 65,250 or 4.2 (never 6.525e+04); `signed` adds +."""
    if not math.isfinite(x):
        return str(x)
    sign = "+" if signed else ""
    if abs(x) >= 1000:
        return f"{x:{sign},.2f}".rstrip("0").rstrip(".")
    return f"{x:{sign}.4g}"
