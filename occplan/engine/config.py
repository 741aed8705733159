"""Run configurations and the code fingerprint that keys the results store (paper section 5).

A `RunConfig` is everything that determines one simulation run: the room's content hash, the camera
mounts, the prior spec, the crowd size M, the steps T, the tracker settings (L particles, the
resampler and further options), the world seed and the model version. Its `key()` (SHA-256 of its
canonical JSON) keys the results store, so the store never serves a run of another config.

The model version is a hand-kept revision plus a fingerprint of the simulation code: the syntax
trees of every package source that the run-execution module imports, directly or through other
modules (found by walking the import statements, never by a hand-kept list, so a new or moved file
is covered).
"""

from __future__ import annotations

import ast
import contextlib
import functools
import hashlib
import json
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

from occplan.engine.store import dumps
from occplan.prior_spec import PriorSpec

__all__ = [
    "MODEL_REVISION",
    "PACKAGE_ROOT",
    "SIMULATION_ENTRY",
    "RunConfig",
    "code_fingerprint",
    "frozen_items",
    "model_version",
    "simulation_sources",
]

#: The module that turns a config into a run (`occplan.engine.execute`, which calls the run
#: function of `occplan.engine.run`): the code fingerprint covers it and everything it imports.
SIMULATION_ENTRY = "occplan.engine.execute"
#: Bump by hand when results change in a way the code fingerprint cannot see (e.g. a dependency).
MODEL_REVISION = "2"

#: The `occplan` package folder (this file is occplan/engine/config.py).
PACKAGE_ROOT = Path(__file__).resolve().parent.parent


def _module_file(name: str, root: Path) -> Path | None:
    """The source file of module `name` (``occplan.x.y``) under the package `root`, if it exists."""
    parts = name.split(".")[1:]
    base = root.joinpath(*parts)
    for cand in (base.with_suffix(".py"), base / "__init__.py"):
        if parts and cand.is_file():
            return cand
    return root / "__init__.py" if not parts else None


def _imported_modules(path: Path, tree: ast.Module, package: str, root: Path) -> set[str]:
    """Names of the `package` modules that `path` (parsed: `tree`) imports anywhere (top level or
    inside functions), with every parent package (importing a.b.c runs a/__init__ and a/b/__init__)."""
    name = package + "." + ".".join(path.relative_to(root).with_suffix("").parts)
    name = name.removesuffix(".__init__")
    here = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    out: set[str] = set()
    for node in ast.walk(tree):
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


def _strip_docstrings(tree: ast.Module) -> ast.Module:
    """The tree without the docstrings of its module, classes and functions (in place)."""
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
    return tree


def _tree_digest(tree: ast.Module) -> str:
    """SHA-256 of a syntax tree without its docstrings (comments and layout are not in the tree)."""
    dump = ast.dump(_strip_docstrings(tree), annotate_fields=False, include_attributes=False)
    return hashlib.sha256(dump.encode()).hexdigest()


#: Per-file facts of the fingerprint (its syntax tree's digest and the package modules it imports),
#: kept beside the bytecode, keyed by SHA-256 of the file's path and bytes: a file whose bytes are
#: unchanged has the same tree, so a hit is exact. Parsing the ~55 sources costs ~0.4 s a process.
FACTS_CACHE = Path("__pycache__") / "occplan-code-facts.json"
_FACTS_KEEP = 4000  # entries kept in the cache file (the newest)


class _Facts:
    """The fingerprint's per-file facts, from the cache file under `root` where it can be read."""

    def __init__(self, root: Path, package: str) -> None:
        self.root, self.package = root, package
        self.path = root / FACTS_CACHE
        try:
            self.known: dict[str, list] = json.loads(self.path.read_text(encoding="utf-8"))
            if not isinstance(self.known, dict):
                self.known = {}
        except (OSError, ValueError):
            self.known = {}
        self.added = False

    def of(self, path: Path) -> tuple[str, set[str]]:
        """(digest of the docstring-free syntax tree, package modules imported) of one source."""
        data = path.read_bytes()
        try:
            name = path.resolve().relative_to(self.root.resolve()).as_posix()
        except ValueError:  # a file outside the package: no imports to follow, nothing cached
            return _tree_digest(ast.parse(data.decode("utf-8"))), set()
        key = hashlib.sha256(name.encode() + b"\0" + data).hexdigest()
        hit = self.known.get(key)
        if isinstance(hit, list) and len(hit) == 2 and isinstance(hit[0], str):
            return hit[0], set(hit[1])
        tree = ast.parse(data.decode("utf-8"))
        imports = _imported_modules(path, tree, self.package, self.root)
        digest = _tree_digest(tree)
        self.known[key] = [digest, sorted(imports)]
        self.added = True
        return digest, imports

    def save(self) -> None:
        """Write the cache back when it grew (atomically; a folder that cannot be written: none)."""
        if not self.added:
            return
        keep = dict(list(self.known.items())[-_FACTS_KEEP:])
        tmp = self.path.with_name(f"{self.path.name}.{os.getpid()}.tmp")
        try:
            self.path.parent.mkdir(exist_ok=True)
            tmp.write_text(json.dumps(keep), encoding="utf-8")
            os.replace(tmp, self.path)
        except OSError:
            with contextlib.suppress(OSError):
                tmp.unlink(missing_ok=True)


