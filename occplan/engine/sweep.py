"""Monte Carlo sweeps (paper section 5): configurations x runs, cached in the results store.

A `RunConfig` is everything that determines one simulation run (room content hash, camera mounts,
prior mode, crowd size, steps, tracker settings, world seed, model version); its `key()` keys the
results store. A `Sweep` is the product camera sets x priors x crowd sizes x runs; run r of every
configuration uses the world seed `run_seed(base_seed, r)` (common random numbers: configurations are
compared on the same people walking the same way). `run_sweep` computes only the runs missing from
the store, on a local process pool or a Dask cluster, and writes each result as soon as it arrives.
Results depend only on the config, so every executor and worker count gives the same numbers.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import math
import re
import time
from collections.abc import Callable, Iterable, Sequence
from contextlib import closing, nullcontext
from dataclasses import dataclass, field, fields, replace
from itertools import product
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from occplan.engine.stats import t_interval
from occplan.engine.store import ResultStore, dumps
from occplan.errors import InputError
from occplan.model.room import Room, select_mounts
from occplan.seeding import run_seed

#: The module of the run function: the code fingerprint covers it and everything it imports.
SIMULATION_ENTRY = "occplan.engine.run"
#: Bump by hand when results change in a way the code fingerprint cannot see (e.g. a dependency).
MODEL_REVISION = "2"

PACKAGE_ROOT = Path(__file__).resolve().parent.parent


def _module_file(name: str, root: Path) -> Path | None:
    """The source file of module `name` (``occplan.x.y``) under the package `root`, if it exists."""
    parts = name.split(".")[1:]
    base = root.joinpath(*parts)
    for cand in (base.with_suffix(".py"), base / "__init__.py"):
        if parts and cand.is_file():
            return cand
    return root / "__init__.py" if not parts else None


def _imported_modules(path: Path, package: str, root: Path) -> set[str]:
    """Names of the `package` modules that `path` imports anywhere (top level or inside functions),
    with every parent package (importing a.b.c runs a/__init__ and a/b/__init__)."""
    name = package + "." + ".".join(path.relative_to(root).with_suffix("").parts)
    name = name.removesuffix(".__init__")
    here = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            mods = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = ".".join(here[: len(here) - node.level + 1])
                mod = f"{base}.{node.module}" if node.module else base
            else:
                mod = node.module or ""
            mods = [mod] + [f"{mod}.{a.name}" for a in node.names]
        else:
            continue
        for m in mods:
            if m == package or m.startswith(package + "."):
                parts = m.split(".")
                out.update(".".join(parts[:i]) for i in range(1, len(parts) + 1))
    return out


def simulation_sources(entry: str = SIMULATION_ENTRY, root: Path = PACKAGE_ROOT) -> list[Path]:
    """Every source file of the package that the run function's module imports, directly or through
    other modules (found by walking the import statements, so a new or moved file is covered)."""
    package = entry.split(".")[0]
    todo, seen = [entry], set()
    files: set[Path] = set()
    while todo:
        mod = todo.pop()
        if mod in seen:
            continue
        seen.add(mod)
        f = _module_file(mod, root)
        if f is None:
            continue  # a name imported from a module (from occplan.x import func), not a module
        files.add(f)
        todo.extend(_imported_modules(f, package, root) - seen)
    return sorted(files)


def code_fingerprint(paths: Sequence[Path] | None = None, root: Path = PACKAGE_ROOT) -> str:
    """12 hex digits of SHA-256 over the syntax trees of the simulation sources (default:
    `simulation_sources()`), without docstrings; comments and formatting do not enter the tree, any
    change of code does."""
    h = hashlib.sha256()
    if paths is None:
        paths = simulation_sources(root=root)
    for path in paths:
        path = Path(path)
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            body = getattr(node, "body", None)
            if (
                isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef)
                and body
                and isinstance(body[0], ast.Expr)
                and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)
            ):
                node.body = body[1:] or [ast.Pass()]
        try:
            name = path.resolve().relative_to(root.resolve()).as_posix()
        except ValueError:
            name = path.name
        h.update(name.encode())
        h.update(ast.dump(tree, annotate_fields=False, include_attributes=False).encode())
    return h.hexdigest()[:12]


@functools.cache
def model_version() -> str:
    """`MODEL_VERSION`: part of every run's key. It changes whenever the simulation code would give
    different results for the same config, so the store never serves a stale run (`occplan store
    prune --outdated` removes the runs of other versions). Computed once per process (~0.4 s)."""
    return f"{MODEL_REVISION}+{code_fingerprint()}"


def __getattr__(name: str) -> Any:  # MODEL_VERSION is computed on first use (PEP 562)
    if name == "MODEL_VERSION":
        return model_version()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


RunFunction = Callable[..., Any]

_PRIOR_RE = re.compile(r"^sigma-v=([0-9.eE+-]+)$")


def canonical_prior(spec: str) -> str:
    """The one spelling of a prior mode (`none`, `perfect`, `visual-hull`, `sigma-v=S` with `%g`), as
    `occplan.priors.produce.parse_prior` reads it; bad spellings raise InputError."""
    from occplan.priors.produce import parse_prior

    return str(parse_prior(str(spec).strip().replace(" ", "")))


def prior_sigma_v(prior: str) -> float | None:
    """σ_v of a `sigma-v=S` prior, 0 for `perfect`, inf for `none`, None otherwise."""
    if prior == "perfect":
        return 0.0
    if prior == "none":
        return math.inf
    m = _PRIOR_RE.match(prior)
    return float(m.group(1)) if m else None


def _frozen_items(
    d: dict[str, Any] | Iterable[tuple[str, Any]] | None,
) -> tuple[tuple[str, Any], ...]:
    items = dict(d or {}).items()
    out = []
    for k, v in sorted(items):
        if isinstance(v, list):
            v = tuple(tuple(x) if isinstance(x, list) else x for x in v)
        out.append((str(k), v))
    return tuple(out)


@dataclass(frozen=True)
class RunConfig:
    """Everything that determines one run. Hashable; `key()` is its content hash."""

    room_hash: str
    cameras: tuple[str, ...]
    prior: str
    n_occluders: int
    steps: int
    particles: int
    resampler: str
    seed: int
    run: int
    tracker_options: tuple[tuple[str, Any], ...] = ()  # further TrackerSettings fields
    world_options: tuple[tuple[str, Any], ...] = ()  # keyword arguments of the run function
    model_version: str = ""  # "" = the current MODEL_VERSION

    def __post_init__(self) -> None:
        if not self.model_version:
            object.__setattr__(self, "model_version", model_version())

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON values (the canonical form hashed by `key()`)."""
        d: dict[str, Any] = {f.name: getattr(self, f.name) for f in fields(self)}
        d["cameras"] = list(self.cameras)
        d["tracker_options"] = {k: v for k, v in self.tracker_options}
        d["world_options"] = {k: v for k, v in self.world_options}
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RunConfig:
        return cls(
            room_hash=str(d["room_hash"]),
            cameras=tuple(d["cameras"]),
            prior=str(d["prior"]),
            n_occluders=int(d["n_occluders"]),
            steps=int(d["steps"]),
            particles=int(d["particles"]),
            resampler=str(d["resampler"]),
            seed=int(d["seed"]),
            run=int(d["run"]),
            tracker_options=_frozen_items(d.get("tracker_options")),
            world_options=_frozen_items(d.get("world_options")),
            model_version=str(d.get("model_version") or model_version()),
        )

    def key(self) -> str:
        """SHA-256 of the canonical JSON of the config (includes the room's content hash)."""
        return hashlib.sha256(dumps(self.to_dict()).encode()).hexdigest()

    def group(self) -> RunConfig:
        """The configuration this run belongs to (the same config with run and seed blanked)."""
        return replace(self, run=-1, seed=-1)

    def tracker_settings(self) -> Any:
        """The `occplan.tracking.filter.TrackerSettings` of this run."""
        from occplan.tracking.filter import TrackerSettings

        return TrackerSettings(
            n_particles=self.particles, resampler=self.resampler, **dict(self.tracker_options)
        )


