"""Monte Carlo sweeps (paper section 5): configurations x runs, cached in the results store.

A `Sweep` is the product camera sets x priors x crowd sizes x runs over one room; run r of every
configuration uses the world seed `run_seed(base_seed, r)` (common random numbers: configurations
are compared on the same people walking the same way). `run_sweep` computes only the runs missing
from the store, on a local process pool or a Dask cluster, and writes each result as soon as it
arrives. Results depend only on the config (`occplan.engine.config.RunConfig`), so every executor
and worker count gives the same numbers. Summaries over runs: `occplan.engine.summary`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from contextlib import AbstractContextManager, closing, nullcontext
from dataclasses import dataclass
from itertools import product
from typing import Any, Protocol

from occplan.engine.config import MODEL_REVISION, RunConfig, frozen_items, model_version
from occplan.engine.execute import RunFunction
from occplan.engine.executors import LocalExecutor
from occplan.engine.run import RunResult
from occplan.engine.store import ResultStore
from occplan.engine.summary import ConfigSummary, RunRecord, summarize
from occplan.errors import ParameterError
from occplan.model.room import Room
from occplan.prior_spec import PriorMode, PriorSpec
from occplan.seeding import run_seed

__all__ = [
    "MODEL_REVISION",
    "ConfigSummary",
    "Progress",
    "RunConfig",
    "RunFunction",
    "RunRecord",
    "Sweep",
    "SweepInterrupted",
    "SweepResult",
    "model_version",
    "run_cost",
    "run_sweep",
    "summarize",
]


def __getattr__(name: str) -> Any:  # MODEL_VERSION is computed on first use (PEP 562)
    if name == "MODEL_VERSION":
        return model_version()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _whole(parameter: str, value: Any, lowest: int) -> None:
    if int(value) != value or value < lowest:
        raise ParameterError(parameter, f"must be an integer >= {lowest}, got {value!r}")


@dataclass(frozen=True)
class Sweep:
    """camera sets x priors x crowd sizes x runs over one room, with fixed tracker settings.

    `priors` are `PriorSpec`s (strings such as `"sigma-v=8"` are parsed on construction)."""

    room: Room
    camera_sets: tuple[tuple[str, ...], ...]
    priors: tuple[PriorSpec, ...]
    crowd_sizes: tuple[int, ...]
    runs: int = 5
    steps: int = 4000
    particles: int = 1000
    resampler: str = "systematic"
    base_seed: int = 0
    tracker_options: tuple[tuple[str, Any], ...] = ()
    world_options: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        for ids in self.camera_sets:
            for m in ids:
                if m not in self.room.mount_ids:
                    raise ParameterError(
                        "camera_sets", f"unknown mount {m!r} in {self.room.source}"
                    )
        object.__setattr__(self, "priors", tuple(PriorSpec.of(p) for p in self.priors))
        _whole("runs", self.runs, 1)
        _whole("steps", self.steps, 1)
        _whole("particles", self.particles, 1)
        for size in self.crowd_sizes:
            _whole("crowd_sizes", size, 0)
        object.__setattr__(self, "tracker_options", frozen_items(self.tracker_options))
        object.__setattr__(self, "world_options", frozen_items(self.world_options))

    def configs(self) -> list[RunConfig]:
        """Every run, run index outermost (so an interrupted sweep has whole early runs)."""
        out = []
        for r in range(self.runs):
            seed = run_seed(self.base_seed, r)
            for cams, prior, m in product(self.camera_sets, self.priors, self.crowd_sizes):
                out.append(
                    RunConfig(
                        room_hash=self.room.content_hash,
                        cameras=tuple(cams),
                        prior=prior,
                        n_occluders=int(m),
                        steps=int(self.steps),
                        particles=int(self.particles),
                        resampler=self.resampler,
                        seed=seed,
                        run=r,
                        tracker_options=self.tracker_options,
                        world_options=self.world_options,
                    )
                )
        return out


@dataclass
class SweepResult:
    """All runs of a sweep (stored and computed), with per-configuration summaries."""

    room: Room
    records: list[RunRecord]
    computed: int
    cached: int
    seconds: float
    interrupted: bool = False

    def summaries(self) -> list[ConfigSummary]:
        return summarize(self.records)


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep: what finished is in the store; the same sweep again resumes."""

    def __init__(self, done: int, total: int, store_path: str) -> None:
        self.done, self.total, self.store_path = done, total, store_path
        super().__init__(
            f"interrupted: {done} of {total} runs are in {store_path}; "
            "run the same command again to compute the rest"
        )


