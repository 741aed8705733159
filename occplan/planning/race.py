"""Step 3 of docs/planner.md, racing: screen every configuration with short runs, drop the clearly
infeasible and the dominated, refine the rest in order of cost, tighten the recommendation.

Every comparison is paired on common random numbers (run r of every configuration sees the same
world): `paired_better` tests the mean of the per-run differences, which removes the run-to-run
variation that two configurations share.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

from occplan.engine.fidelity import PlannerEffort
from occplan.model.room import Room
from occplan.planning.configuration import Configuration
from occplan.planning.evaluate import EvalRequest, Evaluator, Samples
from occplan.planning.pruning import (
    best_camera_set,
    paired_better,
    prune_refined,
    prune_screened,
)
from occplan.planning.reopen import reopen_dominated
from occplan.planning.requirements_check import Judge
from occplan.planning.status import Status
from occplan.prior_spec import PriorMode

__all__ = [
    "PERFECT_SETTLING_RUNS",
    "UNDECIDED_CAP",
    "LossJudge",
    "Race",
    "best_achievable",
    "cheapest_meeting",
    "paired_better",
    "prune_refined",
    "prune_screened",
    "race_by_cost",
    "judge_neighbour",
    "run_race",
    "screen_by_camera_count",
]

_EXTREMES = (PriorMode.NONE, PriorMode.PERFECT)
#: `race_by_cost` stops after this many batches of configurations undecided at their max runs.
UNDECIDED_CAP = 1
#: Screening runs, as a multiple of the fidelity's, that perfect priors get before the other prior
#: modes of their camera set are screened, when their mean misses the target (`_settle_perfect`).
PERFECT_SETTLING_RUNS = 2
Say = Callable[[str], None]


class LossJudge(Protocol):
    """`survive_camera_loss` (`planning.camera_loss.LossCheck`): calling it on a configuration
    says whether it meets the requirements with any one camera out; `known` is that answer when it
    was computed for the configuration's current runs, else None."""

    def __call__(self, c: Configuration) -> bool: ...

    def known(self, c: Configuration) -> bool | None: ...


