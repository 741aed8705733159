"""Static coverage of the free floor (issue 14): which cameras see each point of a grid over it, and
at what pixel density; the blind share, K-coverage, each zone's least camera count and the share of
it seen at its DORI density (docs/visibility.md, "Coverage").

"Sees" is the rule of the rest of occplan (`VisibilityMap.sees`, the answer `occplan regions`
gives): the line of sight to the person's visible point clears walls and static occluders, within
the field of view (horizontal and vertical) and range. People move and are not part of it: this is
the floor the design can ever see. The pixel density at the person is f / slant distance from the
camera (c, H) to the head (x, `room.target_height`), in pixels per metre
(`requirements.pixel_density`), 0 where the camera does not see the point.

    grid = coverage_grid(room)                     # ~6000 points on the free floor
    cov = coverage_map(room, "all", grid)          # every mount: (P, N) sees and density
    cov.blind_fraction([0, 3, 5])                  # any subset of the columns, no rebuild
    summary = coverage_summary(room, "n8")
    for what, required, value, met in check_coverage(room, summary): ...
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import shapely

from occplan.errors import ParameterError
from occplan.model.camera import Cameras
from occplan.model.requirements import DORI_PX_PER_M, METRES_PER_UNIT, Zone
from occplan.model.room import Mount, Room
from occplan.model.scene import resolve_cameras
from occplan.model.visibility import VisibilityMap, build_visibility

__all__ = [
    "DEFAULT_POINTS",
    "CoverageCheck",
    "CoverageGrid",
    "CoverageMap",
    "CoverageSummary",
    "ZoneCoverage",
    "check_coverage",
    "coverage_grid",
    "coverage_map",
    "coverage_summary",
    "dori_band",
]

#: The default grid has about this many points: spacing sqrt(free area / DEFAULT_POINTS).
DEFAULT_POINTS = 6000
#: A grid whose bounding box holds more cells than this is refused (spacing too fine).
MAX_CELLS = 4_000_000
#: The K of the K-coverage a summary always reports (and the room's own K).
SUMMARY_KS = (1, 2, 3, 4)

CameraColumns = Sequence[int] | np.ndarray | None


@dataclass(frozen=True, eq=False)
class CoverageGrid:
    """Sample points of the free floor: the centres of the cells of a square grid of `spacing`
    (for a cell cut by a wall or an occluder, one point per piece: its centre when the piece holds
    it, else a point inside the piece), each weighted by its piece's share of the free floor's
    area, so weighted means are area shares. `zones[name]`: the points in the zone (a zone too
    small to hold a point gets one of weight 0 inside it)."""

    points: np.ndarray  # (P, 2)
    weights: np.ndarray  # (P,) sum 1
    spacing: float
    area: float  # the free floor's area (room units squared)
    zones: Mapping[str, np.ndarray]  # name -> (P,) bool
    zone_list: tuple[Zone, ...] = ()

    def __len__(self) -> int:
        return len(self.points)

    def zone_mask(self, zone: str | Zone) -> np.ndarray:
        name = zone.name if isinstance(zone, Zone) else zone
        if name not in self.zones:
            raise ParameterError("zone", f"no zone {name!r} (zones: {', '.join(self.zones)})")
        return self.zones[name]


def coverage_grid(room: Room, spacing: float | None = None) -> CoverageGrid:
    """The grid of `room`'s free floor; `spacing` None: sqrt(free area / DEFAULT_POINTS), which
    gives 5,000-7,000 points in any room (the cells cut by the boundary add a few)."""
    free = room.free_floor
    area = float(free.area)
    if not area > 0.0:
        raise ParameterError("room", "the room has no free floor to cover")
    s = math.sqrt(area / DEFAULT_POINTS) if spacing is None else float(spacing)
    minx, miny, maxx, maxy = free.bounds
    if not (math.isfinite(s) and s > 0.0):
        raise ParameterError("spacing", f"must be a positive length, got {spacing!r}")
    nx, ny = max(1, math.ceil((maxx - minx) / s)), max(1, math.ceil((maxy - miny) / s))
    if nx * ny > MAX_CELLS:
        raise ParameterError(
            "spacing",
            f"{s:g} makes {nx * ny:,} cells (at most {MAX_CELLS:,}); choose a coarser one",
        )
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="xy")
    x0 = minx + s * ix.ravel()
    y0 = miny + s * iy.ravel()
    centres = np.column_stack([x0 + s / 2, y0 + s / 2])
    boundary = shapely.boundary(free)
    shapely.prepare(boundary)
    shapely.prepare(free)
    boxes = shapely.box(x0, y0, x0 + s, y0 + s)
    cut = shapely.intersects(boundary, boxes)
    whole = ~cut & shapely.contains_xy(free, *centres.T)
    pieces = shapely.intersection(boxes[cut], free)
    parts, owner = shapely.get_parts(pieces, return_index=True)
    part_area = shapely.area(parts)
    keep = part_area > 1e-9 * s * s
    parts, owner, part_area = parts[keep], owner[keep], part_area[keep]
    cut_centres = centres[np.flatnonzero(cut)[owner]]
    holds = shapely.contains_xy(parts, *cut_centres.T)
    inner = shapely.get_coordinates(shapely.point_on_surface(parts))
    part_points = np.where(holds[:, None], cut_centres, inner)
    cell = np.concatenate([np.flatnonzero(whole), np.flatnonzero(cut)[owner]])
    order = np.argsort(cell, kind="stable")  # row by row, as the cells
    points = np.vstack([centres[whole], part_points])[order]
    weights = np.concatenate([np.full(int(whole.sum()), s * s), part_area])[order]
    weights = weights / weights.sum()
    points, weights, zones = _zone_masks(room, free, points, weights)
    return CoverageGrid(points, weights, s, area, zones, tuple(room.zones))


def _zone_masks(
    room: Room, free: shapely.Geometry, points: np.ndarray, weights: np.ndarray
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Each zone's points (boundary included); a zone holding none gets a point of weight 0."""
    extra = []
    for z in room.zones:
        if not shapely.intersects_xy(z.polygon, *points.T).any():
            on_free = shapely.intersection(z.polygon, free)
            if on_free.is_empty or on_free.area <= 0.0:
                raise ParameterError("zones", f"zone {z.name!r} holds no free floor")
            extra.append(shapely.get_coordinates(shapely.point_on_surface(on_free))[0])
    if extra:
        points = np.vstack([points, extra])
        weights = np.concatenate([weights, np.zeros(len(extra))])
    zones = {z.name: shapely.intersects_xy(z.polygon, *points.T) for z in room.zones}
    return points, weights, zones


