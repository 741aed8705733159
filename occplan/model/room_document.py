"""The room document of an imported plan (candidate mounts along the walls, the documented
camera, crowd and cost defaults) and its TOML text (tomllib only reads).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from occplan.errors import InputError, ParameterError, RoomError
from occplan.model.costs import default_prior_modes
from occplan.model.floor_plan import (
    MAX_MOUNTS,
    METRES_PER_UNIT,
    FloorPlan,
    ImportOptions,
    area,
    check_height_options,
    in_units,
    polygons,
    room_length,
)
from occplan.model.room_loader import room_from_dict
from occplan.model.room_schema import FORMAT

# Defaults of an imported room (docs/import.md, "Defaults"). In physical units: the camera and
# people model of the project's facility rooms (docs/room-format.md, "The facility rooms"), per
# second for speeds and per time step for motion noise, as the format counts them, and one person per 10 m² of free floor. In abstract units
# ("unit"): the paper's simulation (section 5), with its crowd density (40 people in 100 x 100).
_SITE = {
    "image_width_px": 1920.0,
    "sigma_pos_m": 0.05,
    "sigma_theta": 0.005,
    "diameter_m": 0.5,
    "time_step_s": 0.25,
    "speed_m": 1.2,  # per second (walking); the room file states speeds per second
    "motion_noise_m": 0.1,  # per step: a third of the speed, as in the paper
    "area_per_person_m2": 10.0,
}
_PAPER = {
    "image_width_px": 640.0,
    "sigma_pos": 1.0,
    "sigma_theta": 0.01,
    "diameter": 3.33,
    "time_step_s": 1.0,
    "speed": 1.0,
    "motion_noise": 0.33,
    "area_per_person": 100.0**2 / 40,
}
_CORNER_TURN_DEG = 30.0
# With a camera height (docs/import.md, "Heights"): people 1.75 m tall, as in the facility rooms;
# in abstract units 3.5 diameters (the same 1.75 m / 0.5 m ratio). The target's visible point is
# the room format's default, 2/3 of its height.
_PERSON_HEIGHT_M = 1.75
_PERSON_HEIGHT_DIAMETERS = 3.5
_VISIBLE_SHARE = 2.0 / 3.0


def prior_mode_costs(floor_area: float) -> list[dict[str, Any]]:
    """The default prior modes and costs, the sensors' σ_v scaled to the room (`default_prior_modes`)."""
    return [p.to_dict() for p in default_prior_modes(floor_area)]


def candidate_mounts(
    floor: Polygon, free_floor: BaseGeometry, spacing: float | None
) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """(position, aim_at) of candidate mounts: every `spacing` along the outline (the spacing
    shrunk so the ring divides evenly) or, without a spacing, at its corners (turns of 30° or
    more); each moved slightly inside the floor and aimed at the free floor's centroid. Mounts
    that land inside an occluder are left out."""
    ring = floor.exterior
    if spacing is not None:
        n = max(1, math.ceil(ring.length / spacing - 1e-9))
        pts = shapely.line_interpolate_point(ring, np.arange(n) * (ring.length / n))
    else:
        xy = np.asarray(ring.coords)[:-1]
        prev = xy - np.roll(xy, 1, axis=0)
        nxt = np.roll(xy, -1, axis=0) - xy
        turn = np.degrees(
            np.abs(
                np.arctan2(
                    prev[:, 0] * nxt[:, 1] - prev[:, 1] * nxt[:, 0], (prev * nxt).sum(axis=1)
                )
            )
        )
        corners = xy[turn >= _CORNER_TURN_DEG]
        if len(corners) < 3:  # a round or smooth outline: fall back to 8 evenly spaced mounts
            return candidate_mounts(floor, free_floor, ring.length / 8)
        pts = shapely.points(corners)
    inset = 1e-3 * math.sqrt(floor.area)
    inner = polygons(floor.buffer(-inset, join_style="mitre"))
    if inner:
        inner_ring = max(inner, key=area).exterior
        moved = shapely.line_interpolate_point(
            inner_ring, shapely.line_locate_point(inner_ring, pts)
        )
    else:
        moved = pts
    blocked = shapely.difference(floor, free_floor)
    centroid = free_floor.centroid
    aim = (float(centroid.x), float(centroid.y))
    out = []
    for p in moved:
        if not blocked.is_empty and shapely.contains(blocked, p):
            continue
        pos = (float(p.x), float(p.y))
        if math.hypot(pos[0] - aim[0], pos[1] - aim[1]) <= inset:
            continue
        out.append((pos, aim))
    return out


