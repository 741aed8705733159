"""A 3-D line-of-sight oracle for the tests (issue 13), written apart from the package's geometry:
the segment from the camera (c, H) to P = (x, visible_height) against the floor's walls, the static
occluders as prisms and the people as cylinders, from the room's own fields (mount heading and
FOV, camera model), shapely predicates and the roots of the cylinder's quadratic.

A 2-D room is the flat special case: camera and P at height 0, walls and people unbounded.
"""

from __future__ import annotations

import math

import numpy as np
import shapely

from occplan.model.room import Mount, Room


def _height(m: Mount) -> float:
    return 0.0 if m.model.height is None else m.model.height


def in_fov_3d(room: Room, mounts: list[Mount], points: np.ndarray) -> np.ndarray:
    """(L, N): inside the horizontal wedge, within range, and (with heights) the depression angle
    of P within tilt +- vfov / 2, computed from angles."""
    pts = np.asarray(points, float).reshape(-1, 2)
    out = np.zeros((len(pts), len(mounts)), dtype=bool)
    vh = room.visible_height
    for i, m in enumerate(mounts):
        d = pts - np.asarray(m.position)
        dist = np.hypot(*d.T)
        bearing = np.arctan2(d[:, 1], d[:, 0]) - m.heading
        off = np.abs((bearing + math.pi) % (2 * math.pi) - math.pi)
        ok = (off <= math.radians(m.model.fov_deg) / 2) & (dist > 0)
        if m.model.max_range > 0:
            ok &= dist <= m.model.max_range
        if m.model.height is not None:
            f = m.model.image_width_px / 2 / math.tan(math.radians(m.model.fov_deg) / 2)
            ih = m.model.image_height_px or m.model.image_width_px * 9 / 16
            half_v = math.atan(ih / 2 / f)
            dep = np.arctan2(m.model.height - vh, dist)
            ok &= np.abs(dep - math.radians(m.model.tilt_deg)) <= half_v
        out[:, i] = ok
    return out


def _z_below(H: float, vh: float, top: float) -> tuple[float, float] | None:
    """The t in [0, 1] where H + t (vh - H) <= top (level with the top counts: a camera at head
    height is the paper's flat case), as (lo, hi), or None."""
    if math.isinf(top):
        return (0.0, 1.0)
    if H == vh:
        return (0.0, 1.0) if H <= top else None
    t = (top - H) / (vh - H)  # where the line is at the top
    lo, hi = (0.0, t) if vh > H else (t, 1.0)
    lo, hi = max(lo, 0.0), min(hi, 1.0)
    return (lo, hi) if lo < hi else None


def static_clear_3d(room: Room, mounts: list[Mount], points: np.ndarray) -> np.ndarray:
    """(L, N): the segment stays inside the walls (floor outline and occluders without a top) and
    does not pass through the inside of any prism of an occluder with a top; a point on an
    occluder's footprint is off the free floor and never seen."""
    pts = np.asarray(points, float).reshape(-1, 2)
    walls = [o.polygon for o in room.static_occluders if o.height is None]
    floor = room.outline.difference(shapely.union_all(walls)) if walls else room.outline
    shapely.prepare(floor)
    prisms = [(o.polygon, o.height) for o in room.static_occluders if o.height is not None]
    vh = room.visible_height
    out = np.zeros((len(pts), len(mounts)), dtype=bool)
    for i, m in enumerate(mounts):
        c = np.asarray(m.position, float)
        segs = shapely.linestrings(np.stack([np.broadcast_to(c, pts.shape), pts], axis=1))
        ok = shapely.covers(floor, segs)
        H = _height(m)
        for poly, top in prisms:
            ok &= ~shapely.contains_xy(poly, *pts.T)  # nobody stands on a counter
            span = _z_below(H, vh, top)
            if span is None:
                continue
            lo, hi = span
            a, b = c + lo * (pts - c), c + hi * (pts - c)
            part = shapely.linestrings(np.stack([a, b], axis=1))
            through = shapely.relate_pattern(part, poly, "T********")  # interiors meet
            ok &= ~through
        out[:, i] = ok
    return out


def people_block_3d(
    room: Room, mounts: list[Mount], points: np.ndarray, people: np.ndarray
) -> np.ndarray:
    """(L, N): the segment passes through the inside of some person's cylinder (people: (L, M, 2)
    centres, diameter room.crowd.diameter, from the floor to room.crowd_height): the roots of
    |c + t (x - c) - m|^2 = r^2 give the plan interval inside the circle, intersected with the
    interval where the line is lower than the people."""
    pts = np.asarray(points, float).reshape(-1, 2)
    r = room.crowd.diameter / 2
    vh, top = room.visible_height, room.crowd_height
    out = np.zeros((len(pts), len(mounts)), dtype=bool)
    for i, m in enumerate(mounts):
        span = _z_below(_height(m), vh, top)
        if span is None:
            continue
        c = np.asarray(m.position, float)
        v = pts - c  # (L, 2)
        w = c - people  # (L, M, 2)
        a = (v * v).sum(-1)[:, None]
        b = 2 * (w * v[:, None, :]).sum(-1)
        cc = (w * w).sum(-1) - r * r
        disc = b * b - 4 * a * cc
        with np.errstate(invalid="ignore", divide="ignore"):
            sq = np.sqrt(disc)
            t1, t2 = (-b - sq) / (2 * a), (-b + sq) / (2 * a)
        hit = (disc > 0) & (np.maximum(t1, span[0]) < np.minimum(t2, span[1]))
        out[:, i] = hit.any(axis=1)
    return out
