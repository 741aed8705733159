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
They are computed on first use, and refused (InputError) for more than `MAX_REGION_CAMERAS`
cameras or `MAX_REGION_CROSSINGS` edge crossings unless the limits are lifted (None).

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
from dataclasses import dataclass
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np
import shapely
from numba import njit
from shapely.geometry import Polygon

from occplan.errors import InputError, OccplanError
from occplan.model.camera import Cameras
from occplan.model.room import Room

APEX_NUDGE = 1e-10  # x room size: how far a mount just outside the floor (rounding) moves in
RANGE_QUAD_SEGS = 64  # polygon approximation of a range disk (the point query uses the exact disk)
INCIDENT = 1e-12  # x room size: a camera this close to a boundary edge is on it
SLIVER = 1e-12  # x free-floor area: pieces of the arrangement smaller than this are numerical noise
GRID = (
    1e-11  # x room size: the snap-rounding grid of every overlay (robust; see docs/visibility.md)
)
MAX_REGION_CAMERAS = 64  # regions of more cameras are refused unless asked for (docs/visibility.md)
MAX_REGION_CROSSINGS = 200_000  # so are arrangements whose edges cross more often (about a minute)


@dataclass(frozen=True)
class Region:
    """A maximal connected part of the free floor seen by exactly the same set of cameras."""

    id: int
    cameras: tuple[int, ...]  # indices into the VisibilityMap's cameras
    polygon: shapely.Geometry

    @property
    def area(self) -> float:
        return float(self.polygon.area)

    @property
    def centroid(self) -> tuple[float, float]:
        c = self.polygon.centroid
        return (float(c.x), float(c.y))


class PolarVisibility(NamedTuple):
    """Every camera's visible polygon in polar form (see the module docstring)."""

    origin: np.ndarray  # (N, 2) apex (the camera, nudged into the floor when on the boundary)
    axis: np.ndarray  # (N, 2) cos, sin of the heading
    tan_half_fov: np.ndarray  # (N,)
    range2: np.ndarray  # (N,) squared max range, inf when unlimited
    offsets: np.ndarray  # (N + 1,) int64: camera i's sectors are offsets[i]:offsets[i+1]
    slopes: np.ndarray  # (S,) slope h/d where each sector starts, increasing per camera
    edges: np.ndarray  # (S, 4) boundary edge (ax, ay, bx, by) of each sector, visible side left


@njit(cache=True, nogil=True)
def visible(x, y, i, origin, axis, tan_half_fov, range2, offsets, slopes, edges):  # noqa: PLR0913
    """Camera i sees point (x, y) through static occluders, walls, FOV and range (numba-callable)."""
    dx = x - origin[i, 0]
    dy = y - origin[i, 1]
    c = axis[i, 0]
    s = axis[i, 1]
    depth = c * dx + s * dy
    if not depth > 0.0:
        return False
    lateral = c * dy - s * dx
    if abs(lateral) > tan_half_fov[i] * depth:
        return False
    if dx * dx + dy * dy > range2[i]:
        return False
    lo = offsets[i]
    hi = offsets[i + 1] - 1
    if hi < lo:
        return False
    slope = lateral / depth
    while lo < hi:  # last sector starting at or before this bearing
        mid = (lo + hi + 1) >> 1
        if slopes[mid] <= slope:
            lo = mid
        else:
            hi = mid - 1
    ax = edges[lo, 0]
    ay = edges[lo, 1]
    return (edges[lo, 2] - ax) * (y - ay) - (edges[lo, 3] - ay) * (x - ax) >= 0.0


@njit(cache=True, nogil=True)
def polar_sees(pv, x, y, i):
    """`visible` taking the PolarVisibility tuple itself (numba-callable)."""
    return visible(
        x, y, i, pv.origin, pv.axis, pv.tan_half_fov, pv.range2, pv.offsets, pv.slopes, pv.edges
    )