def check_mount_count(plan: FloorPlan, spacing: float | None) -> None:
    """Refuse a spacing that puts more than MAX_MOUNTS candidate mounts along the outline (a
    spacing read in the wrong units: 3 taken as 3 mm), before any mount is made."""
    length = plan.floor.exterior.length
    if spacing is not None:
        n = math.ceil(length / spacing - 1e-9)
    else:
        n = len(plan.floor.exterior.coords) - 1  # at most one mount per corner
    if n <= MAX_MOUNTS:
        return
    u = plan.units
    least = length / MAX_MOUNTS
    shown = f"{spacing:.4g} {u}" if spacing is not None else "none (a mount at each corner)"
    raise ParameterError(
        "mount_spacing",
        f"spacing {shown} gives {n} candidate mounts along the {length:.6g} {u} outline, more "
        f"than a planner can use ({MAX_MOUNTS}); give a spacing of at least {least:.3g} {u}"
        + (", e.g. 3m" if u in METRES_PER_UNIT else ""),
    )


def room_document(plan: FloorPlan, options: ImportOptions | None = None) -> dict[str, Any]:
    """The occplan-room/1 document of a cleaned plan: mounts m1, m2, ... along the walls, the
    camera model with the options' field of view, crowd and target from the defaults in docs/import.md. Validated
    with `room_from_dict`."""
    opts = options or ImportOptions()
    check_height_options(opts)
    if not 0 < opts.fov_deg < 180:
        raise ParameterError("fov_deg", f"must be in (0, 180) degrees, got {opts.fov_deg:g}")
    spacing = room_length(opts.mount_spacing, "mount_spacing", plan.units)
    if spacing is not None and not (spacing > 0 and math.isfinite(spacing)):
        raise ParameterError(
            "mount_spacing", f"must be a positive number, got {opts.mount_spacing!r}"
        )
    check_mount_count(plan, spacing)
    free = plan.free_floor
    mounts = candidate_mounts(plan.floor, free, spacing)
    if not mounts:
        raise InputError(f"{plan.source}: no candidate mount outside the occluders along the walls")
    metres = METRES_PER_UNIT.get(plan.units)
    if metres is None:  # abstract units: the paper's simulation values (section 5)
        d = dict(_PAPER)
    else:  # physical units: the facility rooms' model, converted to the room's units
        d = {
            "image_width_px": _SITE["image_width_px"],
            "sigma_pos": _SITE["sigma_pos_m"] / metres,
            "sigma_theta": _SITE["sigma_theta"],
            "diameter": _SITE["diameter_m"] / metres,
            "time_step_s": _SITE["time_step_s"],
            "speed": _SITE["speed_m"] / metres,
            "motion_noise": _SITE["motion_noise_m"] / metres,
            "area_per_person": _SITE["area_per_person_m2"] / metres**2,
        }
    count = max(1, round(free.area / d["area_per_person"]))
    stem = Path(plan.source).name
    doc: dict[str, Any] = {
        "format": FORMAT,
        "name": opts.name or f"Imported from {stem}",
        "units": plan.units,
        "time_step_s": d["time_step_s"],
        "floor": {"outline": _ring(plan.floor)},
        "static_occluders": [{"name": n, "polygon": _ring(g)} for n, g in plan.occluders],
        "camera_model": {
            "fov_deg": float(opts.fov_deg),
            "image_width_px": d["image_width_px"],
            "sigma_pos": d["sigma_pos"],
            "sigma_theta": d["sigma_theta"],
            "sigma_read_px": 2.0,
            "max_range": 0.0,
            "cost": 1.0,
        },
        "mounts": [
            {"id": f"m{i + 1}", "position": list(pos), "aim_at": list(aim)}
            for i, (pos, aim) in enumerate(mounts)
        ],
        "crowd": {
            "count": int(count),
            "diameter": d["diameter"],
            "speed": d["speed"],
            "motion_noise": d["motion_noise"],
        },
        "target": {"speed": d["speed"], "motion_noise": d["motion_noise"]},
        "costs": {
            "currency": "unit",
            "prior_modes": prior_mode_costs(plan.floor.area),
        },
    }
    if opts.camera_height is not None:
        _add_heights(doc, plan, opts.camera_height, mounts)
    if not doc["static_occluders"]:
        del doc["static_occluders"]
    frame = drawing_table(plan)
    if frame is not None:
        doc["drawing"] = frame
    try:
        room_from_dict(doc, source=plan.source)
    except RoomError as exc:
        raise InputError(
            f"{plan.source}: the imported geometry is not a valid room ({exc.field}: {exc.reason})"
        ) from None
    return doc


