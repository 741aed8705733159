"""The one interval of a mean over runs and the largest RMSE_occ meeting a target (engine.stats).

An error over runs (RMSE_tr) cannot be negative, nor can its interval: `t_interval` is the
Student-t interval of the log of the mean. These tests check what a user relies on: the stated
share of intervals holds the true mean for error-like distributions, no bound is ever negative,
one run gives an unbounded interval, and a paired difference (which can be negative) keeps the
symmetric t-interval.
"""

from __future__ import annotations

import csv
import io
import math

import numpy as np
import pytest
from engine_fakes import FakeResult
from rich.console import Console
from scipy import stats

from occplan.engine.stats import largest_meeting, t_interval
from occplan.engine.sweep import Sweep, run_sweep

#: Per-run RMSE-like samples with a known mean: sqrt(chi2_k / k) is the RMS of k standard normal
#: errors (k = 1 is |error|: a heavy right tail); a lognormal with sigma 0.3.
SHAPES = {
    "chi1": (lambda rng, n: np.sqrt(rng.chisquare(1, n)), math.sqrt(2 / math.pi)),
    "chi3": (
        lambda rng, n: np.sqrt(rng.chisquare(3, n) / 3),
        math.sqrt(2 / 3) * math.gamma(2.0) / math.gamma(1.5),
    ),
    "chi10": (
        lambda rng, n: np.sqrt(rng.chisquare(10, n) / 10),
        math.sqrt(2 / 10) * math.gamma(5.5) / math.gamma(5.0),
    ),
    "lognormal0.3": (lambda rng, n: rng.lognormal(0.0, 0.3, n), math.exp(0.3**2 / 2)),
}


@pytest.mark.parametrize(
    ("shape", "n"), [("chi1", 3), ("chi3", 5), ("chi10", 3), ("lognormal0.3", 4)]
)
def test_intervals_hold_the_true_mean_rmse_at_the_stated_rate_and_never_go_below_zero(shape, n):
    """In 2000 repeated samples of n runs: the two-sided 95% interval holds the true mean in
    95% ± 1.5% of them, the planner's one-sided 95% upper bound lies above it in at least 93%,
    and no bound is ever negative. (The symmetric t-interval holds it in 92% for chi1, n = 3, and
    its lower bound is negative in most samples of three runs.)"""
    draw, truth = SHAPES[shape]
    rng = np.random.default_rng(11)
    two, up, lowest = [], [], math.inf
    for _ in range(2000):
        x = draw(rng, n)
        lo, hi = t_interval(x, 0.95).bounds
        two.append(lo <= truth <= hi)
        up.append(truth <= t_interval(x, 0.95, two_sided=False).upper)
        lowest = min(lowest, lo, t_interval(x, 0.95, two_sided=False).lower)
    assert np.mean(two) == pytest.approx(0.95, abs=0.015)
    assert np.mean(up) >= 0.93
    assert lowest >= 0.0


def test_a_large_spread_gives_a_positive_lower_bound_and_keeps_the_mean():
    """Runs 1, 2 and 12 (one lost track): the symmetric interval was -9.2 to 19.2."""
    got = t_interval([1.0, 2.0, 12.0])
    assert got.mean == 5.0  # the paper's average RMSE over runs, unchanged
    assert 0.0 < got.lower < 1.0 < 12.0 < got.upper
    # the log of the mean, with its delta-method standard error s / (m sqrt n), is Student t
    se = np.std([1.0, 2.0, 12.0], ddof=1) / math.sqrt(3) / 5.0
    lo, hi = stats.t.interval(0.95, 2, loc=math.log(5.0), scale=se)
    assert got.bounds == pytest.approx((math.exp(lo), math.exp(hi)), rel=1e-12)


def spread_run(room, mounts, n_occluders, prior, steps, seed, settings, **world) -> FakeResult:
    """Per-run RMSE_tr spread over two orders of magnitude (a tracker that sometimes loses the
    person), otherwise a fixed result."""
    rmse = float(np.exp(np.random.default_rng(seed).normal(1.0, 1.5)))
    return FakeResult(rmse, 1.0, 21.0, 0, {}, 0.0, 0.0)


