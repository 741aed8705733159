"""Aggregates over the runs of one configuration (paper section 5: means over runs, 95% intervals).

A sweep's runs are `RunRecord`s (config, typed result, whether it came from the store);
`summarize` groups them by configuration (the config with run and seed blanked) and gives one
`ConfigSummary` each: mean RMSE_tr with its two-sided 95% interval
(`occplan.engine.stats.t_interval`: Student t on the log scale, never below zero), the per-run
values, mean RMSE_occ, RMSE_max, recoveries, per-camera visibility shares and timings, the means
of the result's other numeric fields (P95, track loss, ANEES, ...: `extra`) and per-zone means
(`zones`, `mean_zones`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, Protocol, get_type_hints

import numpy as np

from occplan.engine.config import RunConfig
from occplan.engine.stats import t_interval
from occplan.prior_spec import PriorSpec

__all__ = ["ConfigSummary", "RunOutcome", "RunRecord", "finite_mean", "mean_zones", "summarize"]


class RunOutcome(Protocol):
    """What the engine reads of a run's typed result: `occplan.engine.run.RunResult` is one (a
    dataclass whose other int and float fields are averaged into `ConfigSummary.extra`)."""

    @property
    def rmse_tr(self) -> float: ...
    @property
    def rmse_occ(self) -> float: ...
    @property
    def rmse_max(self) -> float: ...
    @property
    def recoveries(self) -> int: ...
    @property
    def visibility(self) -> Mapping[str, Mapping[str, float]]: ...
    @property
    def seconds(self) -> float: ...
    @property
    def ms_per_step(self) -> float: ...

    def to_dict(self) -> dict[str, Any]: ...


@dataclass(frozen=True)
class RunRecord:
    """One finished run: its config, its typed result and whether it came from the store."""

    config: RunConfig
    result: RunOutcome
    cached: bool


@dataclass(frozen=True)
class ConfigSummary:
    """Aggregate of the runs of one configuration: means over runs and the 95% CI of RMSE_tr."""

    config: RunConfig  # with run = seed = -1
    runs: int
    rmse_tr: float
    rmse_tr_ci95: tuple[float, float]
    rmse_tr_runs: tuple[float, ...]
    rmse_occ: float
    rmse_max: float
    recoveries: float  # mean per run
    visibility: dict[str, dict[str, float]]  # camera id -> statistic -> mean over runs
    ms_per_step: float
    seconds: float
    extra: dict[str, float] = field(default_factory=dict)  # means of the other numeric fields
    zones: dict[str, dict[str, float]] = field(default_factory=dict)  # `mean_zones` of the runs

    @property
    def cameras(self) -> tuple[str, ...]:
        return self.config.cameras

    @property
    def prior(self) -> PriorSpec:
        return self.config.prior

    @property
    def n_occluders(self) -> int:
        return self.config.n_occluders

    @property
    def n_cameras(self) -> int:
        return len(self.config.cameras)

    def to_dict(self) -> dict[str, Any]:
        """Plain values (the prior as `str(spec)`), the `extra` fields beside the headline ones."""
        return {
            "cameras": list(self.cameras),
            "n_cameras": self.n_cameras,
            "prior": str(self.prior),
            "occluders": self.n_occluders,
            "steps": self.config.steps,
            "particles": self.config.particles,
            "resampler": self.config.resampler,
            "runs": self.runs,
            "rmse_tr": self.rmse_tr,
            "rmse_tr_ci95": list(self.rmse_tr_ci95),
            "rmse_tr_runs": list(self.rmse_tr_runs),
            "rmse_occ": self.rmse_occ,
            "rmse_max": self.rmse_max,
            "recoveries": self.recoveries,
            "visibility": self.visibility,
            "ms_per_step": self.ms_per_step,
            "seconds": self.seconds,
            **self.extra,
            "zones": {k: dict(v) for k, v in self.zones.items()},
        }


#: Result fields with their own place in a `ConfigSummary` (the rest go to `extra`).
_HEADLINE = frozenset(
    {"rmse_tr", "rmse_occ", "rmse_max", "recoveries", "visibility", "seconds", "ms_per_step"}
)


def finite_mean(values: Sequence[float]) -> float:
    """Mean of the finite values (a run without a number, NaN, does not pull the mean); NaN when
    none is finite."""
    xs = [float(v) for v in values if math.isfinite(v)]
    return float(np.mean(xs)) if xs else math.nan


def mean_zones(
    zones_of_runs: Iterable[Mapping[str, Mapping[str, float]]],
) -> dict[str, dict[str, float]]:
    """Per zone and statistic (rmse, p95, dori_probability, steps), the mean over the runs of the
    finite values (a run that never entered the zone has NaN there and does not pull the mean)."""
    acc: dict[str, dict[str, list[float]]] = {}
    for zones in zones_of_runs:
        for name, stats_ in zones.items():
            for k, x in stats_.items():
                acc.setdefault(str(name), {}).setdefault(k, []).append(float(x))
    return {z: {k: finite_mean(xs) for k, xs in d.items()} for z, d in acc.items()}


@functools.cache
def extra_fields(result_type: type) -> tuple[str, ...]:
    """The other numeric fields (declared int or float) of a result dataclass, in field order."""
    hints = get_type_hints(result_type)
    return tuple(
        f.name
        for f in fields(result_type)
        if f.name not in _HEADLINE and hints.get(f.name) in (int, float)
    )


def summarize(records: Iterable[RunRecord]) -> list[ConfigSummary]:
    """One `ConfigSummary` per configuration, in the order configurations first appear."""
    groups: dict[RunConfig, list[RunOutcome]] = {}
    for rec in records:
        groups.setdefault(rec.config.group(), []).append(rec.result)
    out = []
    for cfg, results in groups.items():
        rmse_runs = tuple(float(r.rmse_tr) for r in results)
        m, lo, hi = t_interval(rmse_runs)
        vis: dict[str, dict[str, list[float]]] = {}
        for r in results:
            for cam, stats_ in r.visibility.items():
                for k, x in stats_.items():
                    vis.setdefault(str(cam), {}).setdefault(k, []).append(float(x))
        extra_keys = sorted({k for r in results for k in extra_fields(type(r))})
        out.append(
            ConfigSummary(
                config=cfg,
                runs=len(results),
                rmse_tr=m,
                rmse_tr_ci95=(lo, hi),
                rmse_tr_runs=rmse_runs,
                rmse_occ=finite_mean([r.rmse_occ for r in results]),
                rmse_max=finite_mean([r.rmse_max for r in results]),
                recoveries=finite_mean([r.recoveries for r in results]),
                visibility={
                    c: {k: float(np.mean(xs)) for k, xs in d.items()} for c, d in vis.items()
                },
                ms_per_step=finite_mean([r.ms_per_step for r in results]),
                seconds=finite_mean([r.seconds for r in results]),
                extra={k: finite_mean([getattr(r, k) for r in results]) for k in extra_keys},
                zones=mean_zones(getattr(r, "zones", {}) for r in results),
            )
        )
    return out
