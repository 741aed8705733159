"""The 2.5-D line of sight (issue 13, docs/geometry.md): a camera at plan position c and height H
sees the target at plan position x when the point P = (x, visible_height) is

1. in the horizontal field of view and within range (plan distance), as in the paper;
2. in the vertical field of view: the depression angle atan2(H - visible_height, |x - c|) lies in
   tilt +- vfov/2;
3. not hidden by a static occluder: the 3-D segment (c, H) -> P misses its prism (polygon from the
   floor to its height); in plan view the part of the segment lower than the occluder's top;
4. not hidden by a person: the segment misses their cylinder (diameter D, floor to crowd height);
   in plan view, the paper's test on the part of the segment c + t (x - c), t in [t_lo, t_hi],
   where the line of sight is lower than the people.

The segment's height at fraction t is z(t) = H + t (visible_height - H). The paper's flat model is
H = visible_height = 0 with people and occluders infinitely tall (what a 2-D room's `Cameras` and
`Room.crowd_height` / `Room.visible_height` give): the span is [0, 1] and nothing changes.
"""

from __future__ import annotations

import numpy as np
import shapely

from occplan.compiled import njit
from occplan.model.camera import Cameras

__all__ = [
    "below_span",
    "bounded_shadow",
    "depression_angle",
    "in_vertical_fov",
    "occluder_spans",
    "people_block_from",
    "people_block_span",
    "segment_hits_polygon",
    "vertical_limits",
]


def below_span(
    heights: np.ndarray, top: float | np.ndarray, visible_height: float
) -> tuple[np.ndarray, np.ndarray]:
    """The fractions t in [t_lo, t_hi] of the sight line from camera height `heights` (N,) down (or
    up) to `visible_height` where it is lower than `top` (a scalar or broadcastable array; +inf for
    a wall or a person of unbounded height). Empty when t_lo >= t_hi (the line passes over the top).

    z(t) <= top holds on an interval that touches t = 0 (camera not above the top), t = 1 (visible
    point not above it), both, or neither. Level with the top counts as below, so that a camera at
    the people's height is the paper's case (the whole segment); a span reaching the top only at
    its end point (visible_height = top under a higher camera) is empty."""
    H = np.asarray(heights, dtype=float)
    top = np.asarray(top, dtype=float)
    vh = float(visible_height)
    cam_below = H <= top
    pt_below = vh <= top
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = (H - top) / (H - vh)  # where z(t) = top, when it crosses
    t_lo = np.where(cam_below, 0.0, np.where(pt_below, cross, 1.0))
    t_hi = np.where(pt_below, 1.0, np.where(cam_below, cross, 0.0))
    return np.clip(t_lo, 0.0, 1.0), np.clip(t_hi, 0.0, 1.0)


def people_block_span(
    cameras: Cameras, crowd_height: float, visible_height: float
) -> tuple[np.ndarray, np.ndarray]:
    """Per camera, [t_lo, t_hi]: the part c + t (x - c) of the plan segment on which a person's
    cylinder can block the line of sight (issue 13 geometry item 4). The shortened A_s(x) of eq. 4
    is the rectangle of width D around that part. (0, 1) in a 2-D room; t_lo >= t_hi: nobody can
    block (the line stays above the people)."""
    return below_span(cameras.heights, crowd_height, visible_height)


def people_block_from(cameras: Cameras, crowd_height: float, visible_height: float) -> np.ndarray:
    """t0 per camera (N,): the fraction of the sight line from which people can block it,
    t0 = (H - h_crowd) / (H - visible_height) for a camera above the people, 0 for a camera no
    higher than them, 1 (nobody blocks) when visible_height >= h_crowd; 0 in a 2-D room.

    The blocked part is [t0, 1] except when the camera is below the people and the visible point
    above them (then it is [0, t_hi] of `people_block_span`, and t0 = 0)."""
    return people_block_span(cameras, crowd_height, visible_height)[0]


