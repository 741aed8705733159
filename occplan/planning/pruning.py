"""Dropping configurations in the race (docs/planner.md, step 3): the paired comparison on common
random numbers, and the clearly infeasible and dominated at screening and after refining.

Every comparison is paired (run r of every configuration sees the same world): `paired_better`
tests the mean of the per-run differences, which removes the run-to-run variation that two
configurations share.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from occplan.engine.stats import t_interval
from occplan.planning.configuration import Configuration
from occplan.planning.evaluate import Samples
from occplan.planning.status import Status
from occplan.prior_spec import PriorSpec

__all__ = ["best_camera_set", "paired_better", "prune_refined", "prune_screened"]


def paired_better(a: Samples, b: Samples, confidence: float) -> bool:
    """True when `a` has clearly lower RMSE_tr than `b` on the same seeds: the one-sided upper
    confidence bound of mean(a_r - b_r) over common runs is below 0. A difference can be negative,
    so this is the symmetric Student-t bound on the per-run differences (`signed=True`), not the
    log-scale interval of an error."""
    n = min(a.runs, b.runs)
    if n < 2:
        return False
    d = np.asarray(a.rmse_tr[:n]) - np.asarray(b.rmse_tr[:n])
    return t_interval(d, confidence, two_sided=False, signed=True).upper < 0


def prune_screened(
    configs: Sequence[Configuration],
    target: float,
    confidence: float,
    slack: float = 0.0,
    no_worse: Callable[[Samples, Samples], bool] | None = None,
    misses: Callable[[Samples], list[str]] | None = None,
) -> None:
    """Mark configurations clearly infeasible (lower bound above target x (1 + slack), or with
    `misses` (`Judge.clearly_missed`) clearly missing another requirement) or dominated (one
    costing no more is clearly better on the same seeds and, with `no_worse` (`Race.no_worse`),
    no worse by any other requirement)."""
    live = [c for c in configs if c.screen]
    for c in live:
        s = next(iter(c.screen.values()))
        missed = misses(s) if misses is not None else []
        if s.bounds(confidence)[0] > target * (1.0 + slack):
            c.advance(Status.INFEASIBLE, "screening: lower confidence bound above the target")
        elif missed:
            c.advance(Status.INFEASIBLE, "screening: clearly misses " + ", ".join(missed))
    by_cost = sorted(live, key=lambda c: (c.cost, c.worst_mean()))
    for b in by_cost:
        if b.status is not Status.SCREENED:
            continue
        sb = next(iter(b.screen.values()))
        for a in by_cost:
            if a is b or a.cost > b.cost or not b.may_be_dominated_by(a):
                continue
            sa = next(iter(a.screen.values()))
            if paired_better(sa, sb, confidence) and (no_worse is None or no_worse(sa, sb)):
                b.dominate(a, f"screening: {a.label} costs no more and is better")
                break


def prune_refined(
    configs: Sequence[Configuration],
    confidence: float,
    no_worse: Callable[[Samples, Samples], bool] | None = None,
) -> None:
    """Mark a refined configuration dominated when another refined one costing no more is clearly
    better on the same seeds at every crowd size (paired upper bound of the difference below 0): if
    it met the target, so would the other, at no more cost, so it needs no more runs."""
    refined = [c for c in configs if c.refined and c.status is not Status.DOMINATED]
    for b in refined:
        for a in refined:
            if a is b or a.cost > b.cost or a.status is Status.DOMINATED:
                continue
            if not b.may_be_dominated_by(a):
                continue
            if all(
                m in a.refined
                and paired_better(a.refined[m], s, confidence)
                and (no_worse is None or no_worse(a.refined[m], s))
                for m, s in b.refined.items()
            ):
                b.dominate(a, f"refined: {a.label} costs no more and is better")
                break


def best_camera_set(screened: Sequence[Configuration], m: int) -> tuple[str, ...]:
    """The camera set with the lowest mean screened RMSE_tr over the prior modes screened for every
    camera set of the group (the predicted RMSE breaks ties and decides when none is common)."""
    modes: dict[tuple[str, ...], dict[PriorSpec, float]] = {}
    pred: dict[tuple[str, ...], float] = {}
    for c in screened:
        modes.setdefault(c.mounts, {})[c.prior.spec] = c.screen[m].mean
        pred[c.mounts] = c.cameras.predicted_rmse
    common = set.intersection(*(set(v) for v in modes.values()))

    def score(k: tuple[str, ...]) -> tuple[float, float, tuple[str, ...]]:
        s = float(np.mean([modes[k][p] for p in sorted(common, key=str)])) if common else 0.0
        return (s, pred[k], k)

    return min(modes, key=score)
