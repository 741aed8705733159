"""Choosing cameras among a room's mounts: a camera-set id, a count N, or a list of mount ids."""

from __future__ import annotations

import difflib
import math

import numpy as np
from shapely.geometry import Point

from occplan.errors import ParameterError
from occplan.model.options import has_options, option_id, option_room
from occplan.model.room_schema import Mount, Room


def select_mounts(room: Room, spec: str | int | None) -> tuple[Mount, ...]:
    """Resolve the `cameras` choice: a camera-set id, a count N, or a comma list of mount ids
    (in a room with mount options, also option ids ``<mount>/<label>``, `option_room`'s cameras;
    a mount's own id is its first option, at most one camera per mount).

    A count N picks the room's camera set of that size when one exists (the first such set in file
    order), otherwise N mounts on the walls spread evenly along the outline (`evenly_spaced_mounts`).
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
    pool = {m.id: m for m in option_room(room).mounts}
    pool.update((m.id, m) for m in room.mounts)  # a mount with options: its first option
    out = []
    for mid in ids:
        if mid not in pool:
            known = sorted(pool) + sorted(room.camera_sets)
            close = difflib.get_close_matches(mid, known, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            forms = "a camera set id, a count, 'all' or a comma list of mount ids"
            if has_options(room):
                forms += " or mount options (MOUNT/OPTION, e.g. " + repr(_an_option(room)) + ")"
            raise ParameterError(
                "cameras",
                f"{mid!r} is neither a camera set nor a mount of {room.source}{hint}; give {forms}",
            )
        out.append(pool[mid])
    if len(set(ids)) != len(ids):
        raise ParameterError("cameras", "a mount is listed twice")
    site_of = [m.site_id for m in out]
    for i, site in enumerate(site_of):
        if site in site_of[:i]:
            j = site_of.index(site)
            raise ParameterError(
                "cameras",
                f"{ids[j]!r} and {ids[i]!r} are on the same mount {site!r}; choose one option"
                " per mount",
            )
    return tuple(out)


def _an_option(room: Room) -> str:
    m = next(m for m in room.mounts if m.options)
    return option_id(m, m.options[0].label)


#: A mount is on the walls when it is within this share of the room's size (√ floor area) of the
#: outline: an imported mount sits 0.1% inside it, an aisle-end or pillar mount metres away.
WALL_TOLERANCE = 0.01


def wall_mounts(room: Room) -> tuple[Mount, ...]:
    """The mounts on the outline (within WALL_TOLERANCE x √area of its exterior ring)."""
    ring = room.outline.exterior
    tol = WALL_TOLERANCE * math.sqrt(room.outline.area)
    return tuple(m for m in room.mounts if ring.distance(Point(m.position)) <= tol)


def evenly_spaced_mounts(room: Room, n: int) -> tuple[Mount, ...]:
    """N wall mounts spread evenly along the outline: order the mounts on the walls (`wall_mounts`)
    by the arc length of their projection on the outline and take every (len/N)-th, starting at the
    first; returned in the room's mount order. When fewer than N mounts are on the walls, all mounts
    are ordered so, an inside one by its nearest point on the outline."""
    walls = wall_mounts(room)
    pool = walls if len(walls) >= n else room.mounts
    ring = room.outline.exterior
    s = np.array([ring.project(Point(m.position)) for m in pool])
    order = np.argsort(s, kind="stable")
    k = len(order)
    picked = {pool[int(order[int(math.floor(i * k / n))])].id for i in range(n)}
    return tuple(m for m in room.mounts if m.id in picked)  # in the room's mount order