def depression_angle(cameras: Cameras, points: np.ndarray, visible_height: float) -> np.ndarray:
    """atan2(H - visible_height, |x - c|) of (L, 2) points for every camera: (L, N) radians."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    dist = np.hypot(
        pts[:, None, 0] - cameras.positions[None, :, 0],
        pts[:, None, 1] - cameras.positions[None, :, 1],
    )
    return np.arctan2(cameras.heights - float(visible_height), dist)


def vertical_limits(cameras: Cameras, visible_height: float) -> tuple[np.ndarray, np.ndarray]:
    """(near, far) per camera (N,): the plan distances between which the depression angle
    atan2(H - visible_height, dist) lies in tilt +- vfov/2 (item 2). near > 0 is the blind zone
    below a camera looking down; far < inf its far limit; far < near: it sees no floor. (0, inf) in
    a 2-D room."""
    n = len(cameras)
    near, far = np.zeros(n), np.full(n, np.inf)
    if not cameras.has_height:
        return near, far
    dz = cameras.heights - float(visible_height)
    lo = cameras.tilts - cameras.half_vfov  # lowest depression seen
    hi = cameras.tilts + cameras.half_vfov  # highest
    for i in range(n):
        d, a, b = float(dz[i]), float(lo[i]), float(hi[i])
        if d == 0.0:  # the angle is 0 everywhere: all or nothing
            if not a <= 0.0 <= b:
                near[i], far[i] = np.inf, 0.0
        elif d > 0.0:  # angle atan(d / dist) falls from 90 deg to 0 with the distance
            if b <= 0.0:
                near[i], far[i] = np.inf, 0.0
            else:
                near[i] = 0.0 if b >= np.pi / 2 else d / np.tan(b)
                far[i] = np.inf if a <= 0.0 else d / np.tan(a)
        else:  # camera below P: the angle rises from -90 deg to 0
            if a >= 0.0:
                near[i], far[i] = np.inf, 0.0
            else:
                near[i] = 0.0 if a <= -np.pi / 2 else d / np.tan(a)
                far[i] = np.inf if b >= 0.0 else d / np.tan(b)
    return near, far


def in_vertical_fov(cameras: Cameras, points: np.ndarray, visible_height: float) -> np.ndarray:
    """(L, N) bool: the depression angle of P lies within tilt +- vfov/2 (all True in a 2-D room),
    tested as near <= plan distance <= far (`vertical_limits`), as the point query does."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if not cameras.has_height:
        return np.ones((len(pts), len(cameras)), dtype=bool)
    near, far = vertical_limits(cameras, visible_height)
    d2 = (pts[:, None, 0] - cameras.positions[None, :, 0]) ** 2 + (
        pts[:, None, 1] - cameras.positions[None, :, 1]
    ) ** 2
    return (d2 >= near**2) & (d2 <= far**2)


def occluder_spans(
    cameras: Cameras, tops: np.ndarray, visible_height: float
) -> tuple[np.ndarray, np.ndarray]:
    """(N, K) [t_lo, t_hi] of the plan segment c + t (x - c) lower than each finite occluder's
    top (item 3): x is hidden by occluder k when that part of the segment meets its polygon. When
    the line passes over the occluder the span is [1, 1], the point x alone (hidden only if x is
    on the occluder itself, which the free floor excludes)."""
    lo, hi = below_span(
        np.asarray(cameras.heights)[:, None], np.asarray(tops, float)[None, :], visible_height
    )
    empty = lo >= hi
    return np.where(empty, 1.0, lo), np.where(empty, 1.0, hi)


def bounded_shadow(
    apex: np.ndarray, polygon: shapely.Geometry, t_lo: float, t_hi: float, far: float, grid: float
) -> shapely.Geometry:
    """The plan points x hidden by an occluder `polygon` whose span is [t_lo, t_hi]: x = apex +
    s (p - apex) for p in the polygon and s in [1 / t_hi, 1 / t_lo] (s capped so the shadow ends
    `far` from the apex when t_lo = 0). A polygon: the occluder scaled about the apex at both ends
    and every edge's sweep between them."""
    s1 = 1.0 / t_hi
    ring = np.asarray(polygon.exterior.coords)[:-1] - apex
    reach = float(np.hypot(*ring.T).min())
    s2 = far / max(reach, 1e-300) if t_lo <= 0.0 else 1.0 / t_lo
    s2 = max(s2, s1)
    a, b = ring, np.roll(ring, -1, axis=0)
    quads = np.stack([s1 * a, s1 * b, s2 * b, s2 * a], axis=1) + apex
    parts = [shapely.Polygon(s1 * ring + apex), shapely.Polygon(s2 * ring + apex)]
    parts += [shapely.Polygon(q) for q in quads]
    parts = [shapely.make_valid(p) if not p.is_valid else p for p in parts]
    return shapely.union_all(parts, grid_size=grid)


@njit(cache=True, nogil=True)
def segment_hits_polygon(qx, qy, rx, ry, edges, start, stop):  # noqa: PLR0913
    """The plan segment q -> r meets the polygon whose boundary edges (ax, ay, bx, by) are
    edges[start:stop]: an end inside it (even-odd rule) or a proper crossing of an edge."""
    inside_q = False
    inside_r = False
    for k in range(start, stop):
        ax, ay, bx, by = edges[k, 0], edges[k, 1], edges[k, 2], edges[k, 3]
        if (ay > qy) != (by > qy) and qx < ax + (qy - ay) * (bx - ax) / (by - ay):
            inside_q = not inside_q
        if (ay > ry) != (by > ry) and rx < ax + (ry - ay) * (bx - ax) / (by - ay):
            inside_r = not inside_r
        o1 = (rx - qx) * (ay - qy) - (ry - qy) * (ax - qx)
        o2 = (rx - qx) * (by - qy) - (ry - qy) * (bx - qx)
        if (o1 > 0.0 and o2 < 0.0) or (o1 < 0.0 and o2 > 0.0):
            o3 = (bx - ax) * (qy - ay) - (by - ay) * (qx - ax)
            o4 = (bx - ax) * (ry - ay) - (by - ay) * (rx - ax)
            if (o3 > 0.0 and o4 < 0.0) or (o3 < 0.0 and o4 > 0.0):
                return True
    return inside_q or inside_r
