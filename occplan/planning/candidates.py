"""Steps 1 and 2 of docs/planner.md: the camera candidates for each N and the prior options with
their costs.

Camera candidates of size N: the room's named camera sets of that size, N mounts spread evenly along
the outline, and the optimised selection of `occplan.planning.placement` (Joshi and Boyd's convex
relaxation of the Fisher-information objective, eqs. 1-2). Prior options: the room's costs table,
each mode a `PriorSpec`; a configuration costs its mounts' cameras plus fixed + per camera x N.

The planner passes the room of candidate cameras (`occplan.model.options.option_room`): a mount
with options is one candidate per option (mount, option), sharing its `site`; a selection holds at
most one per site, and each candidate costs its own option's `model.cost`. When the room has
geometric requirements (blind floor, K-coverage, zone cameras or pixel density,
`planning.coverage_check`), the optimised selection is repaired to meet them and every candidate
that misses them is dropped before any simulation (`Placements.rejected` says why). A room without
options and requirements gives exactly the candidates it gave before issue 14.
"""

from __future__ import annotations

import base64
import dataclasses
import functools
import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from occplan.errors import RoomError
from occplan.model.coverage import CoverageMap, coverage_grid
from occplan.model.room import Mount, Room, evenly_spaced_mounts
from occplan.planning import coverage_check, placement
from occplan.prior_spec import PriorMode, PriorSpec

__all__ = [
    "CameraCandidate",
    "Placements",
    "Placer",
    "PlacementStore",
    "placement_key",
    "PriorOption",
    "Rejected",
    "CHEAPEST",
    "camera_candidate",
    "cheapest_selections",
    "camera_candidates",
    "placements",
    "prior_options",
]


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
    """A way of obtaining occluder priors (`spec`) and its cost: `fixed` + `per_camera` x N."""

    spec: PriorSpec
    fixed: float
    per_camera: float

    def cost(self, n_cameras: int) -> float:
        return self.fixed + self.per_camera * n_cameras


def prior_options(room: Room, visual_hull: bool = True) -> list[PriorOption]:
    """The prior modes the room's costs list, in file order (the visual hull unless
    `visual_hull=False`), each spec once."""
    out: list[PriorOption] = []
    seen: set[PriorSpec] = set()
    for p in room.costs.prior_modes:
        if p.spec.mode is PriorMode.VISUAL_HULL and not visual_hull:
            continue
        if p.spec in seen:
            continue
        seen.add(p.spec)
        out.append(PriorOption(p.spec, p.cost, p.cost_per_camera))
    if not out:
        raise RoomError(room.source, "costs.prior_modes", "lists no prior mode the planner can use")
    return out


def camera_candidate(
    room: Room, model: placement.InformationModel, ids: Sequence[str], sources: Sequence[str]
) -> CameraCandidate:
    """The candidate of the cameras `ids` (put in room order), its cost (each camera's own model,
    i.e. its option's catalogue price) and its predicted RMSE."""
    order = {m: i for i, m in enumerate(room.mount_ids)}
    key = tuple(sorted(ids, key=order.__getitem__))
    return CameraCandidate(
        mounts=key,
        sources=tuple(sources),
        camera_cost=float(sum(room.mount(m).model.cost for m in key)),
        predicted_rmse=model.predicted_rmse(model.index(key)),
    )


def _evenly_spaced(room: Room, model: placement.InformationModel, n: int) -> list[str] | None:
    """N mounts spread evenly along the outline; with options, over the physical mounts (each
    at its first option). None when there are fewer than N physical mounts."""
    if not model.has_options:
        return [m.id for m in evenly_spaced_mounts(room, n)]
    if n > model.n_sites:
        return None
    first: dict[str, Mount] = {}
    for m in room.mounts:
        first.setdefault(m.site_id, m)
    sites_room = dataclasses.replace(room, mounts=tuple(first.values()))
    return [m.id for m in evenly_spaced_mounts(sites_room, n)]


#: The source of the optimised set among each mount's cheapest options.
CHEAPEST = "optimised, cheapest options"