def _source_digests(entry: str, root: Path) -> dict[Path, str]:
    """The tree digest of every source file that module `entry` imports, directly or through other
    modules, by path (each file read once)."""
    package = entry.split(".")[0]
    facts = _Facts(root, package)
    todo, seen = [entry], set()
    digests: dict[Path, str] = {}
    while todo:
        mod = todo.pop()
        if mod in seen:
            continue
        seen.add(mod)
        f = _module_file(mod, root)
        if f is None or f in digests:
            continue  # a name imported from a module (from occplan.x import func), not a module
        digests[f], imports = facts.of(f)
        todo.extend(imports - seen)
    facts.save()
    return dict(sorted(digests.items()))


def simulation_sources(entry: str = SIMULATION_ENTRY, root: Path = PACKAGE_ROOT) -> list[Path]:
    """Every source file of the package that the module `entry` imports, directly or through
    other modules (found by walking the import statements, so a new or moved file is covered)."""
    return list(_source_digests(entry, root))


def code_fingerprint(paths: Sequence[Path] | None = None, root: Path = PACKAGE_ROOT) -> str:
    """12 hex digits of SHA-256 over the syntax trees of the simulation sources (default:
    `simulation_sources()`), without docstrings; comments and formatting do not enter the tree, any
    change of code does. Each file's tree digest is cached by its bytes (`FACTS_CACHE`)."""
    if paths is None:
        digests = _source_digests(SIMULATION_ENTRY, root)
    else:
        facts = _Facts(root, SIMULATION_ENTRY.split(".")[0])
        digests = {Path(p): facts.of(Path(p))[0] for p in sorted(paths)}
        facts.save()
    h = hashlib.sha256()
    for path, digest in digests.items():
        try:
            name = path.resolve().relative_to(root.resolve()).as_posix()
        except ValueError:
            name = path.name
        h.update(name.encode())
        h.update(digest.encode())
    return h.hexdigest()[:12]


@functools.cache
def model_version() -> str:
    """`MODEL_VERSION`: part of every run's key. It changes whenever the simulation code would give
    different results for the same config, so the store never serves a stale run (pruning the
    outdated runs removes those of other versions). Computed once per process (~0.4 s cold,
    a few ms from the per-file cache)."""
    return f"{MODEL_REVISION}+{code_fingerprint()}"


def __getattr__(name: str) -> Any:  # MODEL_VERSION is computed on first use (PEP 562)
    if name == "MODEL_VERSION":
        return model_version()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def frozen_items(
    d: dict[str, Any] | Iterable[tuple[str, Any]] | None,
) -> tuple[tuple[str, Any], ...]:
    """Options as a sorted tuple of (name, value) pairs, lists turned into tuples (hashable)."""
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
    prior: PriorSpec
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
        object.__setattr__(self, "prior", PriorSpec.of(self.prior))
        if not self.model_version:
            object.__setattr__(self, "model_version", model_version())

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON values (the canonical form hashed by `key()`); the prior as `str(spec)`."""
        d: dict[str, Any] = {f.name: getattr(self, f.name) for f in fields(self)}
        d["cameras"] = list(self.cameras)
        d["prior"] = str(self.prior)
        d["tracker_options"] = {k: v for k, v in self.tracker_options}
        d["world_options"] = {k: v for k, v in self.world_options}
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RunConfig:
        """The config of `to_dict`'s output (the prior parsed back into a `PriorSpec`)."""
        return cls(
            room_hash=str(d["room_hash"]),
            cameras=tuple(d["cameras"]),
            prior=PriorSpec.of(str(d["prior"])),
            n_occluders=int(d["n_occluders"]),
            steps=int(d["steps"]),
            particles=int(d["particles"]),
            resampler=str(d["resampler"]),
            seed=int(d["seed"]),
            run=int(d["run"]),
            tracker_options=frozen_items(d.get("tracker_options")),
            world_options=frozen_items(d.get("world_options")),
            model_version=str(d.get("model_version") or model_version()),
        )

    def key(self) -> str:
        """SHA-256 of the canonical JSON of the config (includes the room's content hash)."""
        return hashlib.sha256(dumps(self.to_dict()).encode()).hexdigest()

    def group(self) -> RunConfig:
        """The configuration this run belongs to (the same config with run and seed blanked)."""
        return replace(self, run=-1, seed=-1)
