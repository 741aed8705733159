"""The planner (paper section 5's design questions): how many cameras, where, and which occluder priors.

Given a room, a crowd size M (or a range A:B) and a target RMSE_tr, `plan` recommends the cheapest
deployment whose simulated RMSE_tr meets the target with confidence, and shows the trade-offs:

1. Camera candidates for each N: the room's named camera sets of size N, N evenly spaced mounts, and
   the optimised selection of `occplan.planning.placement` (at the largest crowd size of the range).
2. Prior modes from the room's `[costs]`: `none`, `visual-hull` (when its prior mode is available),
   `sensors` at each σ_v (spelled `sigma-v=S`), `perfect`; cost = fixed + per camera x N. A
   configuration's cost is the sum of its mounts' camera costs plus its prior mode's cost.
3. Racing (every number from the ASIR simulation through the experiment engine and its store):
   screen every configuration with short runs at the largest crowd size; drop those clearly
   infeasible (lower confidence bound above the target) or dominated (a configuration costing no
   more is better on the same seeds: paired upper confidence bound of the difference below 0);
   refine the rest in order of cost at the chosen fidelity, at every crowd size, adding runs until
   the confidence interval decides the target question, and stop at the cheapest that meets it.
4. The recommendation: the cheapest configuration whose one-sided upper confidence bound (level
   `confidence`) of RMSE_tr meets the target at every crowd size (the worst case governs). Also
   the Pareto front of cost against RMSE_tr, one camera more and less, the crowd sensitivity, the
   RMSE_occ needed per N (Fig. 11), and when nothing meets the target, the best achievable and
   what would be needed.

Simulations are requested through an `Evaluator` (default: `EngineEvaluator`, the experiment engine
with its results store), so a repeated plan reuses every run, and tests can inject a fake.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
from scipy import stats

from occplan.engine.stats import t_interval
from occplan.errors import InputError
from occplan.model.room import Room, evenly_spaced_mounts
from occplan.planning import placement

# ---------------------------------------------------------------------------------------------
# Fidelity levels
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Fidelity:
    """How hard the planner simulates. Screening: `screen_runs` runs of `screen_steps` steps with
    `screen_particles` particles. Refining: `min_runs` runs of `steps` steps with `particles`
    particles, more runs (up to `max_runs`) while the confidence interval straddles the target, and
    for the recommendation until the 95% interval's half-width is at most `tight` x its mean.

    Short screening runs overstate RMSE_tr (the filter's start-up transient weighs more in a short
    run), so screening drops a configuration as infeasible only when its lower confidence bound
    exceeds the target by more than `screen_slack`."""

    name: str
    screen_particles: int
    screen_steps: int
    screen_runs: int
    particles: int
    steps: int
    min_runs: int
    max_runs: int
    tight: float
    screen_slack: (
        float  # a screened configuration is dropped only if its LCB > target x (1 + slack)
    )
    sensitivity_extremes: bool  # also run `none` and `perfect` across the crowd sizes


FIDELITIES: dict[str, Fidelity] = {
    "quick": Fidelity("quick", 200, 250, 3, 300, 500, 3, 4, 0.25, 0.3, False),
    "standard": Fidelity("standard", 300, 400, 3, 400, 1000, 4, 8, 0.15, 0.25, False),
    "paper": Fidelity("paper", 500, 800, 3, 1000, 4000, 5, 10, 0.05, 0.15, True),
}
DEFAULT_FIDELITY = "standard"


def fidelity_of(name: str | Fidelity) -> Fidelity:
    if isinstance(name, Fidelity):
        return name
    try:
        return FIDELITIES[name]
    except KeyError:
        raise InputError(f"--fidelity: {name!r} is not one of {', '.join(FIDELITIES)}") from None


# ---------------------------------------------------------------------------------------------
# Evaluation requests and the default evaluator (the experiment engine)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class EvalRequest:
    """Runs 0 .. runs-1 of one configuration at one crowd size and one fidelity."""

    cameras: tuple[str, ...]
    prior: str
    n_occluders: int
    particles: int
    steps: int
    runs: int


@dataclass(frozen=True)
class Samples:
    """Per-run results of an `EvalRequest` (run r of every configuration shares its world seed)."""

    rmse_tr: tuple[float, ...]
    rmse_occ: tuple[float, ...] = ()
    rmse_max: float = math.nan

    @property
    def runs(self) -> int:
        return len(self.rmse_tr)

    @property
    def mean(self) -> float:
        return float(np.mean(self.rmse_tr)) if self.rmse_tr else math.nan

    @property
    def mean_occ(self) -> float:
        x = [v for v in self.rmse_occ if v is not None and math.isfinite(v)]
        return float(np.mean(x)) if x else math.nan

    def bounds(self, confidence: float) -> tuple[float, float]:
        """One-sided (lower, upper) confidence bounds of the mean at level `confidence` (Student t;
        infinite with fewer than two runs)."""
        return t_interval(self.rmse_tr, confidence, two_sided=False).bounds

    def ci95(self) -> tuple[float, float]:
        """Two-sided 95% confidence interval of the mean."""
        return t_interval(self.rmse_tr, 0.95).bounds


Evaluator = Callable[[Room, Sequence[EvalRequest]], list[Samples]]


class EngineEvaluator:
    """Runs requests through `occplan.engine.sweep.run_sweep` (results store, executor, progress).

    Run r of every request uses the world seed `run_seed(base_seed, r)` (common random numbers)."""

    def __init__(
        self,
        store: Any = None,
        executor: Any = None,
        workers: int | None = None,
        progress: Any = False,
        base_seed: int = 0,
        run_fn: Any = None,
    ) -> None:
        self.store, self.executor, self.workers = store, executor, workers
        self.progress, self.base_seed, self.run_fn = progress, base_seed, run_fn
        self.computed = 0
        self.cached = 0

    def __call__(self, room: Room, requests: Sequence[EvalRequest]) -> list[Samples]:
        from occplan.engine.sweep import Sweep, run_sweep

        configs = []
        spans = []
        for req in requests:
            c = Sweep(
                room,
                (req.cameras,),
                (req.prior,),
                (req.n_occluders,),
                runs=req.runs,
                steps=req.steps,
                particles=req.particles,
                base_seed=self.base_seed,
            ).configs()
            spans.append((len(configs), len(configs) + len(c)))
            configs.extend(c)
        result = run_sweep(
            room,
            configs,
            store=self.store,
            executor=self.executor,
            workers=self.workers,
            run_fn=self.run_fn,
            progress=self.progress,
        )
        self.computed += result.computed
        self.cached += result.cached
        out = []
        for a, b in spans:
            vals = [r.values for r in sorted(result.records[a:b], key=lambda r: r.config.run)]
            out.append(
                Samples(
                    rmse_tr=tuple(float(v["rmse_tr"]) for v in vals),
                    rmse_occ=tuple(_float(v.get("rmse_occ")) for v in vals),
                    rmse_max=float(np.nanmean([_float(v.get("rmse_max")) for v in vals]))
                    if vals
                    else math.nan,
                )
            )
        return out


def _float(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


# ---------------------------------------------------------------------------------------------
# Candidates: camera sets, prior modes, configurations
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CameraCandidate:
    """One camera set: mount ids in room order, where it came from, its cost and predicted RMSE."""

    mounts: tuple[str, ...]
    sources: tuple[str, ...]
    camera_cost: float
    predicted_rmse: float

    @property
    def n_cameras(self) -> int:
        return len(self.mounts)

    @property
    def label(self) -> str:
        return f"{self.sources[0]} ({','.join(self.mounts)})"


@dataclass(frozen=True)
class PriorOption:
    """A way of obtaining occluder priors: its `--prior` spelling and its cost."""

    spec: str
    kind: str
    fixed: float
    per_camera: float
    sigma_v: float | None = None

    def cost(self, n_cameras: int) -> float:
        return self.fixed + self.per_camera * n_cameras


def visual_hull_available() -> bool:
    """True when `occplan.priors.produce` has a producer registered for the `visual-hull` prior mode (the
    visual-hull module registers itself when imported)."""
    try:
        from occplan.priors.produce import produce as priors
    except ImportError:
        return False
    if "visual-hull" not in priors.PRIOR_PRODUCERS:
        try:
            import occplan.priors.visual_hull  # noqa: F401  registers the mode when it provides one
        except ImportError:
            return False
    return "visual-hull" in priors.PRIOR_PRODUCERS


def prior_options(room: Room, visual_hull: bool | None = None) -> list[PriorOption]:
    """The prior modes the room's costs list, in file order (visual-hull only when available)."""
    vh = visual_hull_available() if visual_hull is None else visual_hull
    out: list[PriorOption] = []
    seen: set[str] = set()
    for p in room.costs.prior_modes:
        if p.mode == "visual-hull" and not vh:
            continue
        spec = str(p.spec)
        if spec in seen:
            continue
        seen.add(spec)
        out.append(PriorOption(spec, p.mode, p.cost, p.cost_per_camera, p.sigma_v))
    if not out:
        raise InputError(
            f"{room.source}: costs.prior_modes lists no prior mode the planner can use"
        )
    return out