def execute(room: Room, config: RunConfig, run_fn: RunFunction | None = None) -> dict[str, Any]:
    """Run one config (in a worker) and return its result as a plain dict."""
    if room.content_hash != config.room_hash:
        raise ValueError("execute: the room does not match the config's room hash")
    if run_fn is None:
        from occplan.engine.run import run_once as run_fn
    mounts = tuple(room.mount(m) for m in config.cameras)
    result = run_fn(
        room,
        mounts,
        config.n_occluders,
        config.prior,
        config.steps,
        config.seed,
        config.tracker_settings(),
        **dict(config.world_options),
    )
    return result.to_dict() if hasattr(result, "to_dict") else dict(result)


# ---------------------------------------------------------------------------------------------
# Sweeps
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Sweep:
    """camera sets x priors x crowd sizes x runs over one room, with fixed tracker settings."""

    room: Room
    camera_sets: tuple[tuple[str, ...], ...]
    priors: tuple[str, ...]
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
                    raise InputError(f"--cameras: unknown mount {m!r} in {self.room.source}")
        object.__setattr__(self, "priors", tuple(canonical_prior(p) for p in self.priors))
        for name, v, lo in (
            ("--runs", self.runs, 1),
            ("--steps", self.steps, 1),
            ("--particles", self.particles, 1),
        ):
            if int(v) != v or v < lo:
                raise InputError(f"{name}: must be an integer >= {lo}, got {v!r}")
        for m in self.crowd_sizes:
            if int(m) != m or m < 0:
                raise InputError(f"--occluders: must be integers >= 0, got {m!r}")
        object.__setattr__(self, "tracker_options", _frozen_items(self.tracker_options))
        object.__setattr__(self, "world_options", _frozen_items(self.world_options))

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


