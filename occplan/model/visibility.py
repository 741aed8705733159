"""Visibility (paper 4.3): per-camera visible polygons, the regions they partition the free floor
into, and the point query the world and the tracker use: which cameras see each point, through
static occluders, walls (non-convex floors included) and the field of view.

Visible polygon of camera i (`VisibilityMap.visible_polygons[i]`): the FOV wedge (and range disk)
inside the free floor, minus the shadow every front-facing boundary edge casts (edges of static
occluders and of the floor outline, so the reflex corners of a non-convex floor shadow too). It
is star-shaped from the camera: a Polygon, or a MultiPolygon of lobes meeting at the camera (a
camera in a reflex corner looking along both walls); empty when the camera faces a wall.
Cameras mounted on a wall or in a corner sit on the boundary: the wedge is cut by the walls
through the apex, edges through the apex cast no shadow, and a mount the loader accepted a
rounding error outside the floor is nudged in (`APEX_NUDGE` x room size).

Regions (`VisibilityMap.regions`): the arrangement of the visible polygons over the free floor.
Each `Region` is a connected part of the free floor seen by exactly one camera set (the empty set
included); together they tile the free floor. `region_of(points)` gives each point's region.
They are computed on first use, and refused (a ParameterError on `cameras`) for more than
`MAX_REGION_CAMERAS` cameras or `MAX_REGION_CROSSINGS` edge crossings unless the limits are
lifted (None).

Where the code lives: `visible_polygons` (one camera's view, its shadows), `regions` (the
arrangement), `visibility_query` (the polar form and its numba kernels); this module builds the
`VisibilityMap` from them and re-exports the kernels.

Every overlay is GEOS's snap-rounding overlay (`grid_size`, GRID x room size) in coordinates local
to the camera or to the free floor: the floating-point overlay can misplace whole pieces where
edges nearly coincide (locationtech/jts#1000, libgeos/geos#1344), as shadows and walls do here.

Point query (`VisibilityMap.sees(points) -> (L, N) bool`): each visible polygon is stored in polar
form around its apex: the boundary vertices sorted by bearing, with the far boundary edge of every
angular sector. The bearing is the slope h/d in the camera frame (monotone inside a < 180 deg
wedge), so a query is one division, a binary search and one cross product.

Numba-callable form, for compiled kernels (the tracker's likelihood loops)::

    from occplan.model.visibility import polar_sees, visible
    pv = vis.polar                     # PolarVisibility: a NamedTuple of arrays, passed to the kernel
    ok = polar_sees(pv, x, y, i)       # inside an @njit function: bool, camera i sees point (x, y)
    ok = visible(x, y, i, pv.origin, pv.axis, pv.tan_half_fov, pv.range2,
                 pv.offsets, pv.slopes, pv.edges)      # the same with the arrays spelled out

    polar_sees(pv: PolarVisibility, x: float64, y: float64, i: int64) -> bool
    visible(x: float64, y: float64, i: int64,
            origin: f8[N, 2], axis: f8[N, 2], tan_half_fov: f8[N], range2: f8[N],
            offsets: i8[N + 1], slopes: f8[S], edges: f8[S, 4]) -> bool

`origin` is each camera's apex, `axis` its (cos, sin) heading, `range2` the squared max range (inf
when unlimited); camera i's sectors are `offsets[i]:offsets[i+1]`, sector k starts at slope
`slopes[k]` (h/d) and is bounded by the edge `edges[k] = (ax, ay, bx, by)`, visible side on its
left. `sees_kernel(points, *pv) -> (L, N) bool` is the batched form.
"""

from __future__ import annotations

import math
from functools import cached_property

import numpy as np
import shapely
from shapely.geometry import Polygon

