"""The point query of visibility (paper 4.3): each camera's visible polygon in polar form around its
apex, and the numba kernels that ask whether camera i sees a point (see `occplan.model.visibility`).

The bearing is the slope h/d in the camera frame (monotone inside a < 180 deg wedge), so a query
is one division, a binary search and one cross product.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import shapely

from occplan.compiled import njit
from occplan.model.sightline import segment_hits_polygon


class PolarVisibility(NamedTuple):
    """Every camera's visible polygon in polar form (see the module docstring)."""

    origin: np.ndarray  # (N, 2) apex (the camera, nudged into the floor when on the boundary)
    axis: np.ndarray  # (N, 2) cos, sin of the heading
    tan_half_fov: np.ndarray  # (N,)
    range2: np.ndarray  # (N,) squared max range, inf when unlimited
    offsets: np.ndarray  # (N + 1,) int64: camera i's sectors are offsets[i]:offsets[i+1]
    slopes: np.ndarray  # (S,) slope h/d where each sector starts, increasing per camera
    edges: np.ndarray  # (S, 4) boundary edge (ax, ay, bx, by) of each sector, visible side left
    # Mounting height (docs/geometry.md); a 2-D room: near2 0, no finite occluders (K = 0).
    near2: np.ndarray  # (N,) squared plan distance of the vertical FOV's near limit
    cut_lo: np.ndarray  # (N, K) span [cut_lo, cut_hi] of the segment below finite occluder k's top
    cut_hi: np.ndarray  # (N, K)
    occ_offsets: (
        np.ndarray
    )  # (K + 1,) int64: occluder k's edges are occ_offsets[k]:occ_offsets[k+1]
    occ_edges: np.ndarray  # (E, 4) edges of the finite occluders' polygons
    occ_boxes: np.ndarray  # (K, 4) their bounding boxes (minx, miny, maxx, maxy)


@njit(cache=True, nogil=True)
def polar_visible(x, y, i, origin, axis, tan_half_fov, range2, offsets, slopes, edges, near2):  # noqa: PLR0913
    """Camera i sees point (x, y) through walls and full-height occluders, within its FOV wedge,
    range and the vertical FOV's near limit (the polar form alone)."""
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
    d2 = dx * dx + dy * dy
    if d2 > range2[i] or d2 < near2[i]:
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
def under_tops(x, y, i, origin, cut_lo, cut_hi, occ_offsets, occ_edges, occ_boxes):  # noqa: PLR0913
    """An occluder with a top hides (x, y) from camera i: the part [cut_lo, cut_hi] of the plan
    segment below its top meets its polygon (docs/geometry.md)."""
    dx = x - origin[i, 0]
    dy = y - origin[i, 1]
    for k in range(occ_boxes.shape[0]):
        qx = origin[i, 0] + cut_lo[i, k] * dx
        qy = origin[i, 1] + cut_lo[i, k] * dy
        rx = origin[i, 0] + cut_hi[i, k] * dx
        ry = origin[i, 1] + cut_hi[i, k] * dy
        if (
            max(qx, rx) < occ_boxes[k, 0]
            or min(qx, rx) > occ_boxes[k, 2]
            or max(qy, ry) < occ_boxes[k, 1]
            or min(qy, ry) > occ_boxes[k, 3]
        ):
            continue
        if segment_hits_polygon(qx, qy, rx, ry, occ_edges, occ_offsets[k], occ_offsets[k + 1]):
            return True
    return False


@njit(cache=True, nogil=True)
def visible(  # noqa: PLR0913
    x,
    y,
    i,
    origin,
    axis,
    tan_half_fov,
    range2,
    offsets,
    slopes,
    edges,
    near2,
    cut_lo,
    cut_hi,
    occ_offsets,
    occ_edges,
    occ_boxes,
):
    """Camera i sees point (x, y) through static occluders, walls, FOV (horizontal and vertical)
    and range (numba-callable)."""
    if not polar_visible(
        x, y, i, origin, axis, tan_half_fov, range2, offsets, slopes, edges, near2
    ):
        return False
    if occ_boxes.shape[0] == 0:
        return True
    return not under_tops(x, y, i, origin, cut_lo, cut_hi, occ_offsets, occ_edges, occ_boxes)


@njit(cache=True, nogil=True)
def polar_sees(pv, x, y, i):
    """`visible` taking the PolarVisibility tuple itself (numba-callable)."""
    return visible(
        x,
        y,
        i,
        pv.origin,
        pv.axis,
        pv.tan_half_fov,
        pv.range2,
        pv.offsets,
        pv.slopes,
        pv.edges,
        pv.near2,
        pv.cut_lo,
        pv.cut_hi,
        pv.occ_offsets,
        pv.occ_edges,
        pv.occ_boxes,
    )


@njit(cache=True, nogil=True)
def flat_visible(x, y, i, origin, axis, tan_half_fov, range2, offsets, slopes, edges):  # noqa: PLR0913
    """`polar_visible` without the near limit: the 2-D rooms' query (kept apart: the extra test
    makes the compiled loop several times slower)."""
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
def flat_sees_kernel(points, origin, axis, tan_half_fov, range2, offsets, slopes, edges):  # noqa: PLR0913
    """(L, N) bool: `flat_visible` for every point and camera (a room without heights)."""
    n = origin.shape[0]
    out = np.empty((points.shape[0], n), dtype=np.bool_)
    for l in range(points.shape[0]):  # noqa: E741
        x = points[l, 0]
        y = points[l, 1]
        for i in range(n):
            out[l, i] = flat_visible(
                x, y, i, origin, axis, tan_half_fov, range2, offsets, slopes, edges
            )
    return out


@njit(cache=True, nogil=True)
def sees_kernel(  # noqa: PLR0913
    points,
    origin,
    axis,
    tan_half_fov,
    range2,
    offsets,
    slopes,
    edges,
    near2,
    cut_lo,
    cut_hi,
    occ_offsets,
    occ_edges,
    occ_boxes,
):
    """(L, N) bool: `visible` for every point and camera (the PolarVisibility fields spelled out)."""
    n = origin.shape[0]
    tops = occ_boxes.shape[0] > 0
    out = np.empty((points.shape[0], n), dtype=np.bool_)
    for l in range(points.shape[0]):  # noqa: E741
        x = points[l, 0]
        y = points[l, 1]
        for i in range(n):
            ok = polar_visible(
                x, y, i, origin, axis, tan_half_fov, range2, offsets, slopes, edges, near2
            )
            if ok and tops:
                ok = not under_tops(
                    x, y, i, origin, cut_lo, cut_hi, occ_offsets, occ_edges, occ_boxes
                )
            out[l, i] = ok
    return out


def polar_sectors(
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