@dataclass(frozen=True)
class RunRecord:
    """One finished run: its config, its result (a `RunResult`, or a plain dict) and whether it came
    from the store."""

    config: RunConfig
    result: Any
    cached: bool

    @property
    def values(self) -> dict[str, Any]:
        r = self.result
        return r.to_dict() if hasattr(r, "to_dict") else dict(r)


@dataclass(frozen=True)
class ConfigSummary:
    """Aggregate of the runs of one configuration: means over runs and a t-based 95% CI."""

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
    extra: dict[str, float] = field(default_factory=dict)  # means of other numeric result fields

    @property
    def cameras(self) -> tuple[str, ...]:
        return self.config.cameras

    @property
    def prior(self) -> str:
        return self.config.prior

    @property
    def n_occluders(self) -> int:
        return self.config.n_occluders

    @property
    def n_cameras(self) -> int:
        return len(self.config.cameras)

    def to_dict(self) -> dict[str, Any]:
        return {
            "cameras": list(self.cameras),
            "n_cameras": self.n_cameras,
            "prior": self.prior,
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
            **{k: v for k, v in self.extra.items()},
        }


def _mean(values: Iterable[Any]) -> float:
    xs = [float(v) for v in values if isinstance(v, int | float) and not isinstance(v, bool)]
    xs = [v for v in xs if math.isfinite(v)] if xs else xs
    return float(np.mean(xs)) if xs else math.nan


_HEADLINE = {"rmse_tr", "rmse_occ", "rmse_max", "recoveries", "seconds", "ms_per_step"}