@dataclass
class Race:
    """One planning race: the room, the evaluator, the effort, and the question (target RMSE_tr,
    confidence, crowd sizes). `screen` and `refine` never ask for the same runs twice.

    `judge` (issue 14) judges the requirements beyond RMSE_tr (None, or one with nothing more
    required: today's race exactly); `survives(c)` says whether c meets them with any one camera
    out (None: not required; `planning.camera_loss.LossCheck`)."""

    room: Room
    evaluator: Evaluator
    effort: PlannerEffort
    confidence: float
    target: float
    levels: tuple[int, ...]
    judge: Judge | None = None
    survives: LossJudge | None = field(default=None, repr=False)
    #: The requirements left undecided when `race_by_cost` stopped at its cap (`UNDECIDED_CAP`).
    stalled: tuple[str, ...] = field(default=(), init=False)

    def meets(self, c: Configuration) -> bool:
        """c meets every requirement: RMSE_tr by its upper bound at every crowd size (refined runs),
        then each other requirement by its own bound, then (if asked) any one camera lost."""
        if not c.meets(self.target, self.confidence):
            return False
        j = self.judge
        if j is not None and j.extra:
            if not (j.geometric_ok(c.mounts) and j.simulated_ok(c.refined)):
                return False
        return self.survives is None or self.survives(c)

    def screened_ok(self, c: Configuration, m: int) -> bool:
        """c's screening runs clearly meet the simulated requirements (the cost cut of screening)."""
        if c.screen[m].bounds(self.confidence)[1] > self.target:
            return False
        j = self.judge
        return j is None or not j.extra or j.simulated_ok({m: c.screen[m]})

    def screen(self, configs: Sequence[Configuration]) -> None:
        """Screening runs at the largest crowd size for the configurations that have none yet."""
        f, m = self.effort, max(self.levels)
        todo = [c for c in configs if m not in c.screen]
        reqs = [
            EvalRequest(
                c.mounts, c.prior.spec, m, f.screen_particles, f.screen_steps, f.screen_runs
            )
            for c in todo
        ]
        for c, s in zip(todo, self._eval(reqs), strict=True):
            c.screen[m] = s
            if c.status is Status.PENDING:
                c.advance(Status.SCREENED)

    def refine(
        self, configs: Sequence[Configuration], runs: int, levels: Sequence[int] | None = None
    ) -> None:
        """Make sure each configuration has at least `runs` refined runs at every level."""
        f = self.effort
        items = [
            (c, m)
            for c in configs
            for m in (levels or self.levels)
            if m not in c.refined or c.refined[m].runs < runs
        ]
        reqs = [
            EvalRequest(c.mounts, c.prior.spec, m, f.particles, f.steps, runs) for c, m in items
        ]
        for (c, m), s in zip(items, self._eval(reqs), strict=True):
            c.refined[m] = s
            if c.status is Status.FINALIST:
                c.advance(Status.REFINED)

    def _eval(self, reqs: list[EvalRequest]) -> list[Samples]:
        if not reqs:
            return []
        out = self.evaluator(self.room, reqs)
        if len(out) != len(reqs):
            raise RuntimeError("evaluator returned a wrong number of results")
        return out

    def no_worse(self, a: Samples, b: Samples) -> bool:
        """a is no worse than b (runs at one crowd size) by the mean of every other required
        simulated value: a clearly lower RMSE_tr then dominates only when this holds too."""
        j = self.judge
        if j is None or not j.extra:
            return True
        return j.no_worse(a, b)

    def decided(self, c: Configuration) -> bool:
        """True when every crowd level's interval lies on one side of the target (or max runs), and
        so does every other required simulated value's."""
        for s in c.refined.values():
            lo, hi = s.bounds(self.confidence)
            if lo <= self.target < hi and s.runs < self.effort.max_runs:
                return False
        j = self.judge
        return j is None or not j.extra or j.decided(c.refined, self.effort.max_runs)

    def undecided(self, c: Configuration) -> list[str]:
        """The requirements beyond RMSE_tr still straddled by c's bounds after max runs at every
        crowd size (empty while runs are to spare, or with nothing more required)."""
        j = self.judge
        if j is None or not j.extra or not c.refined:
            return []
        if any(s.runs < self.effort.max_runs for s in c.refined.values()):
            return []
        return j.undecided(c.refined)

    def more_runs(self, configs: Sequence[Configuration]) -> int:
        """Two runs more than the most any of `configs` has, capped at the maximum."""
        most = max(s.runs for c in configs for s in c.refined.values())
        return min(self.effort.max_runs, most + 2)


# ---------------------------------------------------------------------------------------------
# Screening
# ---------------------------------------------------------------------------------------------


def extremes_leave_open(
    extremes: Sequence[Configuration], mounts: tuple[str, ...], race: Race, m: int
) -> bool:
    """False when the extremes decide every prior mode of this camera set: perfect priors clearly
    miss the target (lower bound above target x (1 + slack): no mode can meet it), or no priors
    clearly meet it (upper bound at or below the target: dearer modes cannot be recommended)."""
    for c in extremes:
        if c.mounts != mounts or m not in c.screen:
            continue
        lo, hi = c.screen[m].bounds(race.confidence)
        if c.mode is PriorMode.PERFECT and lo > race.target * (1.0 + race.effort.screen_slack):
            return False
        if c.mode is PriorMode.NONE and hi <= race.target and race.screened_ok(c, m):
            return False
    return True


