"""One full simulation run: world -> occluder priors -> tracker -> `RunResult`.

`run_once` is what the experiment engine calls for every run of a sweep, in worker processes: a pure
function of its arguments (module-level, picklable arguments, no global state), with the randomness
split by concern: the world from `seed` (occplan.model.world's own streams), the priors from
`stream(seed, "priors")`, the tracker from `stream(seed, "tracker")`. So the same seed gives the
same people and measurements for every camera set and prior mode (common random numbers), and
changing the tracker's settings changes neither. The room's geometry for the run's cameras (the
visibility map, the free floor by clearance) is derived once, in one `occplan.model.scene.Scene`
handed to the world, the priors and the tracker.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np

from occplan.engine.metrics import run_metrics
from occplan.errors import ParameterError
from occplan.model.camera import Cameras
from occplan.model.room import Room
from occplan.model.scene import CameraChoice, Scene
from occplan.model.visibility import VisibilityMap
from occplan.model.world import WorldTrace, simulate_world
from occplan.prior_spec import PriorSpec
from occplan.priors.occluder_priors import OccluderPriors
from occplan.priors.produce import make_priors
from occplan.seeding import stream
from occplan.tracking.filter import TrackerSettings, TrackResult, track

__all__ = ["RunDetail", "RunResult", "run_detailed", "run_once"]


@dataclass(frozen=True)
class RunResult:
    """The small, serialisable outcome of one run (plain JSON via to_dict / from_dict).

    rmse_tr: RMS of the tracker's 2-D Euclidean error over all steps; rmse_occ / rmse_max: of the
    occluder priors (section 5); recoveries: re-seedings of the cloud; visibility: per camera id, the
    share of steps it saw the object or why not (fov, static, people, missed); seconds: the whole
    run; ms_per_step: the tracker alone. Beside RMSE_tr (`occplan.engine.metrics`, docs/metrics.md):
    p95_error (95th percentile of the per-step error), track_loss (share of steps with an error
    above track_loss_distance), anees (average NEES of the posterior, 1 when consistent;
    anees_skipped steps had a degenerate covariance), zones ({name: {rmse, p95, dori_probability,
    steps}} per room zone). Records stored before these existed read back as NaN / 0 / {}."""

    rmse_tr: float
    rmse_occ: float
    rmse_max: float
    recoveries: int
    visibility: dict[str, dict[str, float]]
    seconds: float
    ms_per_step: float
    sir_fallbacks: int = 0  # steps whose first-stage weights were all zero (plain SIR that step)
    global_reseeds: int = 0  # recoveries that needed a re-seed from the current step alone
    unseen_share: float = 0.0  # share of steps no camera saw the object
    likelihood_ms_per_step: float = 0.0  # the likelihood evaluations alone, per step
    p95_error: float = math.nan
    track_loss: float = math.nan
    track_loss_distance: float = math.nan
    anees: float = math.nan
    anees_skipped: int = 0
    zones: dict[str, dict[str, float]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["visibility"] = {k: dict(v) for k, v in self.visibility.items()}
        d["zones"] = {k: dict(v) for k, v in self.zones.items()}
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RunResult:
        known = {f.name for f in fields(cls)}
        # the store writes non-finite numbers as null: read them back as NaN
        kw: dict[str, Any] = {k: math.nan if v is None else v for k, v in d.items() if k in known}
        kw["recoveries"] = int(kw.get("recoveries", 0))
        kw["sir_fallbacks"] = int(kw.get("sir_fallbacks", 0))
        kw["global_reseeds"] = int(kw.get("global_reseeds", 0))
        kw["anees_skipped"] = int(kw.get("anees_skipped", 0))
        kw["visibility"] = {str(k): dict(v) for k, v in dict(kw.get("visibility", {})).items()}
        kw["zones"] = {
            str(k): {
                n: (int(x) if n == "steps" else math.nan if x is None else float(x))
                for n, x in dict(v).items()
            }
            for k, v in dict(kw.get("zones", {})).items()
        }
        return cls(**kw)


@dataclass(frozen=True, eq=False)
class RunDetail:
    """Everything a run produced, for plots and inspection (not meant for the results store)."""

    result: RunResult
    trace: WorldTrace
    priors: OccluderPriors
    track: TrackResult
    cameras: Cameras


def run_detailed(
    room: Room,
    cameras: CameraChoice,
    n_occluders: int,
    prior: PriorSpec | str,
    steps: int,
    seed: int,
    settings: TrackerSettings | None = None,
    *,
    scene: Scene | None = None,
    visibility: VisibilityMap | None = None,
    progress: Callable[[int], None] | None = None,
    object_path: Any = None,
) -> RunDetail:
    """`run_once` keeping the trace, the priors and the estimates.

    The room's geometry for these cameras (visibility map, free floor) is derived once, in one
    `Scene` handed to the world, the priors and the tracker: `scene` when given, else one built
    here (from `visibility` too, when given)."""
    t0 = time.perf_counter()
    settings = TrackerSettings() if settings is None else settings
    if isinstance(settings, dict):
        settings = TrackerSettings.from_dict(settings)
    spec = PriorSpec.of(prior)
    if steps < 1:
        raise ParameterError("steps", f"must be at least 1, got {steps}")
    scene = Scene.of(room, cameras, scene=scene, visibility=visibility)
    cams = scene.cameras
    path = None if object_path is None else np.asarray(object_path, dtype=float)
    trace = simulate_world(room, cams, n_occluders, steps, seed, object_path=path, scene=scene)
    pri = make_priors(trace, spec, room, stream(seed, "priors"), scene=scene)
    res = track(
        room,
        cams,
        trace,
        pri,
        settings,
        stream(seed, "tracker"),
        progress=progress,
        scene=scene,
    )
    metrics = run_metrics(room, cams, trace, res.estimates, res.covariances)
    result = RunResult(
        rmse_tr=res.rmse_tr,
        rmse_occ=float(pri.rmse_occ),
        rmse_max=float(pri.rmse_max),
        recoveries=int(res.recoveries),
        visibility=trace.visibility_stats(),
        seconds=time.perf_counter() - t0,
        ms_per_step=res.ms_per_step,
        sir_fallbacks=int(res.sir_fallbacks),
        global_reseeds=int(res.global_reseeds),
        unseen_share=float(trace.unseen_share()),
        likelihood_ms_per_step=float(res.likelihood_ms_per_step),
        p95_error=metrics.p95_error,
        track_loss=metrics.track_loss,
        track_loss_distance=metrics.track_loss_distance,
        anees=metrics.anees,
        anees_skipped=metrics.anees_skipped,
        zones=metrics.zones,
    )
    return RunDetail(result=result, trace=trace, priors=pri, track=res, cameras=cams)


def run_once(
    room: Room,
    cameras: CameraChoice,
    n_occluders: int,
    prior: PriorSpec | str,
    steps: int,
    seed: int,
    settings: TrackerSettings | None = None,
    **world_options: Any,
) -> RunResult:
    """One run: the world of `seed` (M = n_occluders people, `steps` steps) seen by `cameras`, the
    priors of mode `prior`, the ASIR tracker with `settings`. World options: `object_path` (a
    scripted path for the object, section 6), `scene`, `visibility`, `progress` (as in
    `run_detailed`)."""
    unknown = set(world_options) - {"object_path", "scene", "visibility", "progress"}
    if unknown:
        raise ParameterError(
            "world_options", f"unknown world option(s) {', '.join(sorted(unknown))}"
        )
    detail = run_detailed(room, cameras, n_occluders, prior, steps, seed, settings, **world_options)
    return detail.result
