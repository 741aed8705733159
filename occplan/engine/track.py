"""R full runs of one configuration, kept in detail (what `occplan track` shows; sections 4-5).

`track_runs` simulates run r of a configuration with the world seed `run_seed(seed, r)` (as a
sweep does), keeps every run's `RunResult` and run 0's `RunDetail` (trace, priors, estimates, for
a plot), and summarises them: mean RMSE_tr over runs with its two-sided Student-t 95% interval
(`occplan.engine.stats.t_interval`), mean RMSE_occ and RMSE_max, the means of P95, track loss and
ANEES (with the chi-square band of a consistent filter, `occplan.engine.metrics.anees_bounds`) and
of each zone's metrics, recoveries and timings. The room's
geometry for the cameras (`occplan.model.scene.Scene`: visibility map, free floor) is derived once
and shared by the runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from occplan.engine.metrics import anees_bounds
from occplan.engine.run import RunDetail, RunResult, run_detailed
from occplan.engine.stats import Interval, t_interval
from occplan.engine.summary import finite_mean, mean_zones
from occplan.errors import ParameterError
from occplan.model.room import Room
from occplan.model.scene import CameraChoice, Scene
from occplan.prior_spec import PriorSpec
from occplan.seeding import run_seed
from occplan.tracking.filter import TrackerSettings

__all__ = ["TrackProgress", "TrackSummary", "track_runs"]


class TrackProgress(Protocol):
    """Hears of the runs' progress: `run_started(run, steps)`, `advanced(steps)` as the tracker
    goes, `run_finished(run)`. The CLI draws it as progress bars."""

    def run_started(self, run: int, steps: int) -> None: ...

    def advanced(self, steps: int) -> None: ...

    def run_finished(self, run: int) -> None: ...


@dataclass(frozen=True, eq=False)
class TrackSummary:
    """The runs of one configuration: each run's result and seed, run 0 in detail, aggregates."""

    cameras: tuple[str, ...]  # mount ids
    prior: PriorSpec
    n_occluders: int
    steps: int
    settings: TrackerSettings
    seed: int  # base seed; run r used run_seed(seed, r)
    seeds: tuple[int, ...]
    results: tuple[RunResult, ...]
    first: RunDetail  # run 0, for plots
    rmse_tr: Interval  # mean RMSE_tr over runs and its two-sided 95% interval
    rmse_occ: float  # mean over runs
    rmse_max: float  # mean over runs
    recoveries: int  # total over runs
    seconds: float  # total over runs
    ms_per_step: float  # mean over runs (the tracker alone)
    p95_error: float = math.nan  # mean over runs of each run's 95th-percentile error
    track_loss: float = math.nan  # mean over runs of the share of steps lost
    track_loss_distance: float = math.nan  # the error above which a step is lost
    anees: float = math.nan  # mean over runs of each run's ANEES
    anees_bounds: tuple[float, float] = (math.nan, math.nan)  # 95% band of a consistent filter
    zones: dict[str, dict[str, float]] = field(default_factory=dict)  # per-zone means over runs

    @property
    def runs(self) -> int:
        return len(self.results)

    @property
    def rmse_tr_runs(self) -> list[float]:
        return [r.rmse_tr for r in self.results]


def track_runs(
    room: Room,
    cameras: CameraChoice,
    n_occluders: int | None,
    prior: PriorSpec | str,
    steps: int,
    runs: int = 1,
    seed: int = 0,
    settings: TrackerSettings | None = None,
    progress: TrackProgress | None = None,
) -> TrackSummary:
    """Runs 0..runs-1 of `cameras` with M = `n_occluders` people (None: the room's crowd.count),
    priors of mode `prior`, `steps` steps and the tracker `settings`, on the world seeds
    `run_seed(seed, r)`."""
    m = room.crowd.count if n_occluders is None else int(n_occluders)
    if m < 0:
        raise ParameterError("n_occluders", f"must not be negative, got {m}")
    if steps < 1:
        raise ParameterError("steps", f"must be at least 1, got {steps}")
    if runs < 1:
        raise ParameterError("runs", f"must be at least 1, got {runs}")
    spec = PriorSpec.of(prior)
    settings = TrackerSettings() if settings is None else settings
    scene = Scene(room, cameras)
    cams = scene.cameras

    results: list[RunResult] = []
    seeds: list[int] = []
    first: RunDetail | None = None
    for r in range(runs):
        seeds.append(run_seed(seed, r))
        if progress is not None:
            progress.run_started(r, steps)
        detail = run_detailed(
            room,
            cams,
            m,
            spec,
            steps,
            seeds[-1],
            settings,
            scene=scene,
            progress=None if progress is None else progress.advanced,
        )
        if progress is not None:
            progress.run_finished(r)
        results.append(detail.result)
        if r == 0:
            first = detail
    assert first is not None  # runs >= 1
    return TrackSummary(
        cameras=tuple(cams.ids),
        prior=spec,
        n_occluders=m,
        steps=steps,
        settings=settings,
        seed=seed,
        seeds=tuple(seeds),
        results=tuple(results),
        first=first,
        rmse_tr=t_interval([x.rmse_tr for x in results]),
        rmse_occ=float(np.mean([x.rmse_occ for x in results])),
        rmse_max=float(np.mean([x.rmse_max for x in results])),
        recoveries=int(sum(x.recoveries for x in results)),
        seconds=float(sum(x.seconds for x in results)),
        ms_per_step=float(np.mean([x.ms_per_step for x in results])),
        p95_error=finite_mean([x.p95_error for x in results]),
        track_loss=finite_mean([x.track_loss for x in results]),
        track_loss_distance=finite_mean([x.track_loss_distance for x in results]),
        anees=finite_mean([x.anees for x in results]),
        # the steps ANEES averaged (degenerate ones skipped), over all runs
        anees_bounds=anees_bounds(1, sum(steps - x.anees_skipped for x in results)),
        zones=mean_zones(x.zones for x in results),
    )
