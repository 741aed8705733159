"""Choosing cameras among a room's mounts: a camera-set id, a count N, or a list of mount ids."""

from __future__ import annotations

import difflib
import math

import numpy as np
from shapely.geometry import Point

from occplan.errors import ParameterError
from occplan.model.room_schema import Mount, Room


def select_mounts(room: Room, spec: str | int | None) -> tuple[Mount, ...]:
    """Resolve the `cameras` choice: a camera-set id, a count N, or a comma list of mount ids.

    A count N picks the room's camera set of that size when one exists (the first such set in file
    order), otherwise N mounts spread evenly along the outline (by arc length of their projection).
    `None` means all mounts.
    """
    if spec is None or (isinstance(spec, str) and spec.strip() in ("", "all")):
        return room.mounts
    if isinstance(spec, str) and spec in room.camera_sets:
        return tuple(room.mount(m) for m in room.camera_sets[spec])
    if isinstance(spec, int) or (isinstance(spec, str) and spec.strip().isdigit()):
        n = int(spec)
        if not 1 <= n <= len(room.mounts):
            raise ParameterError(
                "cameras", f"{n} cameras asked for, the room has {len(room.mounts)} mounts"
            )
        for set_ids in room.camera_sets.values():
            if len(set_ids) == n:
                return tuple(room.mount(m) for m in set_ids)
        return evenly_spaced_mounts(room, n)
    ids = [s.strip() for s in str(spec).split(",") if s.strip()]
    out = []
    for mid in ids:
        if mid not in room.mount_ids:
            known = sorted(room.mount_ids) + sorted(room.camera_sets)
            close = difflib.get_close_matches(mid, known, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise ParameterError(
                "cameras", f"{mid!r} is neither a camera set nor a mount of {room.source}{hint}"
            )
        out.append(room.mount(mid))
    if len(set(ids)) != len(ids):
        raise ParameterError("cameras", "a mount is listed twice")
    return tuple(out)


def evenly_spaced_mounts(room: Room, n: int) -> tuple[Mount, ...]:
    """N mounts spread evenly along the outline: order mounts by the arc length of their projection on
    the outline and take every (len/N)-th, starting at the first; returned in the room's mount order."""
    ring = room.outline.exterior
    s = np.array([ring.project(Point(m.position)) for m in room.mounts])
    order = np.argsort(s, kind="stable")
    k = len(order)
    picks = sorted(int(order[int(math.floor(i * k / n))]) for i in range(n))
    return tuple(room.mounts[i] for i in picks)  # in the room's mount order