def summarize(records: Iterable[RunRecord]) -> list[ConfigSummary]:
    """One `ConfigSummary` per configuration, in the order configurations first appear."""
    groups: dict[RunConfig, list[dict[str, Any]]] = {}
    for rec in records:
        groups.setdefault(rec.config.group(), []).append(rec.values)
    out = []
    for cfg, vals in groups.items():
        rmse_runs = tuple(float(v["rmse_tr"]) for v in vals)
        m, lo, hi = t_interval(rmse_runs)
        ci = (lo, hi)
        vis: dict[str, dict[str, list[float]]] = {}
        for v in vals:
            for cam, stats_ in _visibility_items(v.get("visibility"), cfg.cameras):
                for k, x in stats_.items():
                    vis.setdefault(cam, {}).setdefault(k, []).append(x)
        extra_keys = sorted(
            {
                k
                for v in vals
                for k, x in v.items()
                if k not in _HEADLINE and isinstance(x, int | float) and not isinstance(x, bool)
            }
        )
        out.append(
            ConfigSummary(
                config=cfg,
                runs=len(vals),
                rmse_tr=m,
                rmse_tr_ci95=ci,
                rmse_tr_runs=rmse_runs,
                rmse_occ=_mean(v.get("rmse_occ") for v in vals),
                rmse_max=_mean(v.get("rmse_max") for v in vals),
                recoveries=_mean(v.get("recoveries", 0) for v in vals),
                visibility={
                    c: {k: float(np.mean(xs)) for k, xs in d.items()} for c, d in vis.items()
                },
                ms_per_step=_mean(v.get("ms_per_step") for v in vals),
                seconds=_mean(v.get("seconds") for v in vals),
                extra={k: _mean(v.get(k) for v in vals) for k in extra_keys},
            )
        )
    return out


def _visibility_items(vis: Any, cameras: tuple[str, ...]) -> list[tuple[str, dict[str, float]]]:
    """Per-camera numeric statistics from a result's visibility field (a dict camera -> stats, or
    a list of stats dicts in camera order)."""
    if isinstance(vis, dict):
        items = list(vis.items())
    elif isinstance(vis, list):
        items = [
            (str(s.get("camera", cameras[i] if i < len(cameras) else i)), s)
            for i, s in enumerate(vis)
            if isinstance(s, dict)
        ]
    else:
        return []
    out = []
    for cam, s in items:
        if isinstance(s, dict):
            nums = {
                k: float(x)
                for k, x in s.items()
                if isinstance(x, int | float) and not isinstance(x, bool)
            }
            out.append((str(cam), nums))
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
    """Receives the sweep's progress (`start(total, cached)`, then `advance()` per finished run)."""

    def start(self, total: int, cached: int) -> None: ...

    def advance(self) -> None: ...

    def stop(self) -> None: ...


class RichProgress:
    """A rich progress bar over runs with elapsed time and ETA."""

    def __init__(self, description: str = "runs", console: Any = None) -> None:
        self.description = description
        self.console = console
        self._bar: Any = None

    def start(self, total: int, cached: int) -> None:
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        desc = self.description + (f" ({cached} from store)" if cached else "")
        self._bar = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            console=self.console,
            transient=False,
        )
        self._bar.start()
        self._task = self._bar.add_task(desc, total=total)

    def advance(self) -> None:
        if self._bar is not None:
            self._bar.advance(self._task)

    def stop(self) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None


def run_sweep(
    room: Room,
    configs: Sweep | Sequence[RunConfig],
    *,
    store: ResultStore | None = None,
    executor: Any = None,
    workers: int | None = None,
    run_fn: RunFunction | None = None,
    result_type: Any = None,
    progress: Progress | bool = False,
) -> SweepResult:
    """Compute the runs missing from `store` and return every run of `configs`.

    `executor` is an executor of `occplan.engine.executors` (default: a local process pool with `workers`
    processes, created and closed here). `run_fn` has the signature of `occplan.engine.run.run_once`
    (the default); `result_type.from_dict` turns stored dicts back into results (default
    `occplan.engine.run.RunResult`; a plain dict when `run_fn` is given without a `result_type`).
    Each result is written to the store (by this process) as soon as it arrives. Ctrl-C cancels
    the pending runs, keeps the finished ones and raises `SweepInterrupted`.
    """
    from occplan.engine.executors import LocalExecutor

    t0 = time.perf_counter()
    cfgs = configs.configs() if isinstance(configs, Sweep) else list(configs)
    for c in cfgs:
        if c.room_hash != room.content_hash:
            raise InputError("run_sweep: a config belongs to another room (content hash differs)")
    if result_type is None and run_fn is None:
        from occplan.engine.run import RunResult as result_type
    decode: Callable[[dict[str, Any]], Any] = (
        result_type.from_dict if result_type is not None else (lambda d: d)
    )

    by_key: dict[str, RunConfig] = {}
    for c in cfgs:
        by_key.setdefault(c.key(), c)
    stored = store.get_many(by_key) if store is not None else {}
    done: dict[str, RunRecord] = {
        k: RunRecord(by_key[k], decode(v), True) for k, v in stored.items()
    }
    todo = [c for k, c in by_key.items() if k not in stored]

    bar: Progress | None = RichProgress() if progress is True else (progress or None)
    own_executor = executor is None and bool(todo)
    ex_ctx = LocalExecutor(workers) if own_executor else nullcontext(executor)
    interrupted = False
    try:
        if todo:
            if bar is not None:
                bar.start(len(todo), len(stored))
            with ex_ctx as ex, closing(ex.map_unordered(room, todo, run_fn)) as stream:
                for cfg, res in stream:
                    k = cfg.key()
                    if store is not None:
                        store.put(k, cfg.to_dict(), res, room_name=room.name)
                    done[k] = RunRecord(cfg, decode(res), False)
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