def _cheapest(model: placement.InformationModel) -> np.ndarray | None:
    """Indices of each mount's cheapest options (all its options of the lowest `model.cost`, e.g.
    every aim of the cheapest model); None when no mount has a dearer option."""
    cost = np.array([m.model.cost for m in model.mounts], dtype=float)
    low = np.full(model.n_sites, np.inf)
    np.minimum.at(low, model.site_of, cost)
    keep = cost <= low[model.site_of] + 1e-12
    return None if keep.all() else np.flatnonzero(keep)


def _cheap_relaxation(
    model: placement.InformationModel,
) -> tuple[np.ndarray, placement.InformationModel, placement.Relaxation] | None:
    """(indices, sub-model, its relaxation) of each mount's cheapest options; None when the
    options cost the same."""
    idx = _cheapest(model)
    if idx is None:
        return None
    sub = dataclasses.replace(
        model,
        mounts=tuple(model.mounts[i] for i in idx),
        visible=model.visible[:, idx],
        weighted=model.weighted[:, idx],
    )
    return idx, sub, placement.Relaxation(sub)


def _cheap_selection(
    model: placement.InformationModel,
    idx: np.ndarray,
    sub: placement.InformationModel,
    relaxation: placement.Relaxation,
    n: int,
    guard: placement.Guard | None,
) -> tuple[str, ...]:
    sel = idx[list(placement.select_cameras(sub, n, relaxation=relaxation).indices)]
    if guard is not None:
        sel = guard.repair(model, sel)
    return tuple(model.mounts[i].id for i in sel)


def cheapest_selections(
    model: placement.InformationModel,
    n_values: Sequence[int],
    guard: placement.Guard | None = None,
) -> dict[int, tuple[str, ...]]:
    """For each N, the optimised selection (relaxation, rounding, swaps) among each mount's
    cheapest options, then repaired with any option to meet the geometric requirements (`guard`):
    the information objective knows no prices, so the plain optimised set may take the dearest
    model everywhere; this one is the low-cost candidate of N. {} when the options cost the same."""
    cheap = _cheap_relaxation(model)
    if cheap is None:
        return {}
    idx, sub, relaxation = cheap
    return {n: _cheap_selection(model, idx, sub, relaxation, n, guard) for n in n_values}


@dataclass(frozen=True)
class Rejected:
    """A camera candidate dropped before simulation, with the geometric requirements it misses
    (`coverage_check.shortfalls`: requirement -> share of floor short)."""

    candidate: CameraCandidate
    shortfalls: Mapping[str, float]


def camera_candidates(
    room: Room,
    model: placement.InformationModel,
    n_values: Sequence[int],
    selections: Mapping[int, placement.Selection],
    coverage: CoverageMap | None = None,
    rejected: list[Rejected] | None = None,
    cheap: Mapping[int, tuple[str, ...]] | None = None,
) -> list[CameraCandidate]:
    """Named sets of size N, N evenly spaced mounts and the optimised selection `selections[N]`,
    for each N of `n_values` (and `cheap[N]`, the optimised set among the cheapest options);
    deduplicated (every source kept), sorted by N and predicted RMSE.

    Named sets naming a camera that is not a candidate (a physical mount with options) and sets
    using one mount twice are left out. With `coverage`, a candidate missing the room's geometric
    requirements is left out too (appended to `rejected` when given) if another candidate with
    as many cameras meets them; when none of that N does, all are kept."""
    order = {m: i for i, m in enumerate(room.mount_ids)}
    found: dict[tuple[str, ...], list[str]] = {}

    def add(ids: Sequence[str], source: str) -> None:
        if model.has_options and not (
            all(m in order for m in ids) and model.fits(model.index(ids))
        ):
            return
        key = tuple(sorted(ids, key=order.__getitem__))
        found.setdefault(key, [])
        if source not in found[key]:
            found[key].append(source)

    for n in n_values:
        for sid, ids in room.camera_sets.items():
            if len(ids) == n:
                add(ids, f"set {sid}")
        even = _evenly_spaced(room, model, n)
        if even is not None:
            add(even, "evenly spaced")
        add(selections[n].mount_ids, "optimised")
        if cheap and n in cheap:
            add(cheap[n], CHEAPEST)
    out = [camera_candidate(room, model, ids, sources) for ids, sources in found.items()]
    if coverage is not None:
        short = {
            c.mounts: coverage_check.shortfalls(
                coverage, room.requirements, room.zones, model.index(c.mounts)
            )
            for c in out
        }
        # drop the failing sets of an N only when some set of that N meets the requirements: when
        # none does, they stay (the race judges them, the plan shows the best achievable)
        meeting = {c.n_cameras for c in out if not short[c.mounts]}
        kept = []
        for c in out:
            if short[c.mounts] and c.n_cameras in meeting:
                if rejected is not None:
                    rejected.append(Rejected(c, short[c.mounts]))
            else:
                kept.append(c)
        out = kept
    out.sort(key=lambda c: (c.n_cameras, c.predicted_rmse, c.mounts))
    return out