def camera_candidates(
    room: Room,
    model: placement.InformationModel,
    n_values: Sequence[int],
    selections: dict[int, placement.Selection] | None = None,
) -> list[CameraCandidate]:
    """Named sets of size N, N evenly spaced mounts, the optimised selection; deduplicated."""
    order = {m: i for i, m in enumerate(room.mount_ids)}
    found: dict[tuple[str, ...], list[str]] = {}

    def add(ids: Sequence[str], source: str) -> None:
        key = tuple(sorted(ids, key=order.__getitem__))
        found.setdefault(key, [])
        if source not in found[key]:
            found[key].append(source)

    for n in n_values:
        for sid, ids in room.camera_sets.items():
            if len(ids) == n:
                add(ids, f"set {sid}")
        add([m.id for m in evenly_spaced_mounts(room, n)], "evenly spaced")
        sel = (selections or {}).get(n) or placement.select_cameras(model, n)
        if selections is not None:
            selections[n] = sel
        add(sel.mount_ids, "optimised")
    out = []
    for ids, sources in found.items():
        idx = model.index(ids)
        out.append(
            CameraCandidate(
                mounts=ids,
                sources=tuple(sources),
                camera_cost=float(sum(room.mount(m).model.cost for m in ids)),
                predicted_rmse=model.predicted_rmse(idx),
            )
        )
    out.sort(key=lambda c: (c.n_cameras, c.predicted_rmse, c.mounts))
    return out


