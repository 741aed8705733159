"""Statistics over runs: the one confidence interval of a mean over runs, and where a curve leaves
a target.

Both the planner (one-sided bounds at its confidence, its paired comparisons, the paper's 95%
intervals) and the paper's figures use `t_interval`, so every interval in a report is computed the
same way. An error (RMSE_tr, RMSE_occ) cannot be negative, and neither can its interval: its
Student-t interval is taken on the log scale of the mean (docs/experiments.md, "Intervals over
runs", says why and how well it covers). A paired difference of two configurations' errors can be
negative and keeps the plain symmetric t-interval (`signed=True`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable, Sequence
from typing import NamedTuple

import numpy as np

__all__ = ["Interval", "largest_meeting", "t_interval"]


class Interval(NamedTuple):
    """A mean over runs and a confidence interval of it."""

    mean: float
    lower: float
    upper: float

    @property
    def bounds(self) -> tuple[float, float]:
        return (self.lower, self.upper)


def t_interval(
    values: Iterable[float | None],
    confidence: float = 0.95,
    *,
    two_sided: bool = True,
    signed: bool = False,
) -> Interval:
    """Confidence interval of the mean of `values` over runs (None entries are skipped).

    Two-sided at `confidence` (the t quantile q = (1 + c) / 2 on each side), or with
    `two_sided=False` the one-sided lower and upper bounds at level c (q = c). With n values, mean
    m and sample standard deviation s:

    - an error (the default; every value >= 0, else ValueError): m x exp(±t_q(n - 1) s / (m sqrt n)),
      the Student-t interval of log m with the delta-method standard error s / (m sqrt n). Never
      below zero; first-order equal to the symmetric interval when s / (m sqrt n) is small. The
      mean stays the arithmetic mean (the paper's "average RMSE over runs").
    - `signed=True` (a paired difference, which can be negative): m ± t_q(n - 1) s / sqrt n.

    No value gives NaN everywhere. A single run gives an unbounded interval: [0, inf) for an
    error, (-inf, inf) for a signed quantity."""
    x = np.asarray([v for v in values if v is not None], dtype=float)
    if not signed and np.any(x < 0):
        raise ValueError("t_interval: an error cannot be negative (pass signed=True)")
    if len(x) == 0:
        return Interval(math.nan, math.nan, math.nan)
    m = float(np.mean(x))
    if len(x) < 2:
        return Interval(m, -math.inf if signed else 0.0, math.inf)
    q = (1.0 + confidence) / 2.0 if two_sided else confidence
    half = _t_quantile(q, len(x) - 1) * float(np.std(x, ddof=1)) / math.sqrt(len(x))
    if signed:
        return Interval(m, m - half, m + half)
    if m == 0.0:  # every run exactly 0
        return Interval(m, 0.0, 0.0)
    a = half / m
    factor = math.exp(a) if a < 700.0 else math.inf  # exp(700) is near the largest float
    return Interval(m, m / factor, m * factor)


@functools.cache
def _t_quantile(q: float, dof: int) -> float:
    """Student-t quantile (scipy's `t.ppf` costs about 0.3 ms a call; a plan asks for a handful of
    (q, dof) pairs thousands of times)."""
    from scipy import special  # scipy.stats is 3x heavier to import; stdtrit is its t.ppf

    return float(special.stdtrit(dof, q))


def largest_meeting(points: Sequence[tuple[float, float]], target: float) -> float | None:
    """Largest x such that the piecewise-linear curve through `points` (sorted by x) stays at or
    below `target` on [x_0, x]: the RMSE_occ a camera count can afford (Fig. 11). None when the
    curve starts above the target; the last x when it never leaves it."""
    if not points:
        return None
    x0, y0 = points[0]
    if y0 > target:
        return None
    for (xa, ya), (xb, yb) in zip(points, points[1:], strict=False):
        if yb > target:
            if yb == ya:
                return xa
            return xa + (target - ya) * (xb - xa) / (yb - ya)
    return points[-1][0]