@dataclass(frozen=True, eq=False)
class CoverageMap:
    """Which camera sees each grid point (`sees`, (P, N) bool) and the pixel density it gives
    there (`density`, (P, N) px/m at the person, 0 where not seen). Every query takes `cameras`,
    indices of a subset of the columns (None: all), so a planner builds one map of its candidates
    and asks about any deployment of them."""

    grid: CoverageGrid
    camera_ids: tuple[str, ...]
    sees: np.ndarray
    density: np.ndarray

    def index(self, ids: Sequence[str]) -> np.ndarray:
        """Column indices of camera ids."""
        where = {c: i for i, c in enumerate(self.camera_ids)}
        missing = [c for c in ids if c not in where]
        if missing:
            raise ParameterError("cameras", f"not in the coverage map: {', '.join(missing)}")
        return np.array([where[c] for c in ids], dtype=np.int64)

    def _cols(self, cameras: CameraColumns) -> np.ndarray | slice:
        if cameras is None:
            return slice(None)
        idx = np.asarray(cameras, dtype=np.int64).reshape(-1)
        n = len(self.camera_ids)
        if len(idx) and (idx.min() < -n or idx.max() >= n):
            raise ParameterError("cameras", f"column index out of range 0..{n - 1}")
        return idx

    def counts(self, cameras: CameraColumns = None) -> np.ndarray:
        """(P,) how many of the cameras see each point."""
        return self.sees[:, self._cols(cameras)].sum(axis=1)

    def k_fraction(self, k: int, cameras: CameraColumns = None) -> float:
        """Share of the free floor's area seen by at least `k` of the cameras."""
        return float(self.grid.weights @ (self.counts(cameras) >= k))

    def blind_fraction(self, cameras: CameraColumns = None) -> float:
        """Share of the free floor's area seen by none of the cameras."""
        return float(self.grid.weights @ (self.counts(cameras) == 0))

    def zone_min_cameras(self, zone: str | Zone, cameras: CameraColumns = None) -> int:
        """The least number of the cameras seeing a point of the zone."""
        return int(self.counts(cameras)[self.grid.zone_mask(zone)].min())

    def zone_density_share(
        self, zone: str | Zone, px_per_m: float, cameras: CameraColumns = None
    ) -> float:
        """Share of the zone's free floor seen by at least one of the cameras at `px_per_m` or
        more (the geometric ceiling of the zone's DORI probability: people may still hide it)."""
        mask = self.grid.zone_mask(zone)
        w = self.grid.weights[mask]
        if not w.sum() > 0.0:  # a zone smaller than a cell: its one point
            w = np.ones(len(w))
        ok = self.density_map(cameras)[mask] >= px_per_m
        return float(w @ ok / w.sum())

    def density_map(self, cameras: CameraColumns = None) -> np.ndarray:
        """(P,) the best pixel density (px/m) any of the cameras gives at each point, 0 if none."""
        d = self.density[:, self._cols(cameras)]
        return d.max(axis=1) if d.shape[1] else np.zeros(len(self.grid))

    def summary(
        self, cameras: CameraColumns = None, ks: Sequence[int] = SUMMARY_KS
    ) -> CoverageSummary:
        """The blind share, K-coverage for each K of `ks` and every zone of the grid."""
        counts = self.counts(cameras)
        w = self.grid.weights
        zones = {}
        for z in self.grid.zone_list:
            px = z.px_per_m
            share = None if px is None else self.zone_density_share(z, px, cameras)
            zones[z.name] = ZoneCoverage(int(counts[self.grid.zones[z.name]].min()), share, px)
        cols = self._cols(cameras)
        ids = (
            self.camera_ids if isinstance(cols, slice) else tuple(self.camera_ids[i] for i in cols)
        )
        return CoverageSummary(
            blind_fraction=float(w @ (counts == 0)),
            k_fractions={int(k): float(w @ (counts >= k)) for k in sorted(set(ks))},
            zones=zones,
            cameras=ids,
            spacing=self.grid.spacing,
            points=len(self.grid),
        )