# ---------------------------------------------------------------------------------------------
# Parsing the CLI's lists (--cameras, --prior, --occluders)
# ---------------------------------------------------------------------------------------------

_RANGE_RE = re.compile(r"^(\d+)\s*\.\.\s*(\d+)(?::(\d+))?$")


def parse_int_list(spec: str, option: str) -> list[int]:
    """`40`, `0,20,40` or `0..80:20` (inclusive range, optional step) -> integers."""
    out: list[int] = []
    for part in (p.strip() for p in str(spec).split(",")):
        if not part:
            continue
        m = _RANGE_RE.match(part)
        if m:
            a, b, s = int(m.group(1)), int(m.group(2)), int(m.group(3) or 1)
            if b < a or s < 1:
                raise InputError(f"{option}: empty range {part!r}")
            out.extend(range(a, b + 1, s))
        elif part.isdigit():
            out.append(int(part))
        else:
            raise InputError(f"{option}: {part!r} is not an integer or a range A..B[:STEP]")
    if not out:
        raise InputError(f"{option}: no value given")
    return list(dict.fromkeys(out))


def parse_camera_sets(room: Room, specs: str | Sequence[str]) -> list[tuple[str, ...]]:
    """Resolve `--cameras` values to mount-id tuples.

    Each value is a ';'-separated list of items; the option may be repeated. An item is a range
    `A..B[:STEP]` (one set per count N, each by `select_mounts`), a count `N`, a camera-set id of
    the room, or a comma list of mount ids (one set). Duplicates are dropped, order kept.
    """
    if isinstance(specs, str):
        specs = [specs]
    sets: list[tuple[str, ...]] = []
    for spec in specs:
        for item in (s.strip() for s in str(spec).split(";")):
            if not item:
                continue
            m = _RANGE_RE.match(item)
            if m:
                for n in parse_int_list(item, "--cameras"):
                    sets.append(tuple(x.id for x in select_mounts(room, n)))
            else:
                sets.append(tuple(x.id for x in select_mounts(room, item)))
    if not sets:
        raise InputError("--cameras: no camera set given")
    return list(dict.fromkeys(sets))


def parse_priors(spec: str | Sequence[str]) -> list[str]:
    """`none,sigma-v=8,perfect` (comma list; the option may be repeated) -> canonical spellings."""
    specs = [spec] if isinstance(spec, str) else list(spec)
    out = [canonical_prior(p) for s in specs for p in str(s).split(",") if p.strip()]
    if not out:
        raise InputError("--prior: no prior mode given")
    return list(dict.fromkeys(out))


def camera_set_label(room: Room, cameras: Sequence[str]) -> str:
    """The room's name for a camera set when it has one, else the mount ids joined by commas."""
    for sid, ids in room.camera_sets.items():
        if tuple(ids) == tuple(cameras):
            return sid
    return ",".join(cameras)
