"""How the planner asks for simulations: requests, per-run samples, the evaluator protocol and the
default evaluator (the experiment engine with its results store).

Run r of every request uses the world seed `run_seed(base_seed, r)`: common random numbers, so two
configurations compared on the same runs differ only by what they are (docs/planner.md, step 3).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from statistics import NormalDist
from typing import Any, Protocol

import numpy as np

from occplan.engine.run import RunResult
from occplan.engine.stats import _t_quantile, t_interval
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
        (`engine.stats.t_interval`, the interval of a non-negative quantity); NaN with no run.

        A zone metric is judged on the pooled steps of all runs (`zone_interval`), not on the mean
        of per-run values: a run that enters a small zone for four steps weighs four steps."""
        if kind in ZONE_METRICS:
            return self.zone_interval(kind, confidence, zone)
        x = self.metric(kind, zone)
        if not x:
            return (math.nan, math.nan, math.nan)
        i = t_interval(x, confidence, two_sided=False)
        return (i.mean, *i.bounds)

    def zone_steps(self, zone: str) -> tuple[int, ...]:
        """Per run, the steps the person spent in `zone` (0 when the run has no zone record)."""
        return tuple(int(_steps(z.get(zone, {}))) for z in self.zones)

    def zone_interval(self, kind: str, confidence: float, zone: str) -> tuple[float, float, float]:
        """(pooled value, lower, upper) of a zone metric over the steps of all runs in the zone.

        The runs are independent clusters of steps (the steps within one run are not), so the
        value is a ratio estimator, sum_r n_r y_r / sum_r n_r over the k runs that entered the zone
        (n_r steps, y_r the run's DORI share, squared RMSE or P95), with the cluster-sampling
        standard error sqrt(sum_r n_r^2 (y_r - value)^2 / (k (k - 1) nbar^2)) and a Student-t
        quantile on k - 1 degrees of freedom at `confidence` (one-sided). RMSE is the root of the
        pooled mean square. A DORI share is clipped to [0, 1] and its interval is at least the
        Wilson score interval of the pooled steps (a share seen in every step of every run still
        has a bound below 1). Fewer than two runs in the zone: no bound ((0, 1) or (0, inf));
        none: NaN. Records without step counts (older stores): the mean of the per-run values.
        """
        key = ZONE_METRICS[kind]
        recs = [z.get(zone, {}) for z in self.zones]
        recs = [r for r in recs if math.isfinite(_nan_if_missing(r.get(key)))]
        if any(r.get("steps") is None for r in recs):  # no step counts: the per-run values
            x = [float(r[key]) for r in recs]
            if not x:
                return (math.nan, math.nan, math.nan)
            i = t_interval(x, confidence, two_sided=False)
            return (i.mean, *i.bounds)
        pairs = []
        for rec in recs:
            steps, v = _steps(rec), float(rec[key])
            if steps > 0:
                pairs.append((steps, v * v if kind == "zone_rmse" else v))
        if not pairs:
            return (math.nan, math.nan, math.nan)
        n = np.array([p[0] for p in pairs], dtype=float)
        y = np.array([p[1] for p in pairs], dtype=float)
        value = float(np.sum(n * y) / np.sum(n))
        k = len(pairs)
        share = kind == "zone_dori"
        if k < 2:
            lo, hi = 0.0, (1.0 if share else math.inf)
        else:
            se = math.sqrt(float(np.sum(n**2 * (y - value) ** 2)) / (k * (k - 1) * n.mean() ** 2))
            half = _t_quantile(confidence, k - 1) * se
            lo, hi = max(0.0, value - half), value + half
            if share:
                w_lo, w_hi = _wilson(value, float(n.sum()), confidence)
                lo, hi = min(lo, w_lo), min(1.0, max(hi, w_hi))
        if kind == "zone_rmse":
            return (math.sqrt(value), math.sqrt(lo), math.sqrt(hi))
        return (value, lo, hi)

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
    `run_fn` (signature of `occplan.engine.run.run_once`) must return a `RunResult`.
    `tracker_options`: `TrackerSettings` fields off their default (issue 16's tracker: the
    occlusion region, robust priors, the erf, soft perfect priors) for every run; they are part of
    each run's store key, so a plan with them never reuses runs made without them."""

    def __init__(
        self,
        store: Any = None,
        executor: Any = None,
        workers: int | None = None,
        progress: Any = False,
        base_seed: int = 0,
        run_fn: Any = None,
        tracker_options: Mapping[str, Any] | None = None,
    ) -> None:
        self.store, self.executor, self.workers = store, executor, workers
        self.tracker_options: tuple[tuple[str, Any], ...] = tuple(
            sorted((tracker_options or {}).items())
        )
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
                tracker_options=self.tracker_options,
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


def _steps(rec: Mapping[str, float]) -> float:
    """A zone record's step count (0 when missing)."""
    n = rec.get("steps")
    return 0.0 if n is None or not math.isfinite(float(n)) else float(n)


def _wilson(p: float, n: float, confidence: float) -> tuple[float, float]:
    """One-sided Wilson score bounds at `confidence` of a share p seen in n trials."""
    z = NormalDist().inv_cdf(confidence)
    d = 1.0 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def _nan_if_missing(x: float | None) -> float:
    """A result field as a float; NaN when the store gave it back as null (non-finite on write) or
    the run does not have it."""
    return math.nan if x is None else float(x)