def _cameras(
    room: Room, cameras: Cameras | Sequence[Mount] | Sequence[str] | str | int | None
) -> Cameras:
    """A Cameras from mount ids, or anything `scene.resolve_cameras` takes."""
    if isinstance(cameras, Sequence) and not isinstance(cameras, str):
        ids = [c for c in cameras if isinstance(c, str)]
        if ids and len(ids) == len(cameras):
            unknown = [c for c in ids if c not in room.mount_ids]
            if unknown:
                raise ParameterError(
                    "cameras", f"not mounts of {room.source}: {', '.join(unknown)}"
                )
            return Cameras.from_mounts([room.mount(c) for c in ids])
    return resolve_cameras(room, cameras)  # type: ignore[arg-type]


def coverage_map(
    room: Room,
    cameras: Cameras | Sequence[Mount] | Sequence[str] | str | int | None,
    grid: CoverageGrid | None = None,
    *,
    visibility: VisibilityMap | None = None,
    sees: np.ndarray | None = None,
) -> CoverageMap:
    """Coverage of `grid` (default `coverage_grid(room)`) by `cameras` (a Cameras, mounts, mount
    ids or a camera-set spec); `visibility`: their map when the caller has it already; `sees`:
    the grid's (G, N) static visibility when the caller has that (e.g. from a results store)."""
    if visibility is None:
        cams = _cameras(room, cameras)
    else:
        cams = visibility.cameras
        if cameras is not None and _cameras(room, cameras).ids != cams.ids:
            raise ParameterError("visibility", "the visibility map was built for other cameras")
    grid = coverage_grid(room) if grid is None else grid
    if sees is None:
        vis = build_visibility(room, cams) if visibility is None else visibility
        sees = vis.sees(grid.points)
    elif sees.shape != (len(grid.points), len(cams)):
        raise ParameterError(
            "sees", f"shape {sees.shape}, expected {(len(grid.points), len(cams))}"
        )
    plan = np.hypot(
        grid.points[:, None, 0] - cams.positions[None, :, 0],
        grid.points[:, None, 1] - cams.positions[None, :, 1],
    )
    dz = np.asarray(cams.heights, dtype=float) - room.target_height
    metres = np.sqrt(plan**2 + dz**2) * METRES_PER_UNIT[room.units]
    with np.errstate(divide="ignore"):
        density = np.where(sees, cams.focal_px / metres, 0.0)
    return CoverageMap(grid, tuple(cams.ids), sees, density)