def _settle_perfect(race: Race, extremes: Sequence[Configuration], m: int) -> None:
    """More screening runs (`PERFECT_SETTLING_RUNS` x the screen's, the same seeds' next runs) for
    perfect priors on a camera set whose other modes would be screened next, when its mean misses
    the target by more than the slack but its lower bound does not show it yet: perfect runs are
    cheap, the other modes' up to ten times dearer, and if perfect priors then clearly miss, no
    mode can meet the target with these cameras (`extremes_leave_open`)."""
    limit = race.target * (1.0 + race.effort.screen_slack)
    runs = PERFECT_SETTLING_RUNS * race.effort.screen_runs
    todo = []
    for c in extremes:
        s = c.screen.get(m)
        if c.mode is not PriorMode.PERFECT or s is None or s.runs >= runs:
            continue
        if s.mean > limit and s.bounds(race.confidence)[0] <= limit:
            todo.append(c)
    f = race.effort
    reqs = [
        EvalRequest(c.mounts, c.prior.spec, m, f.screen_particles, f.screen_steps, runs)
        for c in todo
    ]
    for c, s in zip(todo, race._eval(reqs), strict=True):
        c.screen[m] = s


def _screen_message(n: int, count: int, what: str, f: PlannerEffort) -> str:
    return (
        f"screening N = {n}: {count} configurations with {what} "
        f"({f.screen_runs} runs x {f.screen_steps} steps, L = {f.screen_particles})"
    )


def _modes_between(
    race: Race, group: Sequence[Configuration], allowed: Sequence[Configuration], m: int
) -> list[Configuration]:
    """Screen the extremes of `allowed`; return the other modes worth screening (for the best camera
    set and any cheaper one, unless the extremes decide them); mark the rest not screened."""
    extremes = [c for c in allowed if c.mode in _EXTREMES]
    race.screen(extremes)
    best = best_camera_set(extremes, m)
    best_cost = next(c.cameras.camera_cost for c in group if c.mounts == best)
    wanted = {
        c.mounts
        for c in allowed
        if c.mode not in _EXTREMES and (c.mounts == best or c.cameras.camera_cost < best_cost)
    }
    _settle_perfect(race, [c for c in extremes if c.mounts in wanted], m)
    rest = []
    for c in allowed:
        if c.mode in _EXTREMES:
            continue
        if not (c.mounts == best or c.cameras.camera_cost < best_cost):
            note = f"camera set {','.join(best)} is better with none and perfect priors"
            c.advance(Status.NOT_SCREENED, note)
        elif extremes_leave_open(extremes, c.mounts, race, m):
            rest.append(c)
        else:
            c.advance(
                Status.NOT_SCREENED,
                "not needed: perfect priors clearly miss the target with these cameras, "
                "or no priors already clearly meet it",
            )
    return rest


Supply = Callable[[int], Sequence[Configuration]]
Floor = Callable[[int], float]


def screen_by_camera_count(
    race: Race,
    configs: list[Configuration],
    n_values: Sequence[int],
    say: Say,
    supply: Supply | None = None,
    floor: Floor | None = None,
    cut: float = math.inf,
    bound: float | None = None,
) -> tuple[list[int], float]:
    """Screen N = 2, 3, ... in turn, in two passes per N.

    1. Every camera set of size N with the two extremes, `none` and `perfect` (the cheapest runs).
    2. The other prior modes (sensor levels, visual hull) for the best camera set of size N (lowest
       mean RMSE_tr over the extremes) and any cheaper one, unless the extremes already decide them
       (`extremes_leave_open`). RMSE_tr falls as the priors get more accurate, so a camera set
       beaten at both extremes is not simulated with the modes in between.

    Once some configuration is clearly feasible at screening (upper bound at or below the target),
    configurations costing more cannot be recommended: of those only the camera set with the best
    predicted RMSE for each N is screened, which keeps the trade-off figures complete, up to one N
    beyond the last N whose cheapest configuration (`floor(N)`, a lower bound on the cost of any
    N-camera configuration, nondecreasing in N) could still cost no more than that one; the
    larger N are left for `run_race` (returned with the cut, not screened, their configurations
    untouched; `cut`: the cost of one already clearly feasible; `bound`: stop beyond the N whose
    floor exceeds this cost instead of the cut's).

    `supply(N)`: the configurations of size N (default: those of `configs`), appended to
    `configs` when they are new (the planner places an N only when the race reaches it)."""
    m = max(race.levels)
    for k, n in enumerate(n_values):
        if (
            floor is not None
            and k > 0
            and floor(n_values[k - 1]) > (cut if bound is None else bound)
        ):
            return list(
                n_values[k:]
            ), cut  # N - 1 was already beyond the cut: its figures are complete
        if supply is None:
            group = [c for c in configs if c.n_cameras == n]
        else:
            group = list(supply(n))
            known = {id(c) for c in configs}
            configs.extend(c for c in group if id(c) not in known)
        _screen_group(race, group, n, m, cut, say)
        for c in group:
            if c.screen and race.screened_ok(c, m):
                cut = min(cut, c.cost)
    return [], cut