@dataclass(frozen=True, eq=False)
class Placements:
    """Step 1's geometry for one room and crowd size: the information model, the optimised
    selection for each N and the camera candidates. It depends only on (room, M, N values, grid):
    a caller planning the same room again may pass it back to `plan(..., placements=)`."""

    model: placement.InformationModel
    selections: Mapping[int, placement.Selection]
    candidates: tuple[CameraCandidate, ...]
    #: The static coverage of every candidate camera (None: the room asks no geometric requirement).
    coverage: CoverageMap | None = None
    #: Candidates dropped because they miss a geometric requirement, before any simulation.
    rejected: tuple[Rejected, ...] = ()

    @property
    def n_values(self) -> tuple[int, ...]:
        return tuple(sorted(self.selections))


class PlacementStore(Protocol):
    """Where placements are kept between plans (`occplan.engine.store.ResultStore`)."""

    def get_placement(self, key: str) -> dict[str, Any] | None: ...

    def put_placement(self, key: str, value: Mapping[str, Any]) -> None: ...


#: Bump by hand when placements change in a way the code fingerprint cannot see (e.g. cvxpy's
#: solvers): it is part of every stored placement's key.
PLACEMENT_REVISION = "1"


#: The package's layers up to this one (docs/architecture.md: imports only go down), whose sources
#: a placement may depend on: the package's top-level modules, model, priors, tracking, engine,
#: planning.
_LAYERS = ("", "model", "priors", "tracking", "engine", "planning")


@functools.cache
def placement_fingerprint() -> str:
    """12 hex digits of SHA-256 over `PLACEMENT_REVISION` and the bytes of every source file of
    the layers a placement can import (a few milliseconds, where the syntax-tree fingerprint of
    the import closure takes a second on a busy machine; an edit anywhere below the CLI and the
    output layer makes the placements be solved again, which is cheap and never wrong)."""
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256(PLACEMENT_REVISION.encode())
    for layer in _LAYERS:
        for f in sorted((root / layer).glob("*.py")):
            h.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:12]


def placement_key(room: Room, n_occluders: int, n_grid: int, n: int) -> str:
    """The store key of N = n's placement: SHA-256 of the room's content hash, M, the grid, N and
    the code fingerprint (`placement_fingerprint`)."""
    parts = [room.content_hash, int(n_occluders), int(n_grid), int(n), placement_fingerprint()]
    return hashlib.sha256(json.dumps(parts).encode()).hexdigest()


def visibility_key(room: Room, n_grid: int | None) -> str:
    """The store key of the static visibility of the room's mounts on the information model's
    floor grid of about `n_grid` points (None: on the coverage map's grid, `coverage_grid(room)`):
    SHA-256 of the room's content hash, the grid and the code fingerprint. The point query is
    the only compiled call a repeated plan would make (loading numba's cache for it: ~0.6 s)."""
    parts = ["sees", room.content_hash, n_grid, placement_fingerprint()]
    return hashlib.sha256(json.dumps(parts).encode()).hexdigest()