@njit(cache=True, nogil=True)
def sees_kernel(points, origin, axis, tan_half_fov, range2, offsets, slopes, edges):
    """(L, N) bool: `visible` for every point and camera."""
    n = origin.shape[0]
    out = np.empty((points.shape[0], n), dtype=np.bool_)
    for l in range(points.shape[0]):  # noqa: E741
        x = points[l, 0]
        y = points[l, 1]
        for i in range(n):
            out[l, i] = visible(x, y, i, origin, axis, tan_half_fov, range2, offsets, slopes, edges)
    return out


class VisibilityMap:
    """Geometry computed once per (room, camera set), queried for every particle at every step.

    The visible polygons and the polar form are built at once; the regions on first use, and only
    for up to `max_region_cameras` cameras whose visible polygons' edges cross at most
    `max_region_crossings` times (None: no limit; beyond, asking for them raises InputError)."""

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
        self._edges, self._rings = _boundary_edges(self._free)
        apexes, local = [], []
        for i in range(len(cameras)):
            apex = _apex(self._free, cameras, i, APEX_NUDGE * self._size)
            apexes.append(apex)
            local.append(self._visible_polygon(i, apex))
        self._apexes = np.array(apexes, dtype=float).reshape(-1, 2)
        self._local = tuple(local)  # apex at the origin, range not clipped: the polar form's
        self.visible_polygons: tuple[shapely.Geometry, ...] = tuple(
            _translate(self._clip_to_range(i, p), self._apexes[i]) for i, p in enumerate(local)
        )
        self.polar: PolarVisibility = self._polar()

    # -- the query ----------------------------------------------------------------------------

    def sees(self, points: np.ndarray) -> np.ndarray:
        """(L, N) bool: camera i has a clear line of sight to point l (static occluders, walls, FOV,
        range). Moving occluders are not considered here."""
        pts = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 2))
        return sees_kernel(pts, *self.polar)

    @cached_property
    def regions(self) -> tuple[Region, ...]:
        """The arrangement of the visible polygons over the free floor, sorted by camera set.

        Raises InputError for more than `max_region_cameras` cameras, or when the visible
        polygons' edges cross more than `max_region_crossings` times (the arrangement has about
        one region per crossing, and takes about 0.3 ms per region)."""
        n, limit = len(self.cameras), self.max_region_cameras
        if limit is not None and n > limit:
            raise InputError(
                f"regions of {n} cameras: refused above {limit} cameras (the arrangement grows "
                "about quadratically with the cameras and would take minutes); choose fewer "
                "cameras (--cameras), or build_visibility(..., max_region_cameras=None)"
            )
        regions = _arrangement(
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
        free = _translate(self._free, -apex)
        edges = self._edges - np.tile(apex, 2)
        origin = np.zeros(2)
        far = 1.5 * float(np.hypot(*edges[:, :2].T).max(initial=self._size))  # past the floor
        psi, hf = float(cam.headings[i]), float(cam.half_fov[i])
        ang = np.linspace(psi - hf, psi + hf, 2 + int(math.ceil(2 * hf / (math.pi / 8))))
        wedge = Polygon(np.vstack([origin, far * np.column_stack([np.cos(ang), np.sin(ang)])]))
        base = _polygonal(shapely.intersection(wedge, free, grid_size=grid))
        incident = _incident(edges, origin, INCIDENT * self._size)
        if incident.any():  # on a wall, in a corner: only the floor's own directions at the apex
            cone = _free_cone(edges[incident], origin, far)
            base = _polygonal(shapely.intersection(base, cone, grid_size=grid))
        reach = float(cam.max_range[i])
        if np.isfinite(reach):  # beyond the range nothing is asked: cut it off (and its edges)
            reach *= (1.0 + 1e-9) / math.cos(math.pi / (4 * RANGE_QUAD_SEGS))  # around the circle
            disk = shapely.Point(0.0, 0.0).buffer(reach, quad_segs=RANGE_QUAD_SEGS)
            base = _polygonal(shapely.intersection(base, disk, grid_size=grid))
        cast = ~incident & _may_shadow(edges, psi, hf, reach)
        shadows = _shadows(edges, self._rings, cast, (psi, hf), far, grid)
        if shadows is not None:
            base = _polygonal(shapely.difference(base, shadows, grid_size=grid))
        return _part_at(base, origin, 1e-6 * self._size)

    def _clip_to_range(self, i: int, poly: shapely.Geometry) -> shapely.Geometry:
        """The local visible polygon `poly` of camera i inside its range disk."""
        r = float(self.cameras.max_range[i])
        if not np.isfinite(r):
            return poly
        disk = shapely.Point(0.0, 0.0).buffer(r, quad_segs=RANGE_QUAD_SEGS)
        clipped = _polygonal(shapely.intersection(poly, disk, grid_size=self._grid))
        return _part_at(clipped, np.zeros(2), 1e-6 * self._size)

    def _polar(self) -> PolarVisibility:
        cam = self.cameras
        axis = np.column_stack([np.cos(cam.headings), np.sin(cam.headings)])
        offsets = [0]
        slopes, edges = [], []
        for i, poly in enumerate(self._local):
            s, e = _polar_sectors(poly, np.zeros(2), axis[i], 1e-9 * self._size)
            slopes.append(s)
            edges.append(e + np.tile(self._apexes[i], 2))
            offsets.append(offsets[-1] + len(s))
        return PolarVisibility(
            origin=np.ascontiguousarray(self._apexes),
            axis=np.ascontiguousarray(axis),
            tan_half_fov=np.tan(cam.half_fov).astype(float),
            range2=(cam.max_range**2).astype(float),
            offsets=np.array(offsets, dtype=np.int64),
            slopes=np.concatenate(slopes) if slopes else np.zeros(0),
            edges=np.ascontiguousarray(np.concatenate(edges)) if edges else np.zeros((0, 4)),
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


# ---------------------------------------------------------------------------------------------
# Geometry helpers
# ---------------------------------------------------------------------------------------------


def _translate(geom: Any, offset: np.ndarray) -> Any:
    """`geom` (a geometry or an array of them) moved by `offset`."""
    return shapely.transform(geom, lambda xy: xy + offset)


def _polygonal(geom: shapely.Geometry) -> shapely.Geometry:
    """The polygons of an overlay result (lines and points where inputs touch have no area)."""
    if shapely.get_type_id(geom) in (3, 6):  # Polygon, MultiPolygon
        return geom
    parts = shapely.get_parts(shapely.get_parts(geom))
    parts = parts[shapely.get_type_id(parts) == 3]
    if not len(parts):
        return Polygon()
    return parts[0] if len(parts) == 1 else shapely.MultiPolygon(list(parts))


def _boundary_edges(free: shapely.Geometry) -> tuple[np.ndarray, np.ndarray]:
    """(E, 4) every boundary edge of the free floor, oriented with the free floor on its left,
    ring by ring in order along each ring, and (E,) the index of each edge's ring."""
    free = shapely.orient_polygons(free, exterior_cw=False)
    out: list[np.ndarray] = []
    ring_ids: list[np.ndarray] = []
    for poly in shapely.get_parts(free):
        for ring in [poly.exterior, *poly.interiors]:
            c = np.asarray(ring.coords)
            out.append(np.hstack([c[:-1], c[1:]]))
            ring_ids.append(np.full(len(c) - 1, len(ring_ids)))
    if not out:
        return np.zeros((0, 4)), np.zeros(0, dtype=np.int64)
    return np.vstack(out), np.concatenate(ring_ids)


def _apex(free: shapely.Geometry, cam: Cameras, i: int, nudge: float) -> np.ndarray:
    """The camera position when it is on the free floor or its boundary (walls, corners); a mount
    the loader accepted just outside it (rounding) is nudged in, along the heading or across the
    FOV, by the smallest of `nudge` x 1, 10, ..., 10^4 that lands inside."""
    c = cam.positions[i].astype(float)
    if shapely.intersects_xy(free, *c):
        return c
    psi, hf = float(cam.headings[i]), float(cam.half_fov[i])
    for scale in (1.0, 10.0, 100.0, 1e3, 1e4):
        for frac in (0.0, 0.5, -0.5, 0.9, -0.9, 0.25, -0.25, 0.75, -0.75):
            a = psi + frac * hf
            p = c + scale * nudge * np.array([math.cos(a), math.sin(a)])
            if shapely.contains_xy(free, *p):
                return p
    return c  # no inward direction inside the FOV: the camera sees nothing


def _incident(edges: np.ndarray, apex: np.ndarray, tol: float) -> np.ndarray:
    """(E,) bool: boundary edges passing within `tol` of the apex (the camera is on them)."""
    return _segment_distance(edges - np.tile(apex, 2)) <= tol


def _segment_distance(edges: np.ndarray) -> np.ndarray:
    """(E,) distance from the origin to each segment (ax, ay, bx, by)."""
    a, ab = edges[:, :2], edges[:, 2:] - edges[:, :2]
    t = np.clip(-(a * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-300), 0.0, 1.0)
    return np.hypot(*(a + t[:, None] * ab).T)


def _may_shadow(edges: np.ndarray, psi: float, half_fov: float, max_range: float) -> np.ndarray:
    """(E,) bool: the edges (local to the apex) whose shadow can reach the FOV wedge and range.

    A shadow lies in every half-plane through the apex that holds its edge, and beyond the edge's
    nearest point: an edge wholly behind the camera, right of the wedge's right ray, left of its
    left ray or out of range casts nothing the camera could see."""
    a, b = edges[:, :2], edges[:, 2:]

    def left_of(angle: float, p: np.ndarray) -> np.ndarray:  # cross(ray, p): > 0 left of the ray
        return math.cos(angle) * p[:, 1] - math.sin(angle) * p[:, 0]

    def ahead(p: np.ndarray) -> np.ndarray:
        return math.cos(psi) * p[:, 0] + math.sin(psi) * p[:, 1]

    right, left = psi - half_fov, psi + half_fov
    out = (left_of(right, a) < 0) & (left_of(right, b) < 0)
    out |= (left_of(left, a) > 0) & (left_of(left, b) > 0)
    out |= (ahead(a) <= 0) & (ahead(b) <= 0)
    if np.isfinite(max_range):
        out |= _segment_distance(edges) > max_range
    return ~out


def _free_cone(incident: np.ndarray, apex: np.ndarray, far: float) -> shapely.Geometry:
    """The directions from a boundary point into the free floor, as a polygon out to `far`.

    The edges through the apex, read as rays from it, split the turn into sectors; the sector just
    counter-clockwise of a ray along an edge leaving the apex (free floor on an edge's left) is
    free, the others are not. Rays use the edges' own vertices, so the cone's sides lie exactly
    on the walls (no slivers between a wall and the cone)."""
    rays = []  # (bearing, leaves the apex, unit vector)
    for ax, ay, bx, by in incident:
        for (x, y), leaving in (((bx, by), True), ((ax, ay), False)):
            v = np.array([x, y]) - apex
            n = math.hypot(*v)
            if n > 0.0:
                rays.append((math.atan2(v[1], v[0]), leaving, v / n))
    rays.sort(key=lambda r: r[0])
    sectors = []
    for k, (bearing, leaving, u) in enumerate(rays):
        if not leaving:
            continue
        nxt_bearing, _, nxt_u = rays[(k + 1) % len(rays)]
        span = (nxt_bearing - bearing) % (2 * math.pi)
        if span == 0.0:
            continue
        arc = bearing + np.linspace(0.0, span, 2 + int(math.ceil(span / (math.pi / 8))))[1:-1]
        ring = np.vstack(
            [
                apex,
                apex + far * u,
                apex + far * np.column_stack([np.cos(arc), np.sin(arc)]),
                apex + far * nxt_u,
            ]
        )
        sectors.append(Polygon(ring))
    return shapely.union_all(sectors) if sectors else Polygon()


def _shadows(
    edges: np.ndarray,
    rings: np.ndarray,
    cast: np.ndarray,
    wedge: tuple[float, float],
    far: float,
    grid: float,
) -> shapely.Geometry | None:
    """Union of the shadows that the front-facing `cast` edges (local to the apex, the origin)
    throw, out to the square of half-side `far` around the apex.

    Consecutive front-facing edges of one ring form a chain running counter-clockwise around the
    apex; a chain turning less than 3/2 pi casts one shadow polygon: the chain, the rays through
    its ends out to the square, and the square's corners between them. Every shadow ends on the
    same four lines (not on arcs whose chords nearly coincide, which make the union slow), and
    all are built in one `shapely.polygons` call and unioned. A chain hidden behind nearer ones
    at every bearing of the FOV wedge (`wedge` = heading, half FOV) that it spans is left out."""
    psi, half_fov = wedge
    a, b = edges[:, :2], edges[:, 2:]
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    scale = np.maximum(np.hypot(*a.T) * np.hypot(*b.T), 1e-300)
    idx = np.flatnonzero(cast & (cross > 1e-14 * scale))  # apex strictly on the free side
    if not len(idx):
        return None
    span = np.arctan2(cross[idx], (a[idx] * b[idx]).sum(1))  # (0, pi): turn around the apex
    start = np.ones(len(idx), dtype=bool)
    start[1:] = (np.diff(idx) != 1) | (rings[idx[1:]] != rings[idx[:-1]])
    turned = np.cumsum(span) - span  # before each edge, from the start of its chain
    turned -= turned[np.flatnonzero(start)][np.cumsum(start) - 1]
    quarter = np.floor(turned / (math.pi / 2))
    start[1:] |= quarter[1:] != quarter[:-1]
    first = np.flatnonzero(start)
    dist = np.maximum(np.hypot(*a[idx].T), np.hypot(*b[idx].T))
    hidden = _hidden(
        np.arctan2(a[idx[first], 1], a[idx[first], 0]) - (psi - half_fov),
        np.add.reduceat(span, first),
        np.minimum.reduceat(_segment_distance(edges[idx]), first),
        np.maximum.reduceat(dist, first),
        2 * half_fov,
    )
    keep = ~hidden[np.cumsum(start) - 1]  # whole chains only: their starts stay starts
    idx, span, start = idx[keep], span[keep], start[keep]
    if not len(idx):
        return None
    first = np.flatnonzero(start)
    last = np.append(first[1:], len(idx)) - 1
    turn = np.add.reduceat(span, first)
    head, tail = a[idx[first]], b[idx[last]]  # where each chain starts and ends
    bearing = np.arctan2(head[:, 1], head[:, 0])
    corner_angle = math.pi / 4 + np.arange(4) * (math.pi / 2)
    rel = (corner_angle[None, :] - bearing[:, None]) % (2 * math.pi)  # (K, 4)
    corner_in = (rel > 0) & (rel < turn[:, None])
    kc, mc = np.nonzero(corner_in)
    corners = far * np.column_stack([np.sign(np.cos(corner_angle)), np.sign(np.sin(corner_angle))])
    # Every point with its chain and a key ordering it along the chain's ring: the chain's
    # vertices, its last end, the far end of that ray, the corners clockwise, the far end of the
    # first ray, the first vertex again (closing).
    lk = last.astype(float)
    pts = np.vstack([a[idx], tail, _on_square(tail, far), corners[mc], _on_square(head, far), head])
    key = np.concatenate(
        [
            np.arange(len(idx), dtype=float),
            lk + 0.1,
            lk + 0.2,
            lk[kc] + 0.3 + 0.4 * (1.0 - rel[kc, mc] / (2 * math.pi)),
            lk + 0.8,
            lk + 0.9,
        ]
    )
    chain = np.cumsum(start) - 1
    ring_of = np.concatenate(
        [chain, *([np.arange(len(first))] * 2), kc, *([np.arange(len(first))] * 2)]
    )
    order = np.argsort(key, kind="stable")
    shadows = shapely.polygons(shapely.linearrings(pts[order], indices=ring_of[order]))
    return _union_in_order(shadows[np.argsort(bearing + turn / 2)], grid)


def _union_in_order(geoms: np.ndarray, grid: float) -> shapely.Geometry:
    """Union of `geoms` by pairs of neighbours in the given order, level by level (one vectorised
    call per level). For shadows sorted by bearing this is 3-4 x faster than `union_all`, whose
    tree groups the long wedges by their (all overlapping) bounding boxes."""
    while len(geoms) > 1:
        if len(geoms) % 2:
            geoms = np.append(geoms, Polygon())
        geoms = shapely.union(geoms[0::2], geoms[1::2], grid_size=grid)
    return geoms[0]


def _hidden(
    start: np.ndarray,
    turn: np.ndarray,
    near: np.ndarray,
    reach: np.ndarray,
    width: float,
    bins: int = 512,
    block: int = 2048,
) -> np.ndarray:
    """(K,) bool: chains whose shadow lies inside the others' within the wedge of `width`.

    Chain k spans the bearings start[k] .. start[k] + turn[k] (radians from the wedge's right
    ray), its points lie between distances near[k] and reach[k] of the apex. Every point at a
    bearing a chain spans and farther than its reach is in its shadow, so a chain is hidden when,
    at every bin of bearings of the wedge it touches, some chain spanning that whole bin reaches
    less far than it comes near (a one-dimensional depth buffer)."""
    edge = np.linspace(0.0, width, bins + 1)
    lo = np.mod(start, 2 * math.pi)[:, None]
    hi = lo + turn[:, None]
    depth = np.full(bins, np.inf)
    hidden = np.zeros(len(start), dtype=bool)
    for lap in (0, 1):  # the spans, and the spans past 2 pi wrapped back to the wedge
        off = 2 * math.pi * lap
        for k in range(0, len(start), block):
            spans = (lo[k : k + block] - off <= edge[:-1]) & (edge[1:] <= hi[k : k + block] - off)
            depth = np.minimum(depth, np.where(spans, reach[k : k + block, None], np.inf).min(0))
    for k in range(0, len(start), block):
        sl = slice(k, k + block)
        clear = np.zeros((len(start[sl]), bins), dtype=bool)
        for off in (0.0, 2 * math.pi):
            touch = (lo[sl] - off < edge[1:]) & (hi[sl] - off > edge[:-1])
            clear |= touch & (depth >= near[sl, None])
        hidden[sl] = ~clear.any(axis=1)
    return hidden


def _on_square(p: np.ndarray, far: float) -> np.ndarray:
    """(K, 2) where the rays from the origin through `p` leave the square of half-side `far`,
    exactly on its sides."""
    ax, ay = np.abs(p[:, 0]), np.abs(p[:, 1])
    out = far * p / np.maximum(ax, ay)[:, None]
    xside = ax >= ay
    out[xside, 0] = np.copysign(far, p[xside, 0])
    out[~xside, 1] = np.copysign(far, p[~xside, 1])
    return out


def _part_at(geom: shapely.Geometry, apex: np.ndarray, tol: float) -> shapely.Geometry:
    """The polygons of `geom` touching the apex (drops numerical crumbs): one polygon, or a
    MultiPolygon of lobes meeting at the apex (a camera in a reflex corner looking along both
    walls); empty if none."""
    parts = [p for p in shapely.get_parts(geom) if isinstance(p, Polygon) and not p.is_empty]
    pt = shapely.Point(apex)
    parts = [p for p in parts if p.distance(pt) <= tol]
    if not parts:
        return Polygon()
    return parts[0] if len(parts) == 1 else shapely.MultiPolygon(parts)


def _polar_sectors(
    geom: shapely.Geometry, apex: np.ndarray, axis: np.ndarray, near: float
) -> tuple[np.ndarray, np.ndarray]:
    """Sector start slopes (h/d) and far edges of a polygon (or lobes) star-shaped from its vertex
    `apex`; sentinel sectors, whose edge rejects every point, fill the bearings outside it."""
    lobes = sorted(
        (
            lobe
            for lobe in (_lobe_sectors(p, apex, axis, near) for p in shapely.get_parts(geom))
            if lobe
        ),
        key=lambda lobe: lobe[0][0],
    )
    if not lobes:
        return np.zeros(0), np.zeros((0, 4))
    reject = np.array([[*apex, apex[0] - axis[1], apex[1] + axis[0]]])  # every point on its right
    slopes, edges = [np.array([-np.inf])], [reject]
    for start, end, e in lobes:
        slopes += [start, np.array([end])]
        edges += [e, reject]
    return np.concatenate(slopes), np.vstack(edges)


def _lobe_sectors(
    poly: shapely.Geometry, apex: np.ndarray, axis: np.ndarray, near: float
) -> tuple[np.ndarray, float, np.ndarray] | None:
    """(starts, end, edges) of one star-shaped polygon with the apex on its boundary, or None."""
    if poly.is_empty or poly.area == 0:
        return None
    ring = np.asarray(poly.exterior.coords)[:-1]
    if not poly.exterior.is_ccw:
        ring = ring[::-1]
    k0 = int(np.argmin(np.hypot(*(ring - apex).T)))
    ring = np.roll(ring, -k0, axis=0)[1:]  # from the apex CCW: right-most bearing first
    ring = ring[np.hypot(*(ring - apex).T) > near]  # crumbs at the apex have no bearing
    rel = ring - apex
    depth = rel @ axis
    lateral = rel[:, 1] * axis[0] - rel[:, 0] * axis[1]
    slope = np.maximum.accumulate(lateral / np.maximum(depth, 1e-300))
    start, end = slope[:-1], slope[1:]
    keep = end > start  # radial edges (shadow boundaries, walls through the apex) span no bearing
    if not keep.any():
        return None
    return start[keep], float(end[keep][-1]), np.hstack([ring[:-1], ring[1:]])[keep]


def _arrangement(
    free: shapely.Geometry,
    visible: tuple[shapely.Geometry, ...],
    grid: float,
    max_crossings: int | None = None,
) -> tuple[Region, ...]:
    """The regions: the boundaries of the free floor and of the visible polygons, noded with
    snap-rounding on `grid` (robust) in coordinates local to the free floor (its centroid,
    rounded) and polygonised into faces; each face is labelled by the cameras whose polygon holds
    an inner point of it, and the faces of one label are merged and split into connected parts.

    Checked: the regions' areas sum to the free floor's, and those holding camera i to its
    visible polygon's (a face wrongly merged across a polygon's edge breaks that); otherwise the
    arrangement is redone on a 100 and then 10^4 times coarser grid."""
    size = math.hypot(*(np.subtract(free.bounds[2:], free.bounds[:2])))
    step = 10.0 ** math.floor(math.log10(size))  # a round offset keeps decimal vertices on the grid
    center = np.round(np.asarray(free.centroid.coords[0]) / step) * step
    geoms = _translate(np.array([free, *visible], dtype=object), -center)
    want = np.append(shapely.area(geoms[1:]), free.area)
    edges = _interior_edges(geoms[1:], geoms[0], 4 * grid)
    if max_crossings is not None and _count_crossings(edges, max_crossings) > max_crossings:
        raise InputError(
            f"regions of {len(visible)} cameras: their visible polygons' edges cross more than "
            f"{max_crossings:,} times (the limit: about a minute of overlay; the static occluders "
            "multiply the shadow edges); choose fewer cameras (--cameras), or "
            "build_visibility(..., max_region_crossings=None)"
        )
    for g in (grid, 1e2 * grid, 1e4 * grid):
        if g != grid:
            edges = _interior_edges(geoms[1:], geoms[0], 4 * g)
        pieces = _label_faces(geoms, edges, g, SLIVER * free.area)
        got = np.zeros(len(visible) + 1)
        for cams, poly in pieces:
            got[[*cams, -1]] += poly.area
        tol = 1e-9 * free.area + 8 * g * np.append(shapely.length(geoms[1:]), free.length)
        if (np.abs(got - want) <= tol).all():
            break
    else:
        raise OccplanError(
            f"visibility regions: the arrangement's areas ({got.tolist()}) are not the visible "
            f"polygons' and the free floor's ({want.tolist()}) on any grid (please report the room)"
        )
    pieces.sort(key=lambda sp: (len(sp[0]), sp[0], -sp[1].area))
    polys = _translate(np.array([p for _, p in pieces], dtype=object), center)
    return tuple(Region(k, s, p) for k, ((s, _), p) in enumerate(zip(pieces, polys, strict=True)))


def _label_faces(
    geoms: np.ndarray, edges: np.ndarray, grid: float, tiny: float
) -> list[tuple[tuple[int, ...], shapely.Geometry]]:
    """(camera set, polygon) of every connected region; geoms = [free floor, *visible], edges
    the visible polygons' edges off the walls (`_interior_edges`)."""
    free, visible = geoms[0], geoms[1:]
    lines = np.append(edges, shapely.boundary(free))
    noded = shapely.get_parts(shapely.union_all(lines, grid_size=grid))
    faces = shapely.get_parts(shapely.polygonize(noded))
    faces = faces[shapely.area(faces) > tiny]
    inner = shapely.get_coordinates(shapely.point_on_surface(faces))
    on_floor = shapely.contains_xy(free, *inner.T)
    faces, inner = faces[on_floor], inner[on_floor]
    labels = np.zeros((len(faces), len(visible)), dtype=bool)
    for i, v in enumerate(visible):
        if not v.is_empty:
            shapely.prepare(v)
            labels[:, i] = shapely.contains_xy(v, *inner.T)
    codes = np.packbits(labels, axis=1)
    order = np.lexsort(codes.T[::-1]) if codes.shape[1] else np.arange(len(faces))
    codes, faces, labels = codes[order], faces[order], labels[order]
    new = np.ones(len(faces), dtype=bool)
    new[1:] = (codes[1:] != codes[:-1]).any(axis=1)
    starts = np.flatnonzero(new)
    out = []
    for s, e in zip(starts, np.append(starts[1:], len(faces)), strict=True):
        key = tuple(np.flatnonzero(labels[s]).tolist())
        if e - s == 1:
            parts = [faces[s]]
        else:
            try:  # faces of a polygonisation share exact edges: a coverage
                merged = shapely.coverage_union_all(faces[s:e])
            except shapely.errors.GEOSException:
                merged = shapely.union_all(faces[s:e], grid_size=grid)
            parts = shapely.get_parts(merged)
        out += [(key, p) for p in parts if shapely.get_type_id(p) == 3 and p.area > tiny]
    return out


def _interior_edges(visible: np.ndarray, free: shapely.Geometry, tol: float) -> np.ndarray:
    """The edges of the visible polygons as segments, less those on the free floor's boundary
    (within `tol`: the walls every camera's polygon runs along would otherwise be noded once per
    camera); the ends of the others that lie on a wall are put exactly on it, so that the noding
    joins them to the wall."""
    rings = shapely.get_rings(shapely.get_parts(visible))
    xy, ring = shapely.get_coordinates(rings, return_index=True)
    same = ring[1:] == ring[:-1]
    a, b = xy[:-1][same], xy[1:][same]
    wxy, wring = shapely.get_coordinates(
        shapely.get_rings(shapely.get_parts(free)), return_index=True
    )
    same = wring[1:] == wring[:-1]
    wa, wb = wxy[:-1][same], wxy[1:][same]
    tree = shapely.STRtree(shapely.linestrings(np.stack([wa, wb], axis=1)))

    def on_wall(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # (which, nearest wall edge)
        i, w = tree.query_nearest(shapely.points(p), max_distance=tol, all_matches=False)
        return i, w

    wall = np.ones(len(a), dtype=bool)
    for p in (a, b, (a + b) / 2):
        near = np.zeros(len(a), dtype=bool)
        near[on_wall(p)[0]] = True
        wall &= near
    a, b = a[~wall].copy(), b[~wall].copy()
    for p in (a, b):
        i, w = on_wall(p)
        d = wb[w] - wa[w]
        t = np.clip(((p[i] - wa[w]) * d).sum(1) / np.maximum((d * d).sum(1), 1e-300), 0.0, 1.0)
        p[i] = wa[w] + t[:, None] * d
    return shapely.linestrings(np.stack([a, b], axis=1))


def _count_crossings(edges: np.ndarray, stop: int | None, block: int = 4096) -> int:
    """How many pairs of `edges` (segments) meet, counted until past `stop` (None: all)."""
    tree = shapely.STRtree(edges)
    total = 0
    for k in range(0, len(edges), block):
        i, j = tree.query(edges[k : k + block], predicate="intersects")
        total += int(np.count_nonzero(j > i + k))  # each pair once, not an edge with itself
        if stop is not None and total > stop:
            break
    return total