def _screen_group(
    race: Race, group: list[Configuration], n: int, m: int, cut: float, say: Say
) -> None:
    """Screen one N's configurations (`screen_by_camera_count`'s two passes) under the cost `cut`."""
    group = [c for c in group if c.status is Status.PENDING]
    if not group:
        return
    best_pred = min(group, key=lambda c: (c.cameras.predicted_rmse, c.mounts)).mounts
    allowed = [c for c in group if c.cost <= cut or c.mounts == best_pred]
    for c in group:
        if c not in allowed:
            c.advance(
                Status.NOT_SCREENED,
                "costs more than a configuration already meeting the target",
            )
    n_extremes = sum(c.mode in _EXTREMES for c in allowed)
    if n_extremes:
        say(_screen_message(n, n_extremes, "none/perfect priors", race.effort))
        rest = _modes_between(race, group, allowed, m)
    else:
        rest = allowed
    if rest:
        say(_screen_message(n, len(rest), "the other prior modes", race.effort))
        race.screen(rest)


# ---------------------------------------------------------------------------------------------
# Refining by cost
# ---------------------------------------------------------------------------------------------


def cheapest_meeting(
    configs: Sequence[Configuration],
    target: float,
    confidence: float,
    meets: Callable[[Configuration], bool] | None = None,
) -> Configuration | None:
    """The cheapest refined configuration meeting the target (ties: the lower worst-case mean);
    with `meets` (`Race.meets`), the cheapest of those that also meets every other requirement
    (tried in order of cost, so a camera-loss check simulates only what it must)."""
    ok = sorted(
        (c for c in configs if c.meets(target, confidence)),
        key=lambda c: (c.cost, c.worst_mean(), c.mounts),
    )
    return next((c for c in ok if meets is None or meets(c)), None)


def _refine_round(race: Race, chunk: Sequence[Configuration], say: Say) -> None:
    """New configurations get `min_runs` runs, undecided ones two more; at least one run is added."""
    f = race.effort
    before = sum(s.runs for c in chunk for s in c.refined.values())
    new = [c for c in chunk if not c.refined]
    more = [c for c in chunk if c.refined]
    if new:
        say(
            f"refining {len(new)} configurations from cost {new[0].cost:g} "
            f"({f.min_runs} runs x {f.steps} steps, L = {f.particles}, "
            f"M = {', '.join(map(str, race.levels))})"
        )
        race.refine(new, f.min_runs)
    if more:
        runs = race.more_runs(more)
        say(f"{len(more)} configurations undecided: {runs} runs each")
        race.refine(more, runs)
    if sum(s.runs for c in chunk for s in c.refined.values()) == before:
        raise RuntimeError("planner: the evaluator returned no new runs")


