"""Visible polygons (paper 4.3): what one camera sees of the free floor, through static occluders,
walls (non-convex floors included), its field of view and range; see `occplan.model.visibility`.

Every overlay is GEOS's snap-rounding overlay (`grid_size`) in coordinates local to the camera.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Polygon

from occplan.model.camera import Cameras


def translate(geom: Any, offset: np.ndarray) -> Any:
    """`geom` (a geometry or an array of them) moved by `offset`."""
    return shapely.transform(geom, lambda xy: xy + offset)


def polygonal(geom: shapely.Geometry) -> shapely.Geometry:
    """The polygons of an overlay result (lines and points where inputs touch have no area)."""
    if shapely.get_type_id(geom) in (3, 6):  # Polygon, MultiPolygon
        return geom
    parts = shapely.get_parts(shapely.get_parts(geom))
    parts = parts[shapely.get_type_id(parts) == 3]
    if not len(parts):
        return Polygon()
    return parts[0] if len(parts) == 1 else shapely.MultiPolygon(list(parts))


def boundary_edges(free: shapely.Geometry) -> tuple[np.ndarray, np.ndarray]:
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


def apex_of(free: shapely.Geometry, cam: Cameras, i: int, nudge: float) -> np.ndarray:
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


def incident_edges(edges: np.ndarray, apex: np.ndarray, tol: float) -> np.ndarray:
    """(E,) bool: boundary edges passing within `tol` of the apex (the camera is on them)."""
    return _segment_distance(edges - np.tile(apex, 2)) <= tol


def _segment_distance(edges: np.ndarray) -> np.ndarray:
    """(E,) distance from the origin to each segment (ax, ay, bx, by)."""
    a, ab = edges[:, :2], edges[:, 2:] - edges[:, :2]
    t = np.clip(-(a * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-300), 0.0, 1.0)
    return np.hypot(*(a + t[:, None] * ab).T)


def may_shadow(edges: np.ndarray, psi: float, half_fov: float, max_range: float) -> np.ndarray:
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


def free_cone(incident: np.ndarray, apex: np.ndarray, far: float) -> shapely.Geometry:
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


def cast_shadows(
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


def part_at(geom: shapely.Geometry, apex: np.ndarray, tol: float) -> shapely.Geometry:
    """The polygons of `geom` touching the apex (drops numerical crumbs): one polygon, or a
    MultiPolygon of lobes meeting at the apex (a camera in a reflex corner looking along both
    walls); empty if none."""
    parts = [p for p in shapely.get_parts(geom) if isinstance(p, Polygon) and not p.is_empty]
    pt = shapely.Point(apex)
    parts = [p for p in parts if p.distance(pt) <= tol]
    if not parts:
        return Polygon()
    return parts[0] if len(parts) == 1 else shapely.MultiPolygon(parts)