class Progress(Protocol):
    """Receives the sweep's progress (`start(total, cached)`, then `advance()` per finished run,
    `stop()` at the end). `occplan.output.progress.RichProgress` draws it as a bar."""

    def start(self, total: int, cached: int) -> None: ...

    def advance(self) -> None: ...

    def stop(self) -> None: ...


#: A step's cost per particle by prior mode, relative to `none` (the README plan's runs on 2 cores:
#: perfect 1.5x, sensors 3x, visual hull 7x); only the order of runs depends on it.
_MODE_COST = {PriorMode.NONE: 1.0, PriorMode.PERFECT: 1.5, PriorMode.SIGMA_V: 3.0}
_HULL_COST = 7.0


def run_cost(config: RunConfig) -> float:
    """A run's expected cost in arbitrary units (steps x particles x its prior mode's weight),
    used only to start the longest runs first."""
    weight = _MODE_COST.get(config.prior.mode, _HULL_COST)
    return float(config.steps) * float(config.particles) * weight


def run_sweep(
    room: Room,
    configs: Sweep | Sequence[RunConfig],
    *,
    store: ResultStore | None = None,
    executor: Any = None,
    workers: int | None = None,
    run_fn: RunFunction | None = None,
    result_type: Any = None,
    progress: Progress | None = None,
) -> SweepResult:
    """Compute the runs missing from `store` and return every run of `configs`.

    `executor` is an executor of `occplan.engine.executors` (default: a local process pool with
    `workers` processes, created and closed here). `run_fn` has the signature of
    `occplan.engine.run.run_once` (the default) and returns a typed result of `result_type` (a
    dataclass with `to_dict`, and `from_dict` that reads the store's rows back; None means
    `occplan.engine.run.RunResult`). The runs start longest first (`run_cost`), so the workers
    finish together. Each result is written to the store (by this process) as soon as it arrives; `progress` (a `Progress`, or None) hears of each. Ctrl-C
    cancels the pending runs, keeps the finished ones and raises `SweepInterrupted`.
    """
    t0 = time.perf_counter()
    cfgs = configs.configs() if isinstance(configs, Sweep) else list(configs)
    for c in cfgs:
        if c.room_hash != room.content_hash:
            raise ParameterError(
                "configs", "a config belongs to another room (content hash differs)"
            )

    decode = (RunResult if result_type is None else result_type).from_dict
    by_key: dict[str, RunConfig] = {}
    for c in cfgs:
        by_key.setdefault(c.key(), c)
    stored = store.get_many(by_key) if store is not None else {}
    done: dict[str, RunRecord] = {
        k: RunRecord(by_key[k], decode(v), True) for k, v in stored.items()
    }
    # the longest runs first, so no worker is left with one long run at the end (results do not
    # depend on the order; `records` keep the configs' order)
    todo = sorted((c for k, c in by_key.items() if k not in stored), key=lambda c: -run_cost(c))

    bar = progress or None
    own_executor = executor is None and bool(todo)
    ex_ctx: AbstractContextManager[Any] = (
        LocalExecutor(workers) if own_executor else nullcontext(executor)
    )
    interrupted = False
    try:
        if todo:
            if bar is not None:
                bar.start(len(todo), len(stored))
            with ex_ctx as ex, closing(ex.map_unordered(room, todo, run_fn)) as stream:
                for cfg, res in stream:
                    k = cfg.key()
                    if store is not None:
                        store.put(k, cfg.to_dict(), res.to_dict(), room_name=room.name)
                    done[k] = RunRecord(cfg, res, False)
                    if bar is not None:
                        bar.advance()
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar is not None:
            bar.stop()
    if interrupted:
        if store is not None:  # what is safely on disk, whatever instant the interrupt came
            raise SweepInterrupted(len(store.get_many(by_key)), len(by_key), str(store.path))
        raise SweepInterrupted(len(done), len(by_key), "no store")
    records = [done[c.key()] for c in cfgs]
    return SweepResult(
        room=room,
        records=records,
        computed=len(todo),
        cached=len(stored),
        seconds=time.perf_counter() - t0,
    )