@dataclass
class Configuration:
    """A camera set with a prior mode, its cost and its simulation results by stage and crowd size."""

    cameras: CameraCandidate
    prior: PriorOption
    screen: dict[int, Samples] = field(default_factory=dict)
    refined: dict[int, Samples] = field(default_factory=dict)
    status: str = "screened"
    note: str = ""

    @property
    def n_cameras(self) -> int:
        return self.cameras.n_cameras

    @property
    def mounts(self) -> tuple[str, ...]:
        return self.cameras.mounts

    @property
    def cost(self) -> float:
        return self.cameras.camera_cost + self.prior.cost(self.n_cameras)

    @property
    def key(self) -> tuple[tuple[str, ...], str]:
        return (self.mounts, self.prior.spec)

    @property
    def label(self) -> str:
        return f"{self.n_cameras} cameras {','.join(self.mounts)} + {self.prior.spec}"

    @property
    def stage(self) -> str:
        return "refined" if self.refined else "screened" if self.screen else "not screened"

    def results(self) -> dict[int, Samples]:
        """The best-fidelity results: refined when there are any, else the screening runs."""
        return self.refined or self.screen

    def worst(self, confidence: float) -> tuple[int, Samples, float]:
        """(crowd size, samples, upper bound) at the crowd size with the highest upper bound."""
        items = [(m, s, s.bounds(confidence)[1]) for m, s in self.results().items()]
        if not items:
            return -1, Samples(()), math.inf
        return max(items, key=lambda t: (t[2], t[1].mean, t[0]))

    def worst_mean(self) -> float:
        res = self.results()
        return max((s.mean for s in res.values()), default=math.nan)

    def upper(self, confidence: float) -> float:
        return self.worst(confidence)[2]

    def meets(self, target: float, confidence: float) -> bool:
        return bool(self.refined) and self.upper(confidence) <= target


# ---------------------------------------------------------------------------------------------
# The plan
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RequiredPrior:
    """Fig. 11 for this room: the RMSE_occ needed with N cameras to reach the target.

    `rmse_occ_needed` is None when even perfect priors miss the target; it equals `rmse_max` when
    no priors are needed. `curve` holds (RMSE_occ, RMSE_tr) points of the camera set used."""

    n_cameras: int
    mounts: tuple[str, ...]
    rmse_occ_needed: float | None
    rmse_max: float
    curve: tuple[tuple[float, float], ...]
    no_priors_needed: bool


@dataclass
class Plan:
    """Everything `plan` found; `to_dict()` is the JSON of `occplan plan --json`."""

    room: Room
    target_rmse: float
    crowd_levels: tuple[int, ...]
    confidence: float
    fidelity: Fidelity
    max_cameras: int
    model: placement.InformationModel
    selections: dict[int, placement.Selection]
    candidates: list[CameraCandidate]
    priors: list[PriorOption]
    configurations: list[Configuration]
    recommendation: Configuration | None
    best_achievable: Configuration | None
    neighbours: dict[str, Configuration | None]
    sensitivity: list[Configuration]
    required: list[RequiredPrior]
    pareto: list[Configuration]
    needed: list[str]
    prediction: dict[str, float]
    seconds: float = 0.0
    runs_computed: int = 0
    runs_cached: int = 0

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

    def config_dict(self, c: Configuration) -> dict[str, Any]:
        m, s, ub = c.worst(self.confidence)
        return {
            "cameras": c.n_cameras,
            "mounts": list(c.mounts),
            "camera_sources": list(c.cameras.sources),
            "prior_mode": c.prior.spec,
            "cost": c.cost,
            "camera_cost": c.cameras.camera_cost,
            "prior_cost": c.prior.cost(c.n_cameras),
            "stage": c.stage,
            "status": c.status,
            "note": c.note,
            "occluders": m,
            "rmse_tr": s.mean if s.rmse_tr else None,
            "rmse_tr_ci95": _pair(s.ci95()) if s.rmse_tr else None,
            "rmse_tr_upper": _finite(ub),
            "rmse_occ": _finite(s.mean_occ),
            "runs": s.runs,
            "predicted_rmse": c.cameras.predicted_rmse,
            "by_crowd": [
                {
                    "occluders": k,
                    "runs": v.runs,
                    "rmse_tr": v.mean,
                    "rmse_tr_ci95": _pair(v.ci95()),
                    "rmse_tr_upper": _finite(v.bounds(self.confidence)[1]),
                    "rmse_occ": _finite(v.mean_occ),
                    "rmse_tr_runs": list(v.rmse_tr),
                }
                for k, v in sorted(c.results().items())
            ],
        }

    def to_dict(self) -> dict[str, Any]:
        def rec(c: Configuration | None) -> dict[str, Any] | None:
            if c is None:
                return None
            d = self.config_dict(c)
            return {
                k: d[k]
                for k in (
                    "cameras",
                    "mounts",
                    "prior_mode",
                    "cost",
                    "rmse_tr",
                    "rmse_tr_ci95",
                    "rmse_tr_upper",
                    "occluders",
                    "runs",
                    "predicted_rmse",
                    "by_crowd",
                )
            }

        fid = self.fidelity
        return {
            "room": self.room.name,
            "room_file": self.room.source,
            "units": self.room.units,
            "currency": self.room.costs.currency,
            "target_rmse": self.target_rmse,
            "occluders": list(self.crowd_levels),
            "confidence": self.confidence,
            "fidelity": fid.name,
            "fidelity_settings": {
                "screen": {
                    "particles": fid.screen_particles,
                    "steps": fid.screen_steps,
                    "runs": fid.screen_runs,
                },
                "refine": {
                    "particles": fid.particles,
                    "steps": fid.steps,
                    "min_runs": fid.min_runs,
                    "max_runs": fid.max_runs,
                    "tight": fid.tight,
                },
            },
            "feasible": self.feasible,
            "recommendation": rec(self.recommendation),
            "best_achievable": rec(self.best_achievable),
            "needed": list(self.needed),
            "one_camera_less": rec(self.neighbours.get("one_less")),
            "one_camera_more": rec(self.neighbours.get("one_more")),
            "configurations": [self.config_dict(c) for c in self.configurations],
            "pareto": [
                {
                    "cameras": c.n_cameras,
                    "mounts": list(c.mounts),
                    "prior_mode": c.prior.spec,
                    "cost": c.cost,
                    "rmse_tr": c.worst_mean(),
                    "stage": c.stage,
                }
                for c in self.pareto
            ],
            "sensitivity": [self.config_dict(c) for c in self.sensitivity],
            "required_rmse_occ": [
                {
                    "cameras": r.n_cameras,
                    "mounts": list(r.mounts),
                    "rmse_occ_needed": r.rmse_occ_needed,
                    "no_priors_needed": r.no_priors_needed,
                    "rmse_max": _finite(r.rmse_max),
                    "curve": [list(p) for p in r.curve],
                }
                for r in self.required
            ],
            "placement": [
                {
                    "cameras": n,
                    "mounts": list(s.mount_ids),
                    "objective": s.value,
                    "bound": s.bound,
                    "gap": s.gap,
                    "rounded_objective": s.rounded_value,
                    "swaps": s.swaps,
                    "predicted_rmse": self.model.predicted_rmse(s.indices),
                }
                for n, s in sorted(self.selections.items())
            ],
            "prediction": self.prediction,
            "seconds": self.seconds,
            "runs_computed": self.runs_computed,
            "runs_cached": self.runs_cached,
        }


