"""The one t-interval and the largest RMSE_occ meeting a target (engine.stats)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from occplan.engine.stats import largest_meeting, t_interval


def test_two_sided_interval_is_scipys_student_t_interval():
    x = [2.1, 2.9, 2.4, 3.3, 2.0]
    got = t_interval(x, 0.95)
    lo, hi = stats.t.interval(0.95, len(x) - 1, loc=np.mean(x), scale=stats.sem(x))
    assert got.mean == pytest.approx(np.mean(x))
    assert got.bounds == pytest.approx((lo, hi), rel=1e-12)


def test_one_sided_bound_holds_the_stated_share_of_means_in_repeated_samples():
    """The upper one-sided 90% bound lies above the true mean in about 90% of samples."""
    rng = np.random.default_rng(3)
    above = [
        t_interval(rng.normal(5.0, 2.0, 4), 0.9, two_sided=False).upper > 5.0 for _ in range(4000)
    ]
    assert np.mean(above) == pytest.approx(0.9, abs=0.015)


def test_too_few_runs_give_an_honest_interval():
    assert t_interval([2.0]) == (2.0, -math.inf, math.inf)
    assert all(math.isnan(v) for v in t_interval([]))
    assert t_interval([None, 1.0, 3.0]).mean == 2.0


@pytest.mark.parametrize(
    ("points", "target", "expected"),
    [
        ([(0.0, 1.0), (4.0, 3.0), (8.0, 5.0)], 4.0, 6.0),  # crosses between the 2nd and 3rd point
        ([(0.0, 1.0), (4.0, 3.0)], 9.0, 4.0),  # never leaves the target: the last x
        ([(0.0, 5.0), (4.0, 6.0)], 4.0, None),  # even perfect priors miss it
        ([(0.0, 1.0), (2.0, 5.0), (4.0, 1.0)], 3.0, 1.0),  # the first crossing counts
    ],
)
def test_largest_meeting_is_where_the_curve_first_leaves_the_target(points, target, expected):
    assert largest_meeting(points, target) == expected
