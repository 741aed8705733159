"""A room's mount options as cameras (issue 14), and the deployment a plan chooses among them.

A mount with options (`models` x aims x `heights` in the file) is one physical site that takes at
most one of them. `option_room` makes each option a camera of its own, id ``<mount>/<label>`` (e.g.
``w1/wide/h3``), with `Mount.site` naming the physical mount; `deployment_room` turns the chosen
cameras back into a room whose mounts are exactly those cameras, one per site, which every command
accepts.
"""

from __future__ import annotations

from dataclasses import replace

from occplan.errors import ParameterError
from occplan.model.room_document import room_toml
from occplan.model.room_schema import Mount, Room

__all__ = ["deployment_room", "deployment_toml", "option_id", "option_room", "sites"]

#: The camera set of a deployment room: all its cameras.
DEPLOYMENT_SET = "recommended"


def option_id(mount: Mount, label: str) -> str:
    """The camera id of one option of a mount: ``<mount>/<label>``."""
    return f"{mount.id}/{label}"


def has_options(room: Room) -> bool:
    return any(m.options for m in room.mounts)


def option_room(room: Room) -> Room:
    """The room with each mount that has options replaced by one mount per option (id
    ``<mount>/<label>``, `site` = the mount's id, no options of its own); each camera set maps each
    mount to its first option (what every command but the planner uses). Requirements, zones and
    the catalogue are kept. A room without options is returned unchanged (the same object)."""
    if not has_options(room):
        return room
    mounts: list[Mount] = []
    first: dict[str, str] = {}
    for m in room.mounts:
        if not m.options:
            mounts.append(m)
            continue
        first[m.id] = option_id(m, m.options[0].label)
        mounts.extend(
            Mount(option_id(m, o.label), m.position, o.heading, o.model, (), m.id)
            for o in m.options
        )
    sets = {k: tuple(first.get(i, i) for i in ids) for k, ids in room.camera_sets.items()}
    return replace(room, mounts=tuple(mounts), camera_sets=sets)


def sites(room: Room) -> dict[str, tuple[str, ...]]:
    """Physical mount id -> the camera ids of `option_room(room)` that hang there (one for a
    mount without options), in the room's order."""
    out: dict[str, list[str]] = {}
    for m in option_room(room).mounts:
        out.setdefault(m.site_id, []).append(m.id)
    return {k: tuple(v) for k, v in out.items()}


def deployment_room(room: Room, camera_ids: tuple[str, ...] | list[str]) -> Room:
    """The room whose mounts are exactly `camera_ids` (option ids or plain mount ids of `room`),
    each renamed to its site's id with its chosen model, heading and height, options cleared, and
    one camera set, "recommended", of all of them. ParameterError if an id is unknown or two
    cameras share a site. Catalogue, requirements and zones are kept."""
    pool = {m.id: m for m in option_room(room).mounts}
    chosen: dict[str, Mount] = {}
    for cid in camera_ids:
        if cid not in pool:
            raise ParameterError(
                "cameras", f"{cid!r} is neither a mount nor a mount option of {room.source}"
            )
        m = pool[cid]
        if m.site_id in chosen:
            raise ParameterError(
                "cameras",
                f"{chosen[m.site_id].id!r} and {cid!r} are options of the same mount"
                f" {m.site_id!r}; a deployment takes at most one option per mount",
            )
        chosen[m.site_id] = m
    if not chosen:
        raise ParameterError("cameras", "a deployment needs at least one camera")
    order = list(sites(room))
    mounts = tuple(
        Mount(site, m.position, m.heading, m.model)
        for site, m in sorted(chosen.items(), key=lambda kv: order.index(kv[0]))
    )
    return replace(
        room,
        mounts=mounts,
        camera_sets={DEPLOYMENT_SET: tuple(m.id for m in mounts)},
    )


def deployment_toml(room: Room) -> str:
    """The TOML text of a deployment room (`deployment_room`): loads back with `load_room` as the
    same room, whose camera set 'all' re-simulates it with `track`."""
    header = (
        f"The deployment chosen for {room.name!r}: its mounts are exactly the cameras to install,\n"
        "each with its model, heading and height (occplan-room/1; docs/room-format.md)."
    )
    return room_toml(room.to_dict(), header=header)
