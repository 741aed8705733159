"""Steps 1 and 2 of docs/planner.md: the camera candidates for each N and the prior options with
their costs.

Camera candidates of size N: the room's named camera sets of that size, N mounts spread evenly along
the outline, and the optimised selection of `occplan.planning.placement` (Joshi and Boyd's convex
relaxation of the Fisher-information objective, eqs. 1-2). Prior options: the room's costs table,
each mode a `PriorSpec`; a configuration costs its mounts' cameras plus fixed + per camera x N.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from occplan.errors import RoomError
from occplan.model.room import Room, evenly_spaced_mounts
from occplan.planning import placement
from occplan.prior_spec import PriorMode, PriorSpec

__all__ = [
    "CameraCandidate",
    "Placements",
    "PriorOption",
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


def camera_candidates(
    room: Room,
    model: placement.InformationModel,
    n_values: Sequence[int],
    selections: Mapping[int, placement.Selection],
) -> list[CameraCandidate]:
    """Named sets of size N, N evenly spaced mounts and the optimised selection `selections[N]`,
    for each N of `n_values`; deduplicated (every source kept), sorted by N and predicted RMSE."""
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
        add(selections[n].mount_ids, "optimised")
    out = [
        CameraCandidate(
            mounts=ids,
            sources=tuple(sources),
            camera_cost=float(sum(room.mount(m).model.cost for m in ids)),
            predicted_rmse=model.predicted_rmse(model.index(ids)),
        )
        for ids, sources in found.items()
    ]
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

    @property
    def n_values(self) -> tuple[int, ...]:
        return tuple(sorted(self.selections))


def placements(
    room: Room,
    n_occluders: int,
    n_values: Sequence[int],
    n_grid: int = placement.DEFAULT_GRID_POINTS,
) -> Placements:
    """The information model at M = `n_occluders`, the optimised N-camera selections for each N
    (one compiled relaxation for all N) and the camera candidates."""
    model = placement.information_model(room, n_occluders, n_grid=n_grid)
    relaxation = placement.Relaxation(model)
    selections = {n: placement.select_cameras(model, n, relaxation=relaxation) for n in n_values}
    cands = camera_candidates(room, model, n_values, selections)
    return Placements(model, selections, tuple(cands))
