"""How numbers read in every face of occplan (terminal, Markdown, HTML, CSV headlines): one
formatter for measured values, one for intervals and one for money."""

from __future__ import annotations

import math

__all__ = [
    "INTERVAL_DASH",
    "NO_CURRENCY",
    "cost_header",
    "format_cost",
    "format_interval",
    "format_money",
    "format_number",
    "plural",
]

#: What a room's costs say when they give no currency (`costs.currency` absent or "unit").
NO_CURRENCY = "(no currency given)"
_UNITLESS = {"", "unit", "units"}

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


def format_money(x: float, currency: str, signed: bool = False) -> str:
    """A cost with its currency, `65,250 EUR`; a room without a currency: `6 (no currency given)`."""
    unit = NO_CURRENCY if currency.strip().lower() in _UNITLESS else currency
    return f"{format_cost(x, signed)} {unit}"


def cost_header(currency: str) -> str:
    """A table's cost column heading: `cost (EUR)`, or `cost` when the room gives no currency."""
    return "cost" if currency.strip().lower() in _UNITLESS else f"cost ({currency})"


def plural(n: int, noun: str, nouns: str | None = None) -> str:
    """`1 configuration`, `2 configurations` (`nouns` for an irregular plural)."""
    return f"{n} {noun if n == 1 else (nouns or noun + 's')}"
