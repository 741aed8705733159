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

from occplan.model.camera import Cameras

__all__ = [
    "below_span",
    "depression_angle",
    "in_vertical_fov",
    "people_block_from",
    "people_block_span",
]


def below_span(
    heights: np.ndarray, top: float | np.ndarray, visible_height: float
) -> tuple[np.ndarray, np.ndarray]:
    """The fractions t in [t_lo, t_hi] of the sight line from camera height `heights` (N,) down (or
    up) to `visible_height` where it is lower than `top` (a scalar or broadcastable array; +inf for
    a wall or a person of unbounded height). Empty when t_lo >= t_hi (the line passes over the top).

    z(t) < top holds on an interval that touches t = 0 (camera below the top), t = 1 (visible point
    below the top), both, or neither; the boundary point itself (z = top, grazing the top face) does
    not count as below, and an open-ended interval is returned closed, which the strict distance
    tests of the callers make equivalent."""
    H = np.asarray(heights, dtype=float)
    top = np.asarray(top, dtype=float)
    vh = float(visible_height)
    cam_below = H < top
    pt_below = vh < top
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


def in_vertical_fov(cameras: Cameras, points: np.ndarray, visible_height: float) -> np.ndarray:
    """(L, N) bool: the depression angle of P lies within tilt +- vfov/2 (all True in a 2-D room)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if not cameras.has_height:
        return np.ones((len(pts), len(cameras)), dtype=bool)
    a = depression_angle(cameras, pts, visible_height)
    return np.abs(a - cameras.tilts) <= cameras.half_vfov
