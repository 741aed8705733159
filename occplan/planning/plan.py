"""The planner (paper section 5's design questions): how many cameras, where, and which occluder
priors, to track a person to a target RMSE_tr in a crowd of M people at the lowest cost.

`plan` reads as the steps of docs/planner.md, each in its own module:

1. camera candidates for each N (`planning.candidates.placements`: named sets, evenly spaced, the
   convex placement of `planning.placement`);
2. prior options and their costs from the room's costs table (`planning.candidates.prior_options`);
3. racing through the experiment engine (`planning.race.run_race`: screen, drop, refine by cost,
   tighten; every status move in `planning.status`);
4. the recommendation (the cheapest configuration meeting every requirement at every crowd size,
   each by its own confidence bound: `planning.requirements_check`; with `survive_camera_loss`
   also with any one camera out: `planning.camera_loss`), else the best achievable, and the
   trade-offs (`planning.tradeoffs`); what the recommendation guarantees, the binding requirement
   and its N-1 table.

A room with mount options (`[[mounts]]` models, headings, heights) is planned on
`occplan.model.options.option_room(room)`: one candidate camera per (mount, option), at most one
per mount.

Simulations are requested through an `Evaluator` (default: `EngineEvaluator`, the experiment engine
with its results store), so a repeated plan reuses every run and tests can inject a fake.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from occplan.engine.fidelity import Fidelity, fidelity_of
from occplan.engine.placement_table import placement_table
from occplan.errors import ParameterError
from occplan.model.requirements import Requirements
from occplan.model.room import Room
from occplan.planning import candidates, placement
from occplan.planning.camera_loss import LossCheck
from occplan.planning.candidates import CameraCandidate, Placements, PriorOption
from occplan.planning.configuration import Configuration
from occplan.planning.evaluate import EngineEvaluator, Evaluator
from occplan.planning.guarantees import CameraLoss, Guarantee
from occplan.planning.race import Race, recommend, run_race
from occplan.planning.requirements_check import Judge, checks_of
from occplan.planning.status import Status
from occplan.planning.tradeoffs import (
    Advice,
    Neighbours,
    PredictionQuality,
    RequiredPrior,
    TradeOffs,
    trade_offs,
)
from occplan.prior_spec import PriorSpec

__all__ = [
    "DEFAULT_FIDELITY",
    "Goal",
    "Plan",
    "goal_of",
    "loss_ranking",
    "parse_occluders",
    "plan",
    "requirements_of",
]

DEFAULT_FIDELITY = "standard"


@dataclass(frozen=True)
class Goal:
    """What a plan is asked: RMSE_tr at most `target_rmse`, judged by the one-sided upper bound at
    level `confidence`, at every crowd size of `crowd_levels`, with N in `n_values` cameras, and
    every other requirement of `requirements` (the room's, with the caller's overrides; its
    target_rmse is `target_rmse`)."""

    target_rmse: float
    crowd_levels: tuple[int, ...]
    confidence: float
    max_cameras: int
    n_values: tuple[int, ...]
    requirements: Requirements = field(default_factory=Requirements)


def parse_occluders(spec: str | int | None, room: Room) -> tuple[int, ...]:
    """A crowd size M or a range "A:B" -> the crowd sizes to evaluate (A, the midpoint, B);
    None -> the room's crowd count. ParameterError("occluders", ...) otherwise."""
    if spec is None:
        return (room.crowd.count,)
    s = str(spec).strip()
    try:
        if ":" in s:
            a_s, b_s = s.split(":", 1)
            a, b = int(a_s), int(b_s)
        else:
            a = b = int(s)
    except ValueError:
        raise ParameterError("occluders", f"{spec!r} is not a number M or a range A:B") from None
    if a < 0 or b < a:
        raise ParameterError("occluders", f"{spec!r} must be M >= 0 or A:B with 0 <= A <= B")
    return tuple(sorted({a, (a + b) // 2, b}))


def requirements_of(
    room: Room,
    target_rmse: float | None = None,
    p95_error: float | None = None,
    max_blind_fraction: float | None = None,
    survive_camera_loss: bool | None = None,
) -> Requirements:
    """The room's `[requirements]` with the caller's values where given (ParameterError naming a
    bad one; target_rmse is required from one or the other)."""
    req = room.requirements
    target = req.target_rmse if target_rmse is None else target_rmse
    if target is None:
        raise ParameterError(
            "target_rmse", f"is required: give it, or target_rmse in {room.source} [requirements]"
        )
    if not (isinstance(target, int | float) and math.isfinite(target) and target > 0):
        raise ParameterError("target_rmse", f"must be a positive number, got {target!r}")
    if p95_error is not None and not (math.isfinite(p95_error) and p95_error > 0):
        raise ParameterError("p95_error", f"must be a positive number, got {p95_error!r}")
    if max_blind_fraction is not None and not 0 <= max_blind_fraction <= 1:
        raise ParameterError(
            "max_blind_fraction", f"must be a share in [0, 1], got {max_blind_fraction!r}"
        )
    return replace(
        req,
        target_rmse=float(target),
        p95_error=req.p95_error if p95_error is None else float(p95_error),
        max_blind_fraction=(
            req.max_blind_fraction if max_blind_fraction is None else float(max_blind_fraction)
        ),
        survive_camera_loss=(
            req.survive_camera_loss if survive_camera_loss is None else bool(survive_camera_loss)
        ),
    )


def goal_of(
    room: Room,
    target_rmse: float | None,
    occluders: int | str | Sequence[int] | None,
    max_cameras: int | None,
    min_cameras: int,
    confidence: float,
    *,
    p95_error: float | None = None,
    max_blind_fraction: float | None = None,
    survive_camera_loss: bool | None = None,
) -> Goal:
    """Check `plan`'s inputs (ParameterError naming the bad one) and state them as a `Goal`.
    `room` is the room planned (its mounts the candidate cameras; at most one per site)."""
    req = requirements_of(room, target_rmse, p95_error, max_blind_fraction, survive_camera_loss)
    assert req.target_rmse is not None
    if not 0.5 <= confidence < 1:
        raise ParameterError("confidence", f"must be in [0.5, 1), got {confidence!r}")
    if occluders is None or isinstance(occluders, int | str):
        levels = parse_occluders(occluders, room)
    else:
        levels = tuple(sorted({int(m) for m in occluders}))
        if not levels or min(levels) < 0:
            raise ParameterError("occluders", "crowd sizes must be >= 0")
    k = len({m.site_id for m in room.mounts})
    kmax = k if max_cameras is None else int(max_cameras)
    if kmax < 1:
        raise ParameterError("max_cameras", f"must be at least 1, got {max_cameras!r}")
    kmax = min(kmax, k)
    nmin = min(max(1, min_cameras), kmax)
    ns = tuple(range(nmin, kmax + 1))
    return Goal(req.target_rmse, levels, confidence, kmax, ns, req)


@dataclass
class Plan:
    """Everything `plan` found (`occplan.output.serialise.plan_to_dict` is its JSON)."""

    room: Room
    goal: Goal
    fidelity: Fidelity
    placements: Placements
    priors: list[PriorOption]
    configurations: list[Configuration]
    recommendation: Configuration | None
    best_achievable: Configuration | None
    tradeoffs: TradeOffs
    seconds: float = 0.0
    runs_computed: int = 0
    runs_cached: int = 0
    guarantees: tuple[Guarantee, ...] = ()
    camera_loss: tuple[CameraLoss, ...] = ()
    site_room: Room | None = None  # the room file's room (mounts with options); None: `room`
    # the TrackerSettings fields off their default that every run used (); the paper's model)
    tracker_options: tuple[tuple[str, Any], ...] = ()

    @property
    def requirements(self) -> Requirements:
        return self.goal.requirements

    @property
    def tracker(self) -> dict[str, Any]:
        """The tracker model every run simulated: issue 16's settings with their values
        (docs/tracker.md, "Using the settings"; all at their default: the paper's model)."""
        from occplan.tracking.filter import MODEL_FIELDS, TrackerSettings

        settings = TrackerSettings(**dict(self.tracker_options))
        return {k: getattr(settings, k) for k in MODEL_FIELDS}

    @property
    def binding(self) -> Guarantee | None:
        """The requirement with the smallest relative margin (None when nothing is required)."""
        return next((g for g in self.guarantees if g.binding), None)

    @property
    def has_requirements(self) -> bool:
        """True when the plan asks more than RMSE_tr, or chooses among mount options."""
        req = replace(self.requirements, target_rmse=None)
        has_options = self.site_room is not None and self.site_room is not self.room
        return not req.is_empty or bool(self.room.zones) or has_options

    @property
    def target_rmse(self) -> float:
        return self.goal.target_rmse

    @property
    def crowd_levels(self) -> tuple[int, ...]:
        return self.goal.crowd_levels

    @property
    def confidence(self) -> float:
        return self.goal.confidence

    @property
    def max_cameras(self) -> int:
        return self.goal.max_cameras

    @property
    def model(self) -> placement.InformationModel:
        return self.placements.model

    @property
    def selections(self) -> Mapping[int, placement.Selection]:
        return self.placements.selections

    @property
    def candidates(self) -> tuple[CameraCandidate, ...]:
        return self.placements.candidates

    @property
    def neighbours(self) -> Neighbours:
        return self.tradeoffs.neighbours

    @property
    def sensitivity(self) -> list[Configuration]:
        return self.tradeoffs.sensitivity

    @property
    def required(self) -> list[RequiredPrior]:
        return self.tradeoffs.required

    @property
    def pareto(self) -> list[Configuration]:
        return self.tradeoffs.pareto

    @property
    def prediction(self) -> dict[PriorSpec, PredictionQuality]:
        return self.tradeoffs.prediction

    @property
    def advice(self) -> list[Advice]:
        """What would make the target reachable (empty when a configuration meets it)."""
        return self.tradeoffs.advice

    @property
    def feasible(self) -> bool:
        return self.recommendation is not None

    @property
    def design_occluders(self) -> int:
        return max(self.crowd_levels)

    @property
    def chosen(self) -> Configuration | None:
        """The recommendation, or the best achievable when nothing meets the target."""
        return self.recommendation or self.best_achievable


def _check_placements(geometry: Placements, room: Room, goal: Goal) -> Placements:
    """`geometry` when it was made for this room, design crowd and N values."""
    m = max(goal.crowd_levels)
    model = geometry.model
    if model.room.content_hash != room.content_hash or model.n_occluders != m:
        raise ParameterError("placements", f"made for another room or crowd size (M = {m} here)")
    if geometry.n_values != goal.n_values:
        raise ParameterError("placements", f"made for N = {geometry.n_values}, not {goal.n_values}")
    return geometry


def _option_room(room: Room) -> Room:
    """The room planned: `occplan.model.options.option_room` (the same room without options)."""
    if not any(m.options for m in room.mounts):
        return room
    from occplan.model.options import option_room

    return option_room(room)


def loss_ranking(
    model: placement.InformationModel, ids: tuple[str, ...]
) -> list[tuple[str, float]]:
    """Each camera of `ids` with the predicted RMSE without it, worst loss first
    (`placement.loss_ranking`)."""
    return list(placement.loss_ranking(model, ids))


def _geometry_filter(judge: Judge, configs: Sequence[Configuration]) -> list[Configuration]:
    """The configurations whose camera set meets the geometric requirements; the others are
    marked not screened, with what they miss (static coverage: no simulation can change it).
    When none meets them, all are raced (each will miss the target, the closest is the best
    achievable)."""
    if not judge.geometric_required:
        return list(configs)
    missed = {
        id(c): [g.requirement for g in judge.geometric(c.mounts, True) if not g.met]
        for c in configs
    }
    keep = [c for c in configs if not missed[id(c)]]
    if not keep:
        return list(configs)
    for c in configs:
        if missed[id(c)]:
            c.advance(Status.NOT_SCREENED, "static coverage misses " + ", ".join(missed[id(c)]))
    return keep


def cost_floor(room: Room, priors: Sequence[PriorOption]) -> Callable[[int], float]:
    """N -> the least any N-camera configuration can cost: the N cheapest mounts (each at its
    cheapest option) plus the cheapest prior option for N cameras (nondecreasing in N)."""
    low: dict[str, float] = {}
    for mt in room.mounts:
        low[mt.site_id] = min(low.get(mt.site_id, math.inf), float(mt.model.cost))
    sums = [0.0, *itertools.accumulate(sorted(low.values()))]
    return lambda n: sums[min(n, len(sums) - 1)] + min(p.cost(n) for p in priors)


def plan(
    room: Room,
    target_rmse: float | None = None,
    occluders: int | str | Sequence[int] | None = None,
    *,
    max_cameras: int | None = None,
    min_cameras: int = 2,
    confidence: float = 0.95,
    p95_error: float | None = None,
    max_blind_fraction: float | None = None,
    survive_camera_loss: bool | None = None,
    fidelity: str | Fidelity = DEFAULT_FIDELITY,
    evaluator: Evaluator | None = None,
    visual_hull: bool = True,
    n_grid: int = placement.DEFAULT_GRID_POINTS,
    batch: int = 4,
    placements: Placements | None = None,
    coverage: Callable[[tuple[str, ...]], object] | None = None,
    on_stage: Callable[[str], None] | None = None,
) -> Plan:
    """Recommend the cheapest deployment meeting every requirement (the module docstring's steps).

    `target_rmse`, `p95_error`, `max_blind_fraction`, `survive_camera_loss`: override the room's
    `[requirements]` (target_rmse is required from one or the other).
    `occluders`: a crowd size, a list of them, or "A:B" (A, midpoint, B; the worst case governs).
    `evaluator`: default `EngineEvaluator()` (no store). `batch`: configurations refined at a time.
    `placements`: step 1's result of an earlier plan of this room (`candidates.placements`).
    `coverage(ids)`: a camera set's `CoverageSummary` (default: `occplan.model.coverage`)."""
    t0 = time.perf_counter()
    say = on_stage or (lambda _msg: None)
    site_room = room
    room = _option_room(room)
    goal = goal_of(
        room,
        target_rmse,
        occluders,
        max_cameras,
        min_cameras,
        confidence,
        p95_error=p95_error,
        max_blind_fraction=max_blind_fraction,
        survive_camera_loss=survive_camera_loss,
    )
    fid = fidelity_of(fidelity)
    evaluator = evaluator or EngineEvaluator()
    m, ns = max(goal.crowd_levels), goal.n_values
    say(f"placement: information model at M = {m}, N = {ns[0]}..{goal.max_cameras}")
    judge = Judge(room, checks_of(room, goal.requirements), goal.confidence, coverage)
    priors = candidates.prior_options(room, visual_hull)
    # 1. camera candidates, 2. prior options: every configuration (placed N by N as the race
    # reaches each N, unless a geometric requirement filters them over all N at once)
    placer, kept = None, placement_table(getattr(evaluator, "store", None))
    if placements is not None:
        geometry = _check_placements(placements, room, goal)
    elif judge.geometric_required:
        geometry = candidates.placements(room, m, ns, n_grid, kept)
    else:
        placer = candidates.Placer(room, m, n_grid, kept)
    if placer is not None:  # the judge's coverage map of all mounts: the placer's (kept)
        judge.map_source = placer.coverage_map
    elif geometry.coverage is not None:
        judge.map_source = lambda cov=geometry.coverage: cov
    configs: list[Configuration] = []
    supply = None
    if placer is None:
        configs = [Configuration(c, p) for c in geometry.candidates for p in priors]
    else:

        def supply(n: int) -> list[Configuration]:
            return [Configuration(c, p) for c in placer.add(n) for p in priors]

    # 3. racing, 4. the recommendation (or the best achievable) and the trade-offs
    race = Race(
        room,
        evaluator,
        fid.planner,
        goal.confidence,
        goal.target_rmse,
        goal.crowd_levels,
        judge=judge,
    )
    model = geometry.model if placer is None else placer.model
    losses = LossCheck(race, lambda ids: loss_ranking(model, ids))
    if goal.requirements.survive_camera_loss:
        race.survives = losses
    raced = _geometry_filter(judge, configs)
    floor = cost_floor(room, priors)
    best = run_race(race, raced, ns, batch, say, supply, floor)
    if placer is not None:
        geometry = placer.placements()
        configs = raced
    best, achievable = recommend(race, raced, best, say)
    extremes = fid.planner.sensitivity_extremes
    tradeoffs = trade_offs(
        race,
        configs,
        best,
        best or achievable,
        priors,
        ns,
        goal.max_cameras,
        extremes,
        say,
        model=geometry.model if n_grid == placement.DEFAULT_GRID_POINTS else None,
    )
    chosen = best or achievable
    guarantees: tuple[Guarantee, ...] = ()
    table: tuple[CameraLoss, ...] = ()
    if chosen is not None:
        guarantees = judge.guarantees(chosen.mounts, chosen.refined)
        say(f"camera loss: the recommendation without each of its {chosen.n_cameras} cameras")
        table = losses.table(chosen)
    return Plan(
        room=room,
        goal=goal,
        fidelity=fid,
        placements=geometry,
        priors=priors,
        configurations=configs,
        recommendation=best,
        best_achievable=achievable,
        tradeoffs=tradeoffs,
        seconds=time.perf_counter() - t0,
        runs_computed=evaluator.computed,
        runs_cached=evaluator.cached,
        guarantees=guarantees,
        camera_loss=table,
        site_room=site_room,
        tracker_options=tuple(getattr(evaluator, "tracker_options", ())),
    )