def race_by_cost(
    race: Race,
    configs: Sequence[Configuration],
    pool: list[Configuration],
    batch: int,
    say: Say,
) -> Configuration | None:
    """Refine the pool in order of cost, at most `batch` configurations at a time: each round takes
    the cheapest configurations still open (not refined yet, or refined with an interval that
    straddles the target and runs to spare) that could beat the best one found so far. When nothing
    cheaper is open, the best one is tightened (`tighten`); if it then misses the target the race
    goes on. Returns the cheapest configuration meeting the target, or None. A configuration
    dominated by one that then fails is reopened into the pool (`planning.reopen`).

    With requirements beyond RMSE_tr, the race stops with None once `UNDECIDED_CAP` x `batch`
    configurations have used their max runs with some requirement still undecided (its bounds
    straddle it) and none meets everything: more of the same fidelity would not decide them
    (`Race.stalled` names those requirements; the plan says so)."""
    best: Configuration | None = None
    while True:
        stuck = [c for c in pool if race.undecided(c)] if best is None else []
        if len(stuck) >= UNDECIDED_CAP * batch:
            race.stalled = tuple(dict.fromkeys(r for c in stuck for r in race.undecided(c)))
            say(
                f"{len(stuck)} configurations undecided after {race.effort.max_runs} runs on "
                f"{', '.join(race.stalled)}: stopping (more runs per configuration need a "
                "higher fidelity)"
            )
            return None
        prune_refined(pool, race.confidence, race.no_worse)
        reopen_dominated(race, configs, pool, say)
        open_ = [
            c
            for c in pool
            if (best is None or (c.cost, c.worst_mean()) <= (best.cost, best.worst_mean()))
            and c is not best
            and c.status is not Status.DOMINATED
            and not (c.refined and race.decided(c))
        ]
        if not open_:
            if best is None:
                return None
            tight = tighten(race, configs, best)
            if tight is best:
                return best
            best = tight
            continue
        _refine_round(race, open_[:batch], say)
        best = cheapest_meeting(configs, race.target, race.confidence, race.meets)


def tighten(
    race: Race, configs: Sequence[Configuration], best: Configuration
) -> Configuration | None:
    """Add runs to the recommendation until its 95% interval is tight (half-width <= tight x mean)
    or max runs; return the cheapest meeting configuration afterwards (None if it no longer does)."""
    f = race.effort
    while True:
        _, s, _ = best.worst(race.confidence)
        lo, hi = s.ci95()
        if s.runs >= f.max_runs or (hi - lo) / 2 <= f.tight * s.mean:
            break
        race.refine([best], min(f.max_runs, s.runs + 2))
    return cheapest_meeting(configs, race.target, race.confidence, race.meets)


# ---------------------------------------------------------------------------------------------
# The whole race, and the best achievable when nothing meets the target
# ---------------------------------------------------------------------------------------------


def run_race(
    race: Race,
    configs: list[Configuration],
    n_values: Sequence[int],
    batch: int,
    say: Say,
    supply: Supply | None = None,
    floor: Floor | None = None,
) -> Configuration | None:
    """Screen, drop, refine by cost and tighten (docs/planner.md, step 3); every refined
    configuration ends as meeting or missing the target. Returns the cheapest meeting it, or None.

    With `floor` (`screen_by_camera_count`), camera counts that cannot be recommended are not
    screened; should the race find nothing at or below the cheapest of them (the configuration
    clearly feasible at screening missed when refined), they are screened and raced after all,
    up to one N beyond what the race's best could afford (two N at a time while it has none), so
    the recommendation is the one screening every N would give."""
    rest, cut = screen_by_camera_count(race, configs, n_values, say, supply, floor)
    pool = _finalists(race, configs)
    best = race_by_cost(race, configs, pool, max(1, int(batch)), say)
    while (
        rest
        and floor is not None
        and not race.stalled
        and (best is None or best.cost > floor(rest[0]))
    ):
        say(f"screening from N = {rest[0]}: nothing as cheap met the target when refined")
        before = {id(c) for c in configs if c.status is not Status.PENDING}
        bound = floor(rest[0]) if best is None else best.cost  # None: the next two N, again
        rest, cut = screen_by_camera_count(race, configs, rest, say, supply, floor, cut, bound)
        pool = pool + _finalists(race, [c for c in configs if id(c) not in before])
        best = race_by_cost(race, configs, pool, max(1, int(batch)), say)
    for c in configs:
        if c.status is Status.PENDING:
            c.advance(Status.NOT_SCREENED, "more cameras than the recommendation needs")
    for c in pool:
        if c.status is Status.FINALIST:  # a reopened one keeps its notes
            c.advance(Status.NOT_REFINED)
            c.add_note("costs more than the recommendation")
    for c in configs:
        if c.refined and c.status is Status.REFINED:
            c.advance(_judged(c, race))
    return best