def drawing_table(plan: FloorPlan) -> dict[str, Any] | None:
    """The `[drawing]` table: where the room sits in the drawing (room = (drawing - origin) x
    scale, issue 15). A DXF or GeoJSON plan keeps the file's coordinates and units: origin (0, 0),
    scale 1, the file's units (as the `units` option states them, when given). None for a mesh
    (its plan is a cross-section, not a drawing to lie over) and for a DXF converted to metres
    from a unit occplan has no name for (the room is then in metres, and so are the exports)."""
    if plan.kind not in ("dxf", "geojson") or plan.scale != 1.0:
        return None
    return {"units": plan.units, "origin": [0.0, 0.0], "scale": 1.0}


def _add_heights(
    doc: dict[str, Any],
    plan: FloorPlan,
    camera_height_m: float,
    mounts: list[tuple[tuple[float, float], tuple[float, float]]],
) -> None:
    """A 2.5-D room: the cameras' height and tilt, each occluder's height (walls have none), the
    people's and the target's height. The tilt points the optical axis at the target's visible
    point (2/3 of a person's height) at the median distance from a mount to its aim point (the
    free floor's centroid), so the vertical field of view is centred on the middle of the room."""
    height = in_units(camera_height_m, plan.units)
    if plan.units in METRES_PER_UNIT:
        person = _PERSON_HEIGHT_M / METRES_PER_UNIT[plan.units]
    else:
        person = _PERSON_HEIGHT_DIAMETERS * doc["crowd"]["diameter"]
    dist = float(np.median([math.dist(pos, aim) for pos, aim in mounts]))
    tilt = math.degrees(math.atan2(height - _VISIBLE_SHARE * person, dist))
    doc["camera_model"]["height"] = height
    doc["camera_model"]["tilt_deg"] = round(tilt, 1)
    for i, occ in enumerate(doc["static_occluders"]):
        top = plan.height_of(i)
        if math.isfinite(top):
            occ["height"] = float(top)
    doc["crowd"]["height"] = person
    doc["target"]["height"] = person


def _ring(poly: Polygon) -> list[list[float]]:
    return [[float(x), float(y)] for x, y in list(poly.exterior.coords)[:-1]]


# ---------------------------------------------------------------------------------------------
# TOML writing (the flat occplan-room/1 structure; tomllib only reads)
# ---------------------------------------------------------------------------------------------

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE_KEY.match(k) else json.dumps(k, ensure_ascii=False)


def _value(v: Any, indent: str = "") -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"cannot write {v!r} to a room file")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, list | tuple):
        items = [_value(x, indent + "  ") for x in v]
        if len(v) > 4 and all(isinstance(x, list | tuple | dict) for x in v):
            inner = indent + "  "
            return "[\n" + "".join(f"{inner}{s},\n" for s in items) + indent + "]"
        return "[" + ", ".join(items) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def room_toml(doc: dict[str, Any], header: str = "") -> str:
    """TOML text of a room document: scalars, then tables, then arrays of tables."""
    out = [f"# {line}".rstrip() for line in header.splitlines()] if header else []

    def is_tables(v: Any) -> bool:
        return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)

    out += [
        f"{_key(k)} = {_value(v)}"
        for k, v in doc.items()
        if not isinstance(v, dict) and not is_tables(v) and v != []
    ]
    for k, v in doc.items():
        if isinstance(v, dict):
            out += ["", f"[{_key(k)}]"] + [f"{_key(a)} = {_value(b)}" for a, b in v.items()]
        elif is_tables(v):
            for item in v:
                out += ["", f"[[{_key(k)}]]"] + [
                    f"{_key(a)} = {_value(b)}" for a, b in item.items()
                ]
    return "\n".join(out) + "\n"


def write_room(doc: dict[str, Any], path: str | Path, header: str = "") -> None:
    """Write a room document as TOML."""
    p = Path(path)
    try:
        p.write_text(room_toml(doc, header), encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{path}: cannot write the room file ({exc.strerror or exc})") from None