def test_a_sweep_of_widely_spread_runs_never_reports_a_negative_bound(paper_sim, tmp_path):
    """Summaries, sweep.csv (separate lo/hi columns, numbers) and the sweep's terminal table: no
    negative bound, and the interval printed `lo–hi` with an en dash."""
    from occplan.cli.experiment_commands import summary_table, write_summaries

    sw = Sweep(paper_sim, (("c1", "c5"), ("c3", "c7")), ("none", "perfect"), (10,), runs=3)
    result = run_sweep(
        paper_sim, sw.configs(), workers=1, run_fn=spread_run, result_type=FakeResult
    )
    summaries = result.summaries()
    symmetric = [np.mean(s.rmse_tr_runs) - 4.303 * stats.sem(s.rmse_tr_runs) for s in summaries]
    assert min(symmetric) < 0  # the old interval ran below zero on these runs
    for s in summaries:
        lo, hi = s.rmse_tr_ci95
        assert 0.0 < lo <= s.rmse_tr <= hi and s.rmse_tr == pytest.approx(np.mean(s.rmse_tr_runs))
    write_summaries(tmp_path, paper_sim, result, {})
    with (tmp_path / "sweep.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(summaries)
    assert all(0.0 < float(r["rmse_tr_ci95_lo"]) <= float(r["rmse_tr_ci95_hi"]) for r in rows)
    out = io.StringIO()
    Console(file=out, width=200).print(summary_table(paper_sim, summaries, "sweep"))
    text = out.getvalue()
    for s in summaries:
        assert f"{s.rmse_tr_ci95[0]:.2f}\u2013{s.rmse_tr_ci95[1]:.2f}" in text
    assert "±" not in text


def test_a_tight_sample_gives_about_the_symmetric_interval():
    """When the spread is small against the mean, the interval is the usual one to first order."""
    x = [10.0, 10.1, 9.9, 10.05, 9.95]
    sym = stats.t.interval(0.95, 4, loc=np.mean(x), scale=stats.sem(x))
    assert t_interval(x).bounds == pytest.approx(sym, rel=2e-4)


def test_a_paired_difference_keeps_scipys_symmetric_student_t_interval():
    d = [-0.4, 0.3, -0.9, -0.2, 0.1]
    got = t_interval(d, 0.95, signed=True)
    lo, hi = stats.t.interval(0.95, len(d) - 1, loc=np.mean(d), scale=stats.sem(d))
    assert got.mean == pytest.approx(np.mean(d))
    assert got.bounds == pytest.approx((lo, hi), rel=1e-12)
    up = t_interval(d, 0.9, two_sided=False, signed=True).upper
    assert up == pytest.approx(np.mean(d) + stats.t.ppf(0.9, 4) * stats.sem(d), rel=1e-12)
    with pytest.raises(ValueError, match="negative"):
        t_interval(d)  # an error is never negative: a difference must say it is signed


def test_one_sided_bound_of_a_difference_holds_the_stated_share_in_repeated_samples():
    """The upper one-sided 90% bound of a normal difference lies above its mean in about 90%."""
    rng = np.random.default_rng(3)
    above = [
        t_interval(rng.normal(-1.0, 2.0, 4), 0.9, two_sided=False, signed=True).upper > -1.0
        for _ in range(4000)
    ]
    assert np.mean(above) == pytest.approx(0.9, abs=0.015)


def test_too_few_runs_give_an_honest_interval():
    assert t_interval([2.0]) == (2.0, 0.0, math.inf)  # an error: anything from 0 up
    assert t_interval([2.0], signed=True) == (2.0, -math.inf, math.inf)
    assert all(math.isnan(v) for v in t_interval([]))
    assert t_interval([None, 1.0, 3.0]).mean == 2.0
    assert t_interval([0.0, 0.0]) == (0.0, 0.0, 0.0)
    assert t_interval([1.0, 3.0], 1 - 1e-15).bounds == (0.0, math.inf)  # no overflow error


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


def _study_shapes():
    """Error-like per-run distributions with known means (the study's rows)."""
    shapes = dict(SHAPES)
    for sigma in (0.5, 1.0):
        shapes[f"lognormal{sigma}"] = (
            lambda rng, n, s=sigma: rng.lognormal(0.0, s, n),
            math.exp(sigma**2 / 2),
        )
    shapes["lost 1 in 5"] = (  # a lost track quadruples a run's error
        lambda rng, n: np.where(rng.random(n) < 0.2, 4.0, 1.0) * rng.lognormal(0.0, 0.2, n),
        1.6 * math.exp(0.02),
    )
    return shapes


@pytest.mark.slow
def test_coverage_study_of_the_interval_against_the_alternatives():
    """The table of docs/experiments.md ("Intervals over runs"): in 4000 samples of n runs, the
    share of two-sided 95% intervals holding the true mean and of one-sided 95% upper bounds above
    it, for this interval (log of the mean), the symmetric t-interval, and the square root of a
    t-interval on the mean squared error (its truth: the root of the mean MSE). Printed with -s;
    asserts the interval is never below zero and covers at least as well as the symmetric one."""
    rows = []
    for name, (draw, truth) in _study_shapes().items():
        for n in (3, 5, 10):
            rng = np.random.default_rng(5)
            samples = [draw(rng, n) for _ in range(4000)]
            big = draw(np.random.default_rng(6), 2_000_000)
            root_msq = math.sqrt(float(np.mean(big**2)))
            hits = np.zeros(5)
            negative = 0
            for x in samples:
                ours = t_interval(x, 0.95)
                sym = t_interval(x, 0.95, signed=True)
                msq = t_interval(x**2, 0.95, signed=True)
                hits += [
                    ours.lower <= truth <= ours.upper,
                    sym.lower <= truth <= sym.upper,
                    math.sqrt(max(msq.lower, 0.0)) <= root_msq <= math.sqrt(msq.upper),
                    truth <= t_interval(x, 0.95, two_sided=False).upper,
                    truth <= t_interval(x, 0.95, two_sided=False, signed=True).upper,
                ]
                negative += sym.lower < 0
                assert ours.lower >= 0.0
            share = hits / len(samples)
            rows.append((name, n, *share[:5], negative / len(samples)))
            assert share[0] >= share[1] - 0.01 and share[3] >= share[4] - 0.01
    print(
        "\n| per-run RMSE | runs | log-mean | symmetric t | sqrt(MSE t) | upper: log-mean | "
        "upper: symmetric | symmetric lower < 0 |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | " + " | ".join(f"{v:.3f}" for v in r[2:]) + " |")