from occplan.errors import ParameterError
from occplan.model.camera import Cameras
from occplan.model.regions import Region, arrangement
from occplan.model.room import Room
from occplan.model.sightline import bounded_shadow, occluder_spans, vertical_limits
from occplan.model.visibility_query import (
    PolarVisibility,
    flat_sees_kernel,
    polar_sectors,
    polar_sees,
    sees_kernel,
    visible,
)
from occplan.model.visible_polygons import (
    apex_of,
    boundary_edges,
    cast_shadows,
    free_cone,
    incident_edges,
    may_shadow,
    part_at,
    polygonal,
    translate,
)

__all__ = [
    "MAX_REGION_CAMERAS",
    "MAX_REGION_CROSSINGS",
    "PolarVisibility",
    "Region",
    "VisibilityMap",
    "build_visibility",
    "polar_sees",
    "sees_kernel",
    "visible",
]

APEX_NUDGE = 1e-10  # x room size: how far a mount just outside the floor (rounding) moves in
RANGE_QUAD_SEGS = 64  # polygon approximation of a range disk (the point query uses the exact disk)
INCIDENT = 1e-12  # x room size: a camera this close to a boundary edge is on it
GRID = (
    1e-11  # x room size: the snap-rounding grid of every overlay (robust; see docs/visibility.md)
)
MAX_REGION_CAMERAS = 64  # regions of more cameras are refused unless asked for (docs/visibility.md)
MAX_REGION_CROSSINGS = 200_000  # so are arrangements whose edges cross more often (about a minute)