def _finalists(race: Race, configs: Sequence[Configuration]) -> list[Configuration]:
    """Drop the clearly infeasible and dominated screened configurations; the rest, by cost."""
    live = [c for c in configs if c.status is Status.SCREENED]
    f, j = race.effort, race.judge
    misses = None
    if j is not None and j.extra:
        misses = lambda s: j.clearly_missed({0: s}, f.screen_slack)  # noqa: E731
    prune_screened(live, race.target, race.confidence, f.screen_slack, race.no_worse, misses)
    pool = sorted(
        (c for c in live if c.status is Status.SCREENED),
        key=lambda c: (c.cost, c.worst_mean()),
    )
    for c in pool:
        c.advance(Status.FINALIST)
    return pool


def _judged(c: Configuration, race: Race) -> Status:
    """Meets target when every requirement holds by its bound; misses target otherwise (the note
    names what is missed beyond RMSE_tr). Camera loss is judged only where the race checked it
    (the configurations it had to: the cheapest meeting everything else)."""
    if not c.meets(race.target, race.confidence):
        return Status.MISSES_TARGET
    j = race.judge
    missed = j.failures(c.mounts, c.refined) if j is not None and j.extra else []
    loss = race.survives
    if not missed and loss is not None:
        known = loss.known(c)
        if known is None:
            c.add_note("camera loss not checked (costs more than the recommendation)")
        elif not known:
            missed = ["a requirement with one camera out"]
    open_ = race.undecided(c)
    missed = [m for m in missed if m not in open_]
    if open_:
        runs = race.effort.max_runs
        c.add_note(f"undecided after {runs} runs (not shown to meet): " + ", ".join(open_))
    if missed:
        c.add_note("misses " + ", ".join(missed))
    if missed or open_:
        return Status.MISSES_TARGET
    return Status.MEETS_TARGET


def best_achievable(race: Race, configs: Sequence[Configuration]) -> Configuration | None:
    """Refine the three configurations with the lowest screened RMSE_tr; return the lowest."""
    screened = sorted((c for c in configs if c.screen), key=lambda c: c.worst_mean())[:3]
    if not screened:
        return None
    race.refine(screened, race.effort.min_runs)
    for c in screened:
        if c.status in (Status.INFEASIBLE, Status.DOMINATED, Status.NOT_REFINED):
            c.advance(Status.MISSES_TARGET)
    best = min(screened, key=lambda c: (c.worst_mean(), c.cost))
    best.advance(Status.BEST_ACHIEVABLE)
    return best


def recommend(
    race: Race, configs: Sequence[Configuration], best: Configuration | None, say: Say
) -> tuple[Configuration | None, Configuration | None]:
    """(recommendation, best achievable): the race's winner marked recommended, or, when nothing
    meets the target, no recommendation and the best achievable (`best_achievable`)."""
    if best is not None:
        best.advance(Status.RECOMMENDED)
        return best, None
    if race.stalled:
        say(
            f"no configuration shown to meet {', '.join(race.stalled)}: refining the best achievable"
        )
    else:
        say("no configuration meets the target: refining the best achievable")
    return None, best_achievable(race, configs)


def judge_neighbour(race: Race, nb: Configuration, note: str) -> None:
    """A neighbour of the recommendation refined after the race: judged against the target unless
    the race already judged it."""
    if nb.status in _REJUDGED:
        nb.add_note(note)
        nb.advance(_judged(nb, race))


_REJUDGED = (Status.NOT_REFINED, Status.DOMINATED, Status.INFEASIBLE, Status.NOT_SCREENED)