def _sees_record(sees: np.ndarray) -> dict[str, Any]:
    """(G, K) bool as JSON: its shape and the bits packed row-major, base64."""
    bits = np.packbits(np.asarray(sees, dtype=bool).ravel())
    return {"shape": list(sees.shape), "bits": base64.b64encode(bits.tobytes()).decode("ascii")}


def _stored_sees(record: Mapping[str, Any], shape: tuple[int, int]) -> np.ndarray | None:
    """The (G, K) bool array of a `_sees_record`, or None when it does not fit `shape`."""
    try:
        if tuple(int(v) for v in record["shape"]) != shape:
            return None
        raw = np.frombuffer(base64.b64decode(record["bits"], validate=True), dtype=np.uint8)
    except (KeyError, TypeError, ValueError):
        return None
    size = shape[0] * shape[1]
    if len(raw) != (size + 7) // 8:
        return None
    return np.unpackbits(raw, count=size).astype(bool).reshape(shape)


def _selection_record(sel: placement.Selection, cheap: tuple[str, ...] | None) -> dict[str, Any]:
    return {"selection": dataclasses.asdict(sel), "cheap": None if cheap is None else list(cheap)}


def _stored_selection(
    model: placement.InformationModel, record: Mapping[str, Any], n: int
) -> tuple[placement.Selection, tuple[str, ...] | None] | None:
    """The (selection, cheapest-options selection) of a stored record; None when it does not fit
    this model (another mount list: recompute)."""
    try:
        d = dict(record["selection"])
        d["indices"], d["mount_ids"] = tuple(d["indices"]), tuple(d["mount_ids"])
        d["z"] = tuple(float(v) for v in d["z"])
        for name in ("value", "rounded_value", "relaxed_value", "bound", "solve_seconds"):
            d[name] = float(d[name])  # None (a non-finite value on write): recompute
        sel = placement.Selection(**d)
        cheap = None if record["cheap"] is None else tuple(str(m) for m in record["cheap"])
    except (KeyError, TypeError, ValueError):
        return None
    ids = model.mount_ids
    if (
        sel.n_cameras != n
        or len(sel.z) != len(ids)
        or len(sel.indices) != len(sel.mount_ids)
        or any(
            not 0 <= i < len(ids) or ids[i] != m
            for i, m in zip(sel.indices, sel.mount_ids, strict=True)
        )
        or (cheap is not None and not set(cheap) <= set(ids))
    ):
        return None
    return sel, cheap


