"""Reopening in the race (docs/planner.md, step 3): a configuration dropped as dominated, at
screening or after refining, by one that later fails (misses the target when refined, or is
clearly infeasible) goes back into the race, so the race never loses a configuration on the word
of one that failed.

Domination says "if this one met the target, so would the other, at no more cost"; once the other
is shown not to meet it, that argument is gone (short screening runs can rank two configurations
the other way round from the full-length runs). The reopened configuration gets back the state it
had (screened, or refined with its runs kept) and is raced again in order of cost; it is reopened
at most once per dominator (`Configuration.may_be_dominated_by`), so the race cannot loop.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol

from occplan.planning.configuration import Configuration
from occplan.planning.requirements_check import Judge
from occplan.planning.status import Status

__all__ = ["RaceView", "failure", "reopen_dominated"]


class RaceView(Protocol):
    """What reopening reads of `planning.race.Race`: the question and its judges."""

    target: float
    confidence: float
    judge: Judge | None

    def decided(self, c: Configuration) -> bool: ...

    @property
    def survives(self) -> object: ...


def failure(race: RaceView, a: Configuration) -> str | None:
    """Why `a` failed, worded for a note ("misses the target", ...), or None while it has not:
    clearly infeasible at screening, or refined and decided with RMSE_tr's upper bound above the
    target, or missing another required simulated or geometric value, or (where the race checked
    it) a requirement with one camera out."""
    if a.status is Status.INFEASIBLE:
        return "is clearly infeasible at screening"
    if not a.refined or not race.decided(a):
        return None
    if not a.meets(race.target, race.confidence):
        return "misses the target"
    j = race.judge
    if j is not None and j.extra:
        missed = j.failures(a.mounts, a.refined)
        if missed:
            return "misses " + ", ".join(missed)
    known = getattr(race.survives, "known", None)
    if known is not None and known(a) is False:
        return "misses a requirement with one camera out"
    return None


def reopen_dominated(
    race: RaceView,
    configs: Sequence[Configuration],
    pool: list[Configuration],
    say: Callable[[str], None],
) -> list[Configuration]:
    """Reopen every configuration of `configs` dominated by one that has failed (`failure`): back to
    its state before (a screened one becomes a finalist again), added to the race's `pool`, which
    is then put in order of cost again. Returns the reopened, cheapest first."""
    again = []
    for b in configs:
        a = b.dominated_by
        if b.status is not Status.DOMINATED or a is None:
            continue
        why = failure(race, a)
        if why is None:
            continue
        b.reopen(f"reopened: {a.label}, which dominated it, {why}")
        if b.status is Status.SCREENED:
            b.advance(Status.FINALIST)
        again.append(b)
    if not again:
        return []
    known = {id(c) for c in pool}
    pool.extend(c for c in again if id(c) not in known)
    pool.sort(key=lambda c: c.cost)  # stable: the race's order among equal costs is kept
    again.sort(key=lambda c: c.cost)
    say(
        f"reopening {len(again)} configurations dominated by one that failed, from cost "
        f"{again[0].cost:g}"
    )
    return again