class ZoneCoverage(NamedTuple):
    """A zone's static coverage: the least camera count over its points; the share seen at its
    pixel density (None when the zone asks for none) and that density (px/m)."""

    min_cameras: int
    density_share: float | None
    px_per_m: float | None


@dataclass(frozen=True)
class CoverageSummary:
    """What a camera set covers (shares of the free floor's area, estimated on the grid)."""

    blind_fraction: float
    k_fractions: Mapping[int, float]  # K -> share seen by at least K cameras
    zones: Mapping[str, ZoneCoverage]
    cameras: tuple[str, ...] = ()
    spacing: float = 0.0
    points: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "blind_fraction": self.blind_fraction,
            "k_fractions": {str(k): v for k, v in self.k_fractions.items()},
            "zones": {
                name: {
                    "min_cameras": z.min_cameras,
                    "density_share": z.density_share,
                    "px_per_m": z.px_per_m,
                }
                for name, z in self.zones.items()
            },
            "grid": {"spacing": self.spacing, "points": self.points},
        }


def required_ks(room: Room) -> tuple[int, ...]:
    """SUMMARY_KS and the room's own `min_coverage` K."""
    cov = room.requirements.min_coverage
    return tuple(sorted({*SUMMARY_KS, *(() if cov is None else (cov.cameras,))}))


def coverage_summary(
    room: Room,
    cameras: Cameras | Sequence[Mount] | Sequence[str] | str | int | None,
    *,
    grid: CoverageGrid | None = None,
    visibility: VisibilityMap | None = None,
) -> CoverageSummary:
    """`coverage_map(...).summary()` with K = 1..4 and the room's required K."""
    cov = coverage_map(room, cameras, grid, visibility=visibility)
    return cov.summary(ks=required_ks(room))


class CoverageCheck(NamedTuple):
    """One geometric requirement: `what` names it as the room file does (`max_blind_fraction`,
    `min_coverage`, `zones.<name>.min_cameras`), its required and found value and whether it holds."""

    what: str
    required: float
    value: float
    met: bool


def check_coverage(room: Room, summary: CoverageSummary) -> list[CoverageCheck]:
    """The room's geometric requirements against `summary`: the blind share (at most), the
    K-coverage share (at least) and each zone's least camera count (at least); [] if none."""
    req = room.requirements
    out = []
    if req.max_blind_fraction is not None:
        v = summary.blind_fraction
        out.append(
            CoverageCheck(
                "max_blind_fraction", req.max_blind_fraction, v, v <= req.max_blind_fraction
            )
        )
    if req.min_coverage is not None:
        k, f = req.min_coverage.cameras, req.min_coverage.fraction
        if k not in summary.k_fractions:
            raise ParameterError("summary", f"has no K-coverage for K = {k}")
        v = summary.k_fractions[k]
        out.append(CoverageCheck("min_coverage", f, v, v >= f))
    for z in room.zones:
        if z.min_cameras is not None:
            v = summary.zones[z.name].min_cameras
            out.append(
                CoverageCheck(f"zones.{z.name}.min_cameras", z.min_cameras, v, v >= z.min_cameras)
            )
    return out


def dori_band(density: np.ndarray) -> np.ndarray:
    """(P,) int: 0 below detect, 1 detect, 2 observe, 3 recognise, 4 identify (the DORI bands of
    `requirements.DORI_EDITION`, for the pixel-density map)."""
    edges = np.array(sorted(DORI_PX_PER_M.values()))
    return np.searchsorted(edges, np.asarray(density, dtype=float), side="right")