def _finite(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def _pair(p: tuple[float, float]) -> list[float | None]:
    return [_finite(p[0]), _finite(p[1])]


def parse_occluders(spec: str | int | None, room: Room) -> tuple[int, ...]:
    """`--occluders M` or `A:B` -> the crowd sizes to evaluate (A, the midpoint, B for a range)."""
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
        raise InputError(f"--occluders: {spec!r} is not a number M or a range A:B") from None
    if a < 0 or b < a:
        raise InputError(f"--occluders: {spec!r} must be M >= 0 or A:B with 0 <= A <= B")
    return tuple(sorted({a, (a + b) // 2, b}))


# ---------------------------------------------------------------------------------------------
# Racing
# ---------------------------------------------------------------------------------------------


class _Race:
    """The state of one planning race: configurations, and an evaluator wrapper that never asks for
    the same runs twice."""

    def __init__(
        self,
        room: Room,
        evaluator: Evaluator,
        fidelity: Fidelity,
        confidence: float,
        target: float,
        levels: tuple[int, ...],
        on_stage: Callable[[str], None],
    ) -> None:
        self.room, self.evaluator, self.fid = room, evaluator, fidelity
        self.confidence, self.target, self.levels = confidence, target, levels
        self.on_stage = on_stage

    def screen(self, configs: Sequence[Configuration]) -> None:
        f, m = self.fid, max(self.levels)
        todo = [c for c in configs if m not in c.screen]
        reqs = [
            EvalRequest(
                c.mounts, c.prior.spec, m, f.screen_particles, f.screen_steps, f.screen_runs
            )
            for c in todo
        ]
        for c, s in zip(todo, self._eval(reqs), strict=True):
            c.screen[m] = s

    def refine(
        self, configs: Sequence[Configuration], runs: int, levels: Sequence[int] | None = None
    ) -> None:
        """Make sure each configuration has at least `runs` refined runs at every level."""
        f = self.fid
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
            if c.status in ("screened", "finalist"):
                c.status = "refined"

    def _eval(self, reqs: list[EvalRequest]) -> list[Samples]:
        if not reqs:
            return []
        out = self.evaluator(self.room, reqs)
        if len(out) != len(reqs):
            raise RuntimeError("evaluator returned a wrong number of results")
        return out

    def decided(self, c: Configuration) -> bool:
        """True when every crowd level's interval lies on one side of the target (or max runs)."""
        for s in c.refined.values():
            lo, hi = s.bounds(self.confidence)
            if lo <= self.target < hi and s.runs < self.fid.max_runs:
                return False
        return True

    def add_runs_until_decided(self, configs: Sequence[Configuration]) -> None:
        while True:
            pending = [c for c in configs if not self.decided(c)]
            if not pending:
                return
            nxt = min(
                self.fid.max_runs, max(s.runs for c in pending for s in c.refined.values()) + 2
            )
            self.refine(pending, nxt)


def paired_better(a: Samples, b: Samples, confidence: float) -> bool:
    """True when `a` has clearly lower RMSE_tr than `b` on the same seeds: the one-sided upper
    confidence bound of mean(a_r - b_r) over common runs is below 0."""
    n = min(a.runs, b.runs)
    if n < 2:
        return False
    d = np.asarray(a.rmse_tr[:n]) - np.asarray(b.rmse_tr[:n])
    return t_interval(d, confidence, two_sided=False).upper < 0


def prune_screened(
    configs: Sequence[Configuration], target: float, confidence: float, slack: float = 0.0
) -> None:
    """Mark configurations clearly infeasible (lower bound above target x (1 + slack)) or dominated
    (one costing no more is clearly better on the same seeds)."""
    live = [c for c in configs if c.screen]
    for c in live:
        s = next(iter(c.screen.values()))
        if s.bounds(confidence)[0] > target * (1.0 + slack):
            c.status, c.note = "infeasible", "screening: lower confidence bound above the target"
    by_cost = sorted(live, key=lambda c: (c.cost, c.worst_mean()))
    for b in by_cost:
        if b.status != "screened":
            continue
        sb = next(iter(b.screen.values()))
        for a in by_cost:
            if a is b or a.cost > b.cost:
                continue
            sa = next(iter(a.screen.values()))
            if paired_better(sa, sb, confidence):
                b.status, b.note = "dominated", f"screening: {a.label} costs no more and is better"
                break


def prune_refined(configs: Sequence[Configuration], confidence: float) -> None:
    """Mark a refined configuration dominated when another refined one costing no more is clearly
    better on the same seeds at every crowd size (paired upper bound of the difference below 0): if
    it met the target, so would the other, at no more cost, so it needs no more runs."""
    refined = [c for c in configs if c.refined and c.status != "dominated"]
    for b in refined:
        for a in refined:
            if a is b or a.cost > b.cost or a.status == "dominated":
                continue
            if all(
                m in a.refined and paired_better(a.refined[m], s, confidence)
                for m, s in b.refined.items()
            ):
                b.status, b.note = "dominated", f"refined: {a.label} costs no more and is better"
                break


def pareto_front(configs: Sequence[Configuration]) -> list[Configuration]:
    """Configurations no other beats on both cost and (worst-case mean) RMSE_tr, by cost."""
    pts = [c for c in configs if c.results()]
    pts.sort(key=lambda c: (c.cost, c.worst_mean()))
    front: list[Configuration] = []
    best = math.inf
    for c in pts:
        if c.worst_mean() < best - 1e-12:
            front.append(c)
            best = c.worst_mean()
    return front


def required_prior(
    configs: Sequence[Configuration], target: float, n_values: Sequence[int]
) -> list[RequiredPrior]:
    """For each N, the largest RMSE_occ at which the interpolated RMSE_tr(RMSE_occ) curve of the best
    camera set of that size still meets the target (from the screening runs: one fidelity for
    every point; perfect is RMSE_occ = 0, none is RMSE_max)."""
    out = []
    for n in n_values:
        best: RequiredPrior | None = None
        by_cams: dict[tuple[str, ...], list[Configuration]] = {}
        for c in configs:
            if c.n_cameras == n and c.prior.kind in ("none", "sensors", "perfect") and c.screen:
                by_cams.setdefault(c.mounts, []).append(c)
        for mounts, cs in by_cams.items():
            pts = []
            rmse_max = math.nan
            for c in cs:
                s = next(iter(c.screen.values()))
                if c.prior.kind == "perfect":
                    x = 0.0
                elif c.prior.kind == "none":
                    x = s.rmse_max if math.isfinite(s.rmse_max) else s.mean_occ
                    rmse_max = x
                else:
                    x = s.mean_occ
                if math.isfinite(s.rmse_max):
                    rmse_max = s.rmse_max
                if math.isfinite(x):
                    pts.append((float(x), s.mean))
            pts.sort()
            if not pts or (pts[0][0] > 0.0 and pts[0][1] > target):
                continue  # without a perfect-priors point a miss says nothing about reachability
            needed = _largest_meeting(pts, target)
            r = RequiredPrior(
                n_cameras=n,
                mounts=mounts,
                rmse_occ_needed=needed,
                rmse_max=rmse_max,
                curve=tuple(pts),
                no_priors_needed=needed is not None
                and any(c.prior.kind == "none" for c in cs)
                and pts[-1][1] <= target,
            )
            if best is None or _rank_needed(r) > _rank_needed(best):
                best = r
        if best is not None:
            out.append(best)
    return out


def _rank_needed(r: RequiredPrior) -> float:
    return -1.0 if r.rmse_occ_needed is None else r.rmse_occ_needed


def _largest_meeting(pts: list[tuple[float, float]], target: float) -> float | None:
    """Largest x such that the piecewise-linear curve through pts stays <= target on [pts[0].x, x]."""
    x0, y0 = pts[0]
    if y0 > target:
        return None
    for (xa, ya), (xb, yb) in zip(pts, pts[1:], strict=False):
        if yb > target:
            if yb == ya:
                return xa
            return xa + (target - ya) * (xb - xa) / (yb - ya)
    return pts[-1][0]


# ---------------------------------------------------------------------------------------------
# plan()
# ---------------------------------------------------------------------------------------------


def plan(
    room: Room,
    target_rmse: float,
    occluders: int | str | Sequence[int] | None = None,
    *,
    max_cameras: int | None = None,
    min_cameras: int = 2,
    confidence: float = 0.95,
    fidelity: str | Fidelity = DEFAULT_FIDELITY,
    evaluator: Evaluator | None = None,
    visual_hull: bool | None = None,
    n_grid: int = placement.DEFAULT_GRID_POINTS,
    batch: int = 4,
    on_stage: Callable[[str], None] | None = None,
) -> Plan:
    """Recommend the cheapest deployment meeting `target_rmse` (see the module docstring).

    `occluders`: a crowd size, a list of them, or "A:B" (A, midpoint, B; the worst case governs).
    `evaluator`: maps (room, [EvalRequest]) to [Samples]; default `EngineEvaluator()` (no store).
    `batch`: configurations refined at a time (more keeps a large cluster busy; fewer wastes fewer
    runs on configurations a cheaper one makes moot).
    """
    t0 = time.perf_counter()
    say = on_stage or (lambda _msg: None)
    if not (math.isfinite(target_rmse) and target_rmse > 0):
        raise InputError(f"--target-rmse: must be a positive number, got {target_rmse!r}")
    if not 0.5 <= confidence < 1:
        raise InputError(f"--confidence: must be in [0.5, 1), got {confidence!r}")
    fid = fidelity_of(fidelity)
    if occluders is None or isinstance(occluders, int | str):
        levels = parse_occluders(occluders, room)
    else:
        levels = tuple(sorted({int(m) for m in occluders}))
        if not levels or min(levels) < 0:
            raise InputError("--occluders: crowd sizes must be >= 0")
    k = len(room.mounts)
    kmax = k if max_cameras is None else int(max_cameras)
    if kmax < 1:
        raise InputError(f"--max-cameras: must be at least 1, got {max_cameras!r}")
    kmax = min(kmax, k)
    nmin = min(max(1, min_cameras), kmax)
    n_values = list(range(nmin, kmax + 1))
    evaluator = evaluator or EngineEvaluator()

    say(f"placement: information model at M = {max(levels)}, N = {nmin}..{kmax}")
    model, selections, cands = _placements(room, max(levels), n_grid, tuple(n_values))
    selections = dict(selections)
    priors = prior_options(room, visual_hull)
    configs = [Configuration(c, p) for c in cands for p in priors]
    race = _Race(room, evaluator, fid, confidence, target_rmse, levels, say)
    batch = max(1, int(batch))

    _screen_by_camera_count(race, configs, n_values, say)
    prune_screened(configs, target_rmse, confidence, fid.screen_slack)

    # Refine in order of cost until the cheapest configuration that meets the target is known.
    pool = sorted(
        (c for c in configs if c.status == "screened"), key=lambda c: (c.cost, c.worst_mean())
    )
    for c in pool:
        c.status = "finalist"
    best = _race_by_cost(race, configs, pool, batch, say)
    for c in pool:
        if c.status == "finalist":
            c.status, c.note = "not refined", "costs more than the recommendation"
    for c in configs:
        if c.refined and c.status == "refined":
            c.status = "meets target" if c.meets(target_rmse, confidence) else "misses target"

    best_achievable = None
    needed: list[str] = []
    if best is None:
        say("no configuration meets the target: refining the best achievable")
        best_achievable = _best_achievable(race, configs)
        needed = []  # filled after the sensitivity runs
    else:
        best.status = "recommended"
    chosen = best or best_achievable

    # One camera more / less with the same prior mode.
    neighbours: dict[str, Configuration | None] = {"one_less": None, "one_more": None}
    if chosen is not None:
        for key, dn in (("one_less", -1), ("one_more", 1)):
            nb = _neighbour(configs, chosen, dn)
            if nb is not None:
                race.refine([nb], fid.min_runs)
                if nb.status in (
                    "not refined",
                    "dominated",
                    "infeasible",
                    "screened",
                    "not screened",
                ):
                    nb.note = (
                        nb.note + "; " if nb.note else ""
                    ) + f"refined as one camera {key[4:]}"
                    nb.status = (
                        "meets target" if nb.meets(target_rmse, confidence) else "misses target"
                    )
            neighbours[key] = nb

    # Crowd sensitivity (Fig. 12): the chosen configuration (and the extremes) across crowd sizes.
    sensitivity: list[Configuration] = []
    if chosen is not None:
        sens_levels = list(levels)
        if len(levels) == 1:
            m = levels[0]
            sens_levels = sorted({max(0, round(m / 2)), m, round(1.5 * m) if m else 10})
        say(f"crowd sensitivity at M = {', '.join(map(str, sens_levels))}")
        group = [chosen]
        if fid.sensitivity_extremes:
            for kind in ("none", "perfect"):
                ex = next(
                    (c for c in configs if c.mounts == chosen.mounts and c.prior.kind == kind), None
                )
                if ex is not None and ex is not chosen:
                    group.append(ex)
        sens = []
        for c in group:
            cc = Configuration(c.cameras, c.prior, status="sensitivity")
            cc.refined = dict(c.refined)
            sens.append(cc)
        race.refine(sens, fid.min_runs, sens_levels)
        sensitivity = sens

    if best is None and chosen is not None:
        needed = _what_is_needed(
            room, chosen, sensitivity, target_rmse, confidence, kmax, priors, levels
        )

    required = required_prior(configs, target_rmse, n_values)
    prediction = _prediction_quality(configs)
    pareto = pareto_front(configs)
    computed = getattr(evaluator, "computed", 0)
    cached = getattr(evaluator, "cached", 0)
    return Plan(
        room=room,
        target_rmse=float(target_rmse),
        crowd_levels=levels,
        confidence=confidence,
        fidelity=fid,
        max_cameras=kmax,
        model=model,
        selections=selections,
        candidates=cands,
        priors=priors,
        configurations=configs,
        recommendation=best,
        best_achievable=best_achievable,
        neighbours=neighbours,
        sensitivity=sensitivity,
        required=required,
        pareto=pareto,
        needed=needed,
        prediction=prediction,
        seconds=time.perf_counter() - t0,
        runs_computed=computed,
        runs_cached=cached,
    )


def _best_camera_set(screened: Sequence[Configuration], m: int) -> tuple[str, ...]:
    """The camera set with the lowest mean screened RMSE_tr over the prior modes screened for every
    camera set of the group (the predicted RMSE breaks ties and decides when none is common)."""
    kinds: dict[tuple[str, ...], dict[str, float]] = {}
    pred: dict[tuple[str, ...], float] = {}
    for c in screened:
        kinds.setdefault(c.mounts, {})[c.prior.spec] = c.screen[m].mean
        pred[c.mounts] = c.cameras.predicted_rmse
    common = set.intersection(*(set(v) for v in kinds.values()))

    def score(k: tuple[str, ...]) -> tuple[float, float, tuple[str, ...]]:
        s = float(np.mean([kinds[k][p] for p in common])) if common else 0.0
        return (s, pred[k], k)

    return min(kinds, key=score)


def _extremes_leave_open(
    extremes: Sequence[Configuration], mounts: tuple[str, ...], race: _Race, m: int
) -> bool:
    """False when the extremes decide every prior mode of this camera set: perfect priors clearly
    miss the target (lower bound above target x (1 + slack): no mode can meet it), or no priors
    clearly meet it (upper bound at or below the target: dearer modes cannot be recommended)."""
    for c in extremes:
        if c.mounts != mounts or m not in c.screen:
            continue
        lo, hi = c.screen[m].bounds(race.confidence)
        if c.prior.kind == "perfect" and lo > race.target * (1.0 + race.fid.screen_slack):
            return False
        if c.prior.kind == "none" and hi <= race.target:
            return False
    return True


def _screen_by_camera_count(
    race: _Race,
    configs: list[Configuration],
    n_values: Sequence[int],
    say: Callable[[str], None],
) -> None:
    """Screen N = 2, 3, ... in turn, in two passes per N.

    1. Every camera set of size N with the two extremes, `none` and `perfect` (the cheapest runs).
    2. The other prior modes (sensor levels, visual hull) for the best camera set of size N (lowest
       mean RMSE_tr over the extremes) and any cheaper one, unless the extremes already decide them
       (`_extremes_leave_open`). RMSE_tr falls as the priors get more accurate, so a camera set
       beaten at both extremes is not simulated with the modes in between.

    Once some configuration is clearly feasible at screening (upper bound at or below the target),
    configurations costing more cannot be recommended: of those only the camera set with the best
    predicted RMSE for each N is screened, which keeps the trade-off figures complete."""
    f = race.fid
    m = max(race.levels)
    cut = math.inf
    extreme_kinds = ("none", "perfect")
    for n in n_values:
        group = [c for c in configs if c.n_cameras == n]
        if not group:
            continue
        best_pred = min(group, key=lambda c: (c.cameras.predicted_rmse, c.mounts)).mounts
        allowed = [c for c in group if c.cost <= cut or c.mounts == best_pred]
        for c in group:
            if c not in allowed:
                c.status = "not screened"
                c.note = "costs more than a configuration already meeting the target"
        extremes = [c for c in allowed if c.prior.kind in extreme_kinds]
        if extremes:
            say(
                f"screening N = {n}: {len(extremes)} configurations with none/perfect priors "
                f"({f.screen_runs} runs x {f.screen_steps} steps, L = {f.screen_particles})"
            )
            race.screen(extremes)
            best = _best_camera_set(extremes, m)
            best_cost = next(c.cameras.camera_cost for c in group if c.mounts == best)
            rest = []
            for c in allowed:
                if c.prior.kind in extreme_kinds:
                    continue
                if not (c.mounts == best or c.cameras.camera_cost < best_cost):
                    c.status = "not screened"
                    c.note = f"camera set {','.join(best)} is better with none and perfect priors"
                    continue
                undecided = _extremes_leave_open(extremes, c.mounts, race, m)
                if undecided:
                    rest.append(c)
                else:
                    c.status = "not screened"
                    c.note = (
                        "not needed: perfect priors clearly miss the target with these cameras, "
                        "or no priors already clearly meet it"
                    )
        else:
            rest = allowed
        if rest:
            say(
                f"screening N = {n}: {len(rest)} configurations with the other prior modes "
                f"({f.screen_runs} runs x {f.screen_steps} steps, L = {f.screen_particles})"
            )
            race.screen(rest)
        for c in group:
            if c.screen and c.screen[m].bounds(race.confidence)[1] <= race.target:
                cut = min(cut, c.cost)


@lru_cache(maxsize=8)
def _placements(
    room: Room, n_occluders: int, n_grid: int, n_values: tuple[int, ...]
) -> tuple[placement.InformationModel, dict[int, placement.Selection], list[CameraCandidate]]:
    """The information model, the optimised selections and the camera candidates (cached: they
    depend only on the room's geometry, the crowd size and N)."""
    model = placement.information_model(room, n_occluders, n_grid=n_grid)
    selections: dict[int, placement.Selection] = {}
    cands = camera_candidates(room, model, n_values, selections)
    return model, selections, cands


def _cheapest_meeting(
    configs: Sequence[Configuration], target: float, confidence: float
) -> Configuration | None:
    ok = [c for c in configs if c.meets(target, confidence)]
    return min(ok, key=lambda c: (c.cost, c.worst_mean(), c.mounts)) if ok else None


def _race_by_cost(
    race: _Race,
    configs: Sequence[Configuration],
    pool: Sequence[Configuration],
    batch: int,
    say: Callable[[str], None],
) -> Configuration | None:
    """Refine the pool in order of cost, at most `batch` configurations at a time: each round takes
    the cheapest configurations still open (not refined yet, or refined with an interval that
    straddles the target and runs to spare) that could beat the best one found so far, refines new
    ones with `min_runs` runs and gives undecided ones two more. When nothing cheaper is open, the
    best one is tightened (`_tighten`); if it then misses the target the race goes on."""
    f = race.fid
    best: Configuration | None = None
    while True:
        prune_refined(pool, race.confidence)
        open_ = [
            c
            for c in pool
            if (best is None or (c.cost, c.worst_mean()) <= (best.cost, best.worst_mean()))
            and c is not best
            and c.status != "dominated"
            and not (c.refined and race.decided(c))
        ]
        if not open_:
            if best is None:
                return None
            tight = _tighten(race, configs, best)
            if tight is best:
                return best
            best = tight
            continue
        chunk = open_[:batch]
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
            runs = min(f.max_runs, max(s.runs for c in more for s in c.refined.values()) + 2)
            say(f"{len(more)} configurations undecided: {runs} runs each")
            race.refine(more, runs)
        if sum(s.runs for c in chunk for s in c.refined.values()) == before:
            raise RuntimeError("planner: the evaluator returned no new runs")
        best = _cheapest_meeting(configs, race.target, race.confidence)


def _tighten(
    race: _Race, configs: Sequence[Configuration], best: Configuration
) -> Configuration | None:
    """Add runs to the recommendation until its 95% interval is tight (half-width <= tight x mean)
    or max runs; return the cheapest meeting configuration afterwards (None if it no longer does)."""
    f = race.fid
    while True:
        _, s, _ = best.worst(race.confidence)
        lo, hi = s.ci95()
        if s.runs >= f.max_runs or (hi - lo) / 2 <= f.tight * s.mean:
            break
        race.refine([best], min(f.max_runs, s.runs + 2))
    return _cheapest_meeting(configs, race.target, race.confidence)


def _best_achievable(race: _Race, configs: Sequence[Configuration]) -> Configuration | None:
    """Refine the three configurations with the lowest screened RMSE_tr; return the lowest."""
    screened = sorted((c for c in configs if c.screen), key=lambda c: c.worst_mean())[:3]
    if not screened:
        return None
    race.refine(screened, race.fid.min_runs)
    for c in screened:
        if c.status in ("infeasible", "dominated", "not refined", "finalist"):
            c.status = "misses target"
    best = min(screened, key=lambda c: (c.worst_mean(), c.cost))
    best.status = "best achievable"
    return best


def _neighbour(
    configs: Sequence[Configuration], chosen: Configuration, dn: int
) -> Configuration | None:
    """The configuration with one camera more/less and the same prior mode: the refined one with the
    lowest RMSE if any, else the screened one with the lowest RMSE."""
    n = chosen.n_cameras + dn
    same = [c for c in configs if c.n_cameras == n and c.prior.spec == chosen.prior.spec]
    if not same:
        return None

    def rank(c: Configuration) -> tuple:
        m = c.worst_mean()
        return (not c.refined, not c.screen, m if math.isfinite(m) else math.inf, c.cost, c.mounts)

    return min(same, key=rank)


def _what_is_needed(
    room: Room,
    best: Configuration,
    sensitivity: Sequence[Configuration],
    target: float,
    confidence: float,
    kmax: int,
    priors: Sequence[PriorOption],
    levels: Sequence[int],
) -> list[str]:
    """What would make the target reachable: a looser target, a smaller crowd (from the sensitivity
    runs below the design crowd), more cameras, better priors."""
    out = []
    ub = best.upper(confidence)
    out.append(
        f"a target of at least {ub:.3g} {room.units} (the best configuration's upper confidence bound)"
    )
    base = next((c for c in sensitivity if c.key == best.key), None)
    if base is not None:
        smallest = min(levels)
        ok = [
            m
            for m, s in sorted(base.refined.items())
            if m < smallest and s.bounds(confidence)[1] <= target
        ]
        if ok:
            out.append(f"a crowd of at most about {max(ok)} people (meets the target there)")
        else:
            out.append("a smaller crowd than any evaluated")
    if kmax < len(room.mounts):
        out.append(
            f"more than {kmax} cameras (--max-cameras; the room has {len(room.mounts)} mounts)"
        )
    else:
        out.append(f"more camera mounts than the room's {len(room.mounts)}, or better-placed ones")
    if not any(p.kind == "perfect" for p in priors):
        out.append("more accurate occluder priors than the room's costs list")
    return out


def _prediction_quality(configs: Sequence[Configuration]) -> dict[str, float]:
    """How well the predicted RMSE (information bound) ranks and scales the simulated RMSE_tr of the
    camera sets: Spearman rank correlation and the mean ratio simulated / predicted, per prior mode
    (screening runs, so every camera set is compared at one fidelity)."""
    out: dict[str, float] = {}
    by_prior: dict[str, list[tuple[float, float]]] = {}
    for c in configs:
        if c.screen:
            s = next(iter(c.screen.values()))
            by_prior.setdefault(c.prior.spec, []).append((c.cameras.predicted_rmse, s.mean))
    for spec, pts in by_prior.items():
        if len(pts) >= 3:
            pred, sim = np.array(pts).T
            rho = stats.spearmanr(pred, sim).statistic
            out[f"spearman[{spec}]"] = float(rho) if math.isfinite(rho) else math.nan
            out[f"ratio[{spec}]"] = float(np.exp(np.mean(np.log(sim / pred))))
    return out
