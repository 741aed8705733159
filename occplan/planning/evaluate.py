"""How the planner asks for simulations: requests, per-run samples, the evaluator protocol and the
default evaluator (the experiment engine with its results store).

Run r of every request uses the world seed `run_seed(base_seed, r)`: common random numbers, so two
configurations compared on the same runs differ only by what they are (docs/planner.md, step 3).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from occplan.engine.run import RunResult
from occplan.engine.stats import t_interval
from occplan.engine.sweep import Sweep, run_sweep
from occplan.model.room import Room
from occplan.prior_spec import PriorSpec

__all__ = ["METRICS", "ZONE_METRICS", "EngineEvaluator", "EvalRequest", "Evaluator", "Samples"]


@dataclass(frozen=True)
class EvalRequest:
    """Runs 0 .. runs-1 of one configuration at one crowd size and one fidelity."""

    cameras: tuple[str, ...]
    prior: PriorSpec
    n_occluders: int
    particles: int
    steps: int
    runs: int


#: The per-run metrics a requirement can be judged on (`Samples.metric`): RMSE_tr, the 95th
#: percentile of the per-step error, the track-loss share, ANEES, and per zone its RMSE, P95 and
#: DORI probability (`RunResult.zones`).
METRICS = ("rmse_tr", "p95_error", "track_loss", "anees")
ZONE_METRICS = {"zone_rmse": "rmse", "zone_p95": "p95", "zone_dori": "dori_probability"}


@dataclass(frozen=True)
class Samples:
    """Per-run results of an `EvalRequest` (run r of every configuration shares its world seed).

    Beside RMSE_tr (issue 14): per run the P95 error, the track-loss share, ANEES and the zones'
    {name: {rmse, p95, dori_probability, steps}}; empty when the evaluator does not give them."""

    rmse_tr: tuple[float, ...]
    rmse_occ: tuple[float, ...] = ()
    rmse_max: float = math.nan
    p95_error: tuple[float, ...] = ()
    track_loss: tuple[float, ...] = ()
    anees: tuple[float, ...] = ()
    zones: tuple[Mapping[str, Mapping[str, float]], ...] = ()

    def metric(self, kind: str, zone: str = "") -> tuple[float, ...]:
        """The finite per-run values of one metric (`METRICS`, or a `ZONE_METRICS` key of `zone`;
        a run whose person never entered the zone gives none)."""
        if kind in ZONE_METRICS:
            key = ZONE_METRICS[kind]
            raw = [_nan_if_missing(z.get(zone, {}).get(key)) for z in self.zones]
        else:
            raw = [_nan_if_missing(v) for v in getattr(self, kind)]
        return tuple(v for v in raw if math.isfinite(v))

    def metric_interval(self, kind: str, confidence: float, zone: str = "") -> tuple[float, ...]:
        """(mean, lower, upper): the one-sided bounds at `confidence` of a metric's mean over runs
        (`engine.stats.t_interval`, the interval of a non-negative quantity); NaN with no run."""
        x = self.metric(kind, zone)
        if not x:
            return (math.nan, math.nan, math.nan)
        i = t_interval(x, confidence, two_sided=False)
        return (i.mean, *i.bounds)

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
        """One-sided (lower, upper) confidence bounds of the mean at level `confidence`
        (`engine.stats.t_interval`: never below zero; (0, inf) with fewer than two runs)."""
        return t_interval(self.rmse_tr, confidence, two_sided=False).bounds

    def ci95(self) -> tuple[float, float]:
        """Two-sided 95% confidence interval of the mean (`engine.stats.t_interval`)."""
        return t_interval(self.rmse_tr, 0.95).bounds


class Evaluator(Protocol):
    """Maps (room, [EvalRequest]) to one `Samples` per request, in order, and counts its runs:
    `computed` simulated, `cached` read back from a results store (both 0 for a pure function)."""

    computed: int
    cached: int

    def __call__(self, room: Room, requests: Sequence[EvalRequest]) -> list[Samples]: ...


class EngineEvaluator:
    """Runs requests through `occplan.engine.sweep.run_sweep` (results store, executor, progress).

    Run r of every request uses the world seed `run_seed(base_seed, r)` (common random numbers).
    `run_fn` (signature of `occplan.engine.run.run_once`) must return a `RunResult`."""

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
        configs: list[Any] = []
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
            result_type=RunResult,
            progress=self.progress,
        )
        self.computed += result.computed
        self.cached += result.cached
        return [_samples(result.records[a:b]) for a, b in spans]


def _samples(records: Sequence[Any]) -> Samples:
    """The `Samples` of one request's run records (sorted by run index)."""
    runs: list[RunResult] = [r.result for r in sorted(records, key=lambda r: r.config.run)]
    return Samples(
        rmse_tr=tuple(float(r.rmse_tr) for r in runs),
        rmse_occ=tuple(_nan_if_missing(r.rmse_occ) for r in runs),
        rmse_max=float(np.nanmean([_nan_if_missing(r.rmse_max) for r in runs]))
        if runs
        else math.nan,
        p95_error=tuple(_nan_if_missing(getattr(r, "p95_error", None)) for r in runs),
        track_loss=tuple(_nan_if_missing(getattr(r, "track_loss", None)) for r in runs),
        anees=tuple(_nan_if_missing(getattr(r, "anees", None)) for r in runs),
        zones=tuple(dict(getattr(r, "zones", None) or {}) for r in runs),
    )


def _nan_if_missing(x: float | None) -> float:
    """A result field as a float; NaN when the store gave it back as null (non-finite on write) or
    the run does not have it."""
    return math.nan if x is None else float(x)
