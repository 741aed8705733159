"""Statistics over runs: the one Student-t interval of a mean, and where a curve leaves a target.

Both the planner (one-sided bounds at its confidence, the paper's 95% intervals) and the paper's
figures use these, so every interval in a report is computed the same way.
"""

from __future__ import annotations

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
    values: Iterable[float | None], confidence: float = 0.95, *, two_sided: bool = True
) -> Interval:
    """Student-t confidence interval of the mean of `values` (None entries are skipped).

    Two-sided at `confidence` (quantile (1 + c) / 2 on each side), or with `two_sided=False` the
    one-sided bounds at level c (quantile c): mean ± t_q(n - 1) s / sqrt(n), s the sample standard
    deviation. No value gives NaN everywhere; a single run an infinite interval."""
    x = np.asarray([v for v in values if v is not None], dtype=float)
    if len(x) == 0:
        return Interval(math.nan, math.nan, math.nan)
    m = float(np.mean(x))
    if len(x) < 2:
        return Interval(m, -math.inf, math.inf)
    from scipy import stats  # heavy (about 0.5 s to import): only when an interval is asked for

    q = (1.0 + confidence) / 2.0 if two_sided else confidence
    half = float(stats.t.ppf(q, len(x) - 1) * np.std(x, ddof=1) / math.sqrt(len(x)))
    return Interval(m, m - half, m + half)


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