class Placer:
    """Step 1 one N at a time: the information model at M = `n_occluders`, one compiled relaxation
    for every N (and one among the cheapest options), the static coverage when the room has
    geometric requirements. `add(n)` places N = n cameras; `placements()` is what was placed so
    far. The planner places an N only when its race reaches it (a hall of hundreds of mounts needs
    a handful of N, not one relaxation per mount count).

    With `store`, each N's selections (the relaxation, rounding, swaps and repair) are kept under
    `placement_key` and read back by a later plan, which then solves nothing (and imports no cvxpy)."""

    def __init__(
        self,
        room: Room,
        n_occluders: int,
        n_grid: int = placement.DEFAULT_GRID_POINTS,
        store: PlacementStore | None = None,
    ) -> None:
        self.room = room
        self.store = store if hasattr(store, "get_placement") else None
        self.n_grid = n_grid
        self.model = placement.information_model(
            room, n_occluders, n_grid=n_grid, sees=self._static_visibility()
        )
        self.relaxation = placement.Relaxation(self.model)
        self.coverage: CoverageMap | None = None
        self.guard: placement.Guard | None = None
        if coverage_check.has_geometric_requirements(room.requirements, room.zones):
            self.guard = coverage_check.CoverageGuard.of(self.model, self.coverage_map())
        self._cheap = _cheap_relaxation(self.model)
        self.selections: dict[int, placement.Selection] = {}
        self.candidates: list[CameraCandidate] = []
        self.rejected: list[Rejected] = []

    def _kept_sees(
        self, n_grid: int | None, rows: int, compute: Callable[[], np.ndarray]
    ) -> np.ndarray | None:
        """A (rows, K) static visibility of the room's mounts, read back from the store or
        computed and kept there (`visibility_key`); None without a store."""
        if self.store is None:
            return None
        key = visibility_key(self.room, n_grid)
        record = self.store.get_placement(key)
        found = None if record is None else _stored_sees(record, (rows, len(self.room.mounts)))
        if found is None:
            found = compute()
            self.store.put_placement(key, _sees_record(found))
        return found

    def _static_visibility(self) -> np.ndarray | None:
        """The mounts' static visibility on the information model's grid (None without a store:
        `information_model` computes it)."""
        rows = len(placement.floor_grid(self.room, self.n_grid))
        return self._kept_sees(
            self.n_grid, rows, lambda: placement.static_visibility(self.room, self.n_grid)
        )

    def coverage_map(self) -> CoverageMap:
        """The static coverage of every mount on `coverage_grid(room)` (built once; its point
        query kept in the store)."""
        if self.coverage is None:
            grid = coverage_grid(self.room)
            built: list[CoverageMap] = []  # the map, when the store did not hold its query

            def query() -> np.ndarray:
                built.append(coverage_check.candidate_coverage(self.model, grid=grid))
                return built[0].sees

            sees = self._kept_sees(None, len(grid.points), query)
            self.coverage = (
                built[0]
                if built
                else coverage_check.candidate_coverage(self.model, sees, grid=grid)
            )
        return self.coverage

    def add(self, n: int) -> list[CameraCandidate]:
        """The camera candidates of N = n (placed once; [] when n was placed before)."""
        if n in self.selections:
            return []
        sel, cheap_n = self._select(n)
        self.selections[n] = sel
        cheap = {} if cheap_n is None else {n: cheap_n}
        cands = camera_candidates(
            self.room, self.model, [n], {n: sel}, self.coverage, self.rejected, cheap
        )
        self.candidates.extend(cands)
        return cands

    def _select(self, n: int) -> tuple[placement.Selection, tuple[str, ...] | None]:
        """N = n's optimised selection and its cheapest-options one (None: the options cost the
        same), from the store when it holds them."""
        key = None
        if self.store is not None:
            key = placement_key(self.room, self.model.n_occluders, self.n_grid, n)
            record = self.store.get_placement(key)
            found = None if record is None else _stored_selection(self.model, record, n)
            if found is not None and (found[1] is None) == (self._cheap is None):
                return found
        sel = placement.select_cameras(self.model, n, relaxation=self.relaxation, guard=self.guard)
        cheap = None
        if self._cheap is not None:
            idx, sub, relaxation = self._cheap
            cheap = _cheap_selection(self.model, idx, sub, relaxation, n, self.guard)
        if self.store is not None and key is not None:
            self.store.put_placement(key, _selection_record(sel, cheap))
        return sel, cheap

    def placements(self) -> Placements:
        """Every N placed so far (candidates by N, then predicted RMSE)."""
        cands = sorted(self.candidates, key=lambda c: (c.n_cameras, c.predicted_rmse, c.mounts))
        selections = dict(sorted(self.selections.items()))
        return Placements(self.model, selections, tuple(cands), self.coverage, tuple(self.rejected))


def placements(
    room: Room,
    n_occluders: int,
    n_values: Sequence[int],
    n_grid: int = placement.DEFAULT_GRID_POINTS,
    store: PlacementStore | None = None,
) -> Placements:
    """The information model at M = `n_occluders`, the optimised N-camera selections for each N
    (one compiled relaxation for all N; repaired to meet the geometric requirements), with options
    of several prices also the optimised set among the cheapest options (`cheapest_selections`),
    and the camera candidates that meet them (`Placer` for every N of `n_values`).

    `room` is the room of candidate cameras (`occplan.model.options.option_room(room)`); N may
    not exceed its number of physical mounts (`InformationModel.n_sites`)."""
    placer = Placer(room, n_occluders, n_grid, store)
    for n in n_values:
        placer.add(n)
    return placer.placements()