class VisibilityMap:
    """Geometry computed once per (room, camera set), queried for every particle at every step.

    The visible polygons and the polar form are built at once; the regions on first use, and only
    for up to `max_region_cameras` cameras whose visible polygons' edges cross at most
    `max_region_crossings` times (None: no limit; beyond, asking for them raises ParameterError)."""

    def __init__(
        self,
        room: Room,
        cameras: Cameras,
        *,
        max_region_cameras: int | None = MAX_REGION_CAMERAS,
        max_region_crossings: int | None = MAX_REGION_CROSSINGS,
    ) -> None:
        self.room = room
        self.cameras = cameras
        self.max_region_cameras = max_region_cameras
        self.max_region_crossings = max_region_crossings
        self._free = shapely.normalize(room.free_floor)
        minx, miny, maxx, maxy = self._free.bounds
        self._size = max(math.hypot(maxx - minx, maxy - miny), 1e-300)
        self._grid = 10.0 ** round(math.log10(GRID * self._size))  # decimal input stays exact
        # Mounting height (docs/geometry.md): occluders with a top cast bounded shadows, tested
        # apart; the polar form is built on the floor without them (walls and full-height ones).
        self._finite = tuple(o for o in room.static_occluders if o.height is not None)
        self._near, self._far = vertical_limits(cameras, room.visible_height)
        polar_free = self._free
        if self._finite:
            walls = [o.polygon for o in room.static_occluders if o.height is None]
            polar_free = room.outline
            if walls:
                polar_free = shapely.difference(
                    room.outline, shapely.union_all(walls), grid_size=self._grid
                )
            polar_free = shapely.normalize(polygonal(polar_free))
        self._polar_free = polar_free
        self._edges, self._rings = boundary_edges(polar_free)
        apexes, local = [], []
        for i in range(len(cameras)):
            apex = apex_of(polar_free, cameras, i, APEX_NUDGE * self._size)
            apexes.append(apex)
            local.append(self._visible_polygon(i, apex))
        self._apexes = np.array(apexes, dtype=float).reshape(-1, 2)
        self._local = tuple(local)  # apex at the origin, range not clipped: the polar form's
        self.visible_polygons: tuple[shapely.Geometry, ...] = tuple(
            translate(self._clip_to_range(i, p), self._apexes[i]) for i, p in enumerate(local)
        )
        self.polar: PolarVisibility = self._polar()

    # -- the query ----------------------------------------------------------------------------

    def sees(self, points: np.ndarray) -> np.ndarray:
        """(L, N) bool: camera i has a clear line of sight to point l (static occluders, walls, FOV,
        range). Moving occluders are not considered here."""
        pts = points
        if not (
            isinstance(pts, np.ndarray)
            and pts.dtype == np.float64
            and pts.ndim == 2
            and pts.shape[1] == 2
            and pts.flags.c_contiguous
        ):
            pts = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 2))
        kernel, args = self._query
        return kernel(pts, *args)

    @cached_property
    def _query(self) -> tuple:
        """The point query's kernel and its arguments, chosen once (the call is per step)."""
        if self.cameras.has_height:
            return sees_kernel, tuple(self.polar)
        return flat_sees_kernel, tuple(self.polar[:7])  # the 2-D model: the paper's polar test

    @cached_property
    def regions(self) -> tuple[Region, ...]:
        """The arrangement of the visible polygons over the free floor, sorted by camera set.

        Raises ParameterError('cameras', ...) for more than `max_region_cameras` cameras, or when the visible
        polygons' edges cross more than `max_region_crossings` times (the arrangement has about
        one region per crossing, and takes about 0.3 ms per region)."""
        n, limit = len(self.cameras), self.max_region_cameras
        if limit is not None and n > limit:
            raise ParameterError(
                "cameras",
                f"regions of {n} cameras: refused above {limit} cameras (the arrangement grows "
                "about quadratically with the cameras and would take minutes); choose fewer "
                "cameras, or build_visibility(..., max_region_cameras=None)",
            )
        regions = arrangement(
            self._free, self.visible_polygons, self._grid, self.max_region_crossings
        )
        for r in regions:
            shapely.prepare(r.polygon)
        return regions

    def region_of(self, points: np.ndarray) -> np.ndarray:
        """(L,) int: index into `regions` of each point's region, -1 off the free floor."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        out = np.full(len(pts), -1, dtype=np.int64)
        if not len(pts):
            return out
        seen = self.sees(pts)
        n = seen.shape[1]
        if n <= 62:  # one int64 code per camera set, looked up in a sorted table
            codes = seen.astype(np.int64) @ (np.int64(1) << np.arange(n, dtype=np.int64))
            table_codes, table_ids = self._code_table
            pos = np.minimum(np.searchsorted(table_codes, codes), max(len(table_codes) - 1, 0))
            rid = np.full(len(pts), -2, dtype=np.int64)
            if len(table_codes):
                rid = np.where(table_codes[pos] == codes, table_ids[pos], -2)
        else:
            rows, codes = np.unique(seen, axis=0, return_inverse=True)
            codes = codes.reshape(-1)
            single = [self._regions_by_set.get(tuple(np.flatnonzero(r).tolist()), []) for r in rows]
            rid = np.array(
                [
                    ids[0] if len(ids) == 1 and r.any() else -2
                    for ids, r in zip(single, rows, strict=True)
                ]
            )[codes]
        hit = rid >= 0
        out[hit] = rid[hit]
        pending = np.flatnonzero(~hit)
        todo = []
        for code in np.unique(codes[pending]):  # several components, the unseen set, or noise
            members = pending[codes[pending] == code]
            key = tuple(np.flatnonzero(seen[members[0]]).tolist())
            todo.append((self._regions_by_set.get(key, []), members))
        for ids, members in todo:
            rest = members
            for k in ids:
                inside = shapely.intersects_xy(self.regions[k].polygon, *pts[rest].T)
                out[rest[inside]] = k
                rest = rest[~inside]
            if len(rest):  # within rounding of a region edge: any region holding the point
                out[rest] = self._locate_slow(pts[rest])
        return out

    def coverage_areas(self) -> np.ndarray:
        """(N + 1,) free-floor area seen by exactly k cameras, k = 0..N."""
        out = np.zeros(len(self.cameras) + 1)
        for r in self.regions:
            out[len(r.cameras)] += r.area
        return out

    @property
    def free_floor(self) -> shapely.Geometry:
        return self._free

    # -- construction -------------------------------------------------------------------------

    @cached_property
    def _regions_by_set(self) -> dict[tuple[int, ...], list[int]]:
        out: dict[tuple[int, ...], list[int]] = {}
        for r in self.regions:
            out.setdefault(r.cameras, []).append(r.id)
        return out

    @cached_property
    def _code_table(self) -> tuple[np.ndarray, np.ndarray]:
        """Sorted camera-set codes (bit i = camera i) of the sets that form exactly one region."""
        pairs = sorted(
            (sum(1 << i for i in key), ids[0])
            for key, ids in self._regions_by_set.items()
            if len(ids) == 1 and key
        )
        codes = np.array([c for c, _ in pairs], dtype=np.int64)
        return codes, np.array([r for _, r in pairs], dtype=np.int64)

    def _locate_slow(self, pts: np.ndarray) -> np.ndarray:
        polys = np.array([r.polygon for r in self.regions], dtype=object)
        tol = 1e-9 * self._size
        out = np.full(len(pts), -1, dtype=np.int64)
        near = shapely.points(pts)
        on_floor = shapely.distance(self._free, near) <= tol
        for j in np.flatnonzero(on_floor):
            d = shapely.distance(polys, near[j])
            k = int(np.argmin(d))
            if d[k] <= tol:
                out[j] = k
        return out

    def _visible_polygon(self, i: int, apex: np.ndarray) -> shapely.Geometry:
        """Camera i's visible polygon in coordinates local to its apex (the origin there), cut at
        a polygon around its range circle (not inside it: the polar form's source)."""
        cam, grid = self.cameras, self._grid
        free = translate(self._polar_free, -apex)
        edges = self._edges - np.tile(apex, 2)
        origin = np.zeros(2)
        far = 1.5 * float(np.hypot(*edges[:, :2].T).max(initial=self._size))  # past the floor
        psi, hf = float(cam.headings[i]), float(cam.half_fov[i])
        ang = np.linspace(psi - hf, psi + hf, 2 + int(math.ceil(2 * hf / (math.pi / 8))))
        wedge = Polygon(np.vstack([origin, far * np.column_stack([np.cos(ang), np.sin(ang)])]))
        base = polygonal(shapely.intersection(wedge, free, grid_size=grid))
        incident = incident_edges(edges, origin, INCIDENT * self._size)
        if incident.any():  # on a wall, in a corner: only the floor's own directions at the apex
            cone = free_cone(edges[incident], origin, far)
            base = polygonal(shapely.intersection(base, cone, grid_size=grid))
        reach = float(cam.max_range[i])
        if np.isfinite(reach):  # beyond the range nothing is asked: cut it off (and its edges)
            reach *= (1.0 + 1e-9) / math.cos(math.pi / (4 * RANGE_QUAD_SEGS))  # around the circle
            disk = shapely.Point(0.0, 0.0).buffer(reach, quad_segs=RANGE_QUAD_SEGS)
            base = polygonal(shapely.intersection(base, disk, grid_size=grid))
        cast = ~incident & may_shadow(edges, psi, hf, reach)
        shadows = cast_shadows(edges, self._rings, cast, (psi, hf), far, grid)
        if shadows is not None:
            base = polygonal(shapely.difference(base, shadows, grid_size=grid))
        return part_at(base, origin, 1e-6 * self._size)

    def _clip_to_range(self, i: int, poly: shapely.Geometry) -> shapely.Geometry:
        """The local visible polygon `poly` of camera i inside its range disk; with mounting
        heights, the disk of the vertical FOV's far limit too, then `_clip_vertical`."""
        r = float(self.cameras.max_range[i])
        if self.cameras.has_height:
            r = min(r, float(self._far[i]))
        if np.isfinite(r):
            disk = shapely.Point(0.0, 0.0).buffer(r, quad_segs=RANGE_QUAD_SEGS)
            clipped = polygonal(shapely.intersection(poly, disk, grid_size=self._grid))
            poly = part_at(clipped, np.zeros(2), 1e-6 * self._size)
        return self._clip_vertical(i, poly) if self.cameras.has_height else poly

    def _clip_vertical(self, i: int, poly: shapely.Geometry) -> shapely.Geometry:
        """2.5-D: `poly` (local to camera i's apex) without the blind disk under the camera and
        the bounded shadows of the occluders with a top, on the free floor (no longer
        star-shaped). Unchanged when neither applies (heights that reduce to the 2-D model)."""
        grid, near = self._grid, float(self._near[i])
        if not float(self._far[i]) >= near:
            return Polygon()
        if near > 0.0:
            blind = shapely.Point(0.0, 0.0).buffer(near, quad_segs=RANGE_QUAD_SEGS)
            poly = polygonal(shapely.difference(poly, blind, grid_size=grid))
        if not self._finite:
            return poly
        apex = self._apexes[i]
        lo, hi = self._spans
        far = 2.0 * self._size
        shadows = [
            bounded_shadow(np.zeros(2), translate(o.polygon, -apex), lo[i, k], hi[i, k], far, grid)
            for k, o in enumerate(self._finite)
            if lo[i, k] < hi[i, k]
        ]
        if shadows:
            poly = polygonal(shapely.difference(poly, shapely.union_all(shadows), grid_size=grid))
        return polygonal(shapely.intersection(poly, translate(self._free, -apex), grid_size=grid))

    @cached_property
    def _spans(self) -> tuple[np.ndarray, np.ndarray]:
        tops = np.array([o.height for o in self._finite], dtype=float)
        return occluder_spans(self.cameras, tops, self.room.visible_height)

    def _polar(self) -> PolarVisibility:
        cam = self.cameras
        occ_edges = []
        for o in self._finite:
            ring = np.asarray(o.polygon.exterior.coords)
            occ_edges.append(np.hstack([ring[:-1], ring[1:]]))
        occ_sizes = [len(e) for e in occ_edges]
        axis = np.column_stack([np.cos(cam.headings), np.sin(cam.headings)])
        offsets = [0]
        slopes, edges = [], []
        for i, poly in enumerate(self._local):
            s, e = polar_sectors(poly, np.zeros(2), axis[i], 1e-9 * self._size)
            slopes.append(s)
            edges.append(e + np.tile(self._apexes[i], 2))
            offsets.append(offsets[-1] + len(s))
        return PolarVisibility(
            origin=np.ascontiguousarray(self._apexes),
            axis=np.ascontiguousarray(axis),
            tan_half_fov=np.tan(cam.half_fov).astype(float),
            range2=(np.minimum(cam.max_range, self._far) ** 2).astype(float),
            offsets=np.array(offsets, dtype=np.int64),
            slopes=np.concatenate(slopes) if slopes else np.zeros(0),
            edges=np.ascontiguousarray(np.concatenate(edges)) if edges else np.zeros((0, 4)),
            near2=(self._near**2).astype(float),
            cut_lo=np.ascontiguousarray(self._spans[0], dtype=float),
            cut_hi=np.ascontiguousarray(self._spans[1], dtype=float),
            occ_offsets=np.cumsum([0, *occ_sizes]).astype(np.int64),
            occ_edges=np.ascontiguousarray(np.vstack([*occ_edges, np.zeros((0, 4))])),
            occ_boxes=np.array([o.polygon.bounds for o in self._finite], dtype=float).reshape(
                -1, 4
            ),
        )


def build_visibility(
    room: Room,
    cameras: Cameras,
    *,
    max_region_cameras: int | None = MAX_REGION_CAMERAS,
    max_region_crossings: int | None = MAX_REGION_CROSSINGS,
) -> VisibilityMap:
    """The visibility geometry of `cameras` in `room` (paper 4.3); regions computed on first use,
    within the two limits (None: no limit; see `VisibilityMap.regions`)."""
    return VisibilityMap(
        room,
        cameras,
        max_region_cameras=max_region_cameras,
        max_region_crossings=max_region_crossings,
    )
