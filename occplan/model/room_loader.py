"""Loading and validating a room file (TOML or JSON, format occplan-room/1) into a `Room`.

Every problem raises `RoomError(file, field_path, reason)`, which the CLI prints as one line with
exit code 2. A name that is no file but a bundled room's (`paper-sim`) loads that room.
"""

from __future__ import annotations

import difflib
import json
import math
import tomllib
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

import shapely
from shapely.geometry import Point, Polygon

from occplan.errors import RoomError
from occplan.model.bundled import resolve_room_path
from occplan.model.costs import read_costs
from occplan.model.room_extras import (
    MODEL_KEYS,
    OPTION_KEYS,
    Fit,
    expand_options,
    read_aims,
    read_catalogue,
    read_drawing,
    read_fits,
    read_requirements,
    read_zones,
)
from occplan.model.room_extras import read_model as _read_model
from occplan.model.room_reader import (
    MAX_CROWD,
    TOP_KEYS,
    RoomReader,
    join_path,
    list_hint,
    type_name,
)
from occplan.model.room_schema import (
    FORMAT,
    UNITS,
    CameraModel,
    Crowd,
    Mount,
    Room,
    StaticOccluder,
    TargetMotion,
)

_MODEL_KEYS = MODEL_KEYS
_MOUNT_KEYS = {"id", "position", "aim_at", "heading_deg"} | _MODEL_KEYS | OPTION_KEYS
_OCCLUDER_KEYS = {"name", "polygon", "center", "radius", "height"}
_CROWD_KEYS = {f.name for f in fields(Crowd)}
_TARGET_KEYS = {f.name for f in fields(TargetMotion)}


def load_room(path: str | Path) -> Room:
    """Read a room file (TOML, or JSON by extension or content) and validate it.

    `path` is a file, or the name of a bundled room (`paper-sim`; an existing file of that name
    wins). Anything else missing is an InputError naming it and the bundled names."""
    p = Path(path)
    source = str(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        p = resolve_room_path(path)  # the bundled room of that name, or an InputError
        source = str(p)
        raw = p.read_bytes()
    except IsADirectoryError:
        raise RoomError(source, "", "is a directory, not a room file") from None
    except OSError as exc:
        raise RoomError(source, "", f"cannot read file ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise RoomError(source, "", "not a UTF-8 text file") from None
    is_json = p.suffix.lower() == ".json" or (
        p.suffix.lower() != ".toml" and text.lstrip()[:1] == "{"
    )
    if is_json:
        try:
            data = json.loads(text)  # NaN / Infinity become floats, rejected with their field path
        except json.JSONDecodeError as exc:
            raise RoomError(
                source, "", f"JSON syntax error at line {exc.lineno}, column {exc.colno}: {exc.msg}"
            ) from None
        except RecursionError:
            raise RoomError(source, "", "JSON syntax error: nested too deeply") from None
    else:
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            msg = str(exc)
            if "line" not in msg:  # e.g. '(at end of document)'
                msg = f"{msg} (last line is {text.count(chr(10)) + 1})"
            raise RoomError(source, "", f"TOML syntax error: {msg}") from None
    return room_from_dict(data, source=source)


def room_from_dict(data: Any, source: str = "<dict>") -> Room:
    """Validate a parsed room document and build the `Room`."""
    r = RoomReader(source)
    doc = r.table(data, "(document)")
    r.keys(doc, TOP_KEYS, "")
    fmt = r.required(doc, "format", "")
    if fmt != FORMAT:
        raise r.fail("format", f"unsupported format {fmt!r} (expected {FORMAT!r})")
    name = r.string(r.required(doc, "name", ""), "name")
    units = r.string(doc.get("units", "unit"), "units")
    if units not in UNITS:
        close = difflib.get_close_matches(str(units), UNITS, n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise r.fail("units", f"unknown units {units!r}; use one of {', '.join(UNITS)}{hint}")
    time_step_s = r.number(doc.get("time_step_s", 1.0), "time_step_s", positive=True)

    floor = r.table(r.required(doc, "floor", ""), "floor")
    r.keys(floor, {"outline"}, "floor")
    outline = r.polygon(r.required(floor, "outline", "floor"), "floor.outline")

    occluders = _read_occluders(r, doc.get("static_occluders", []), outline)
    occ_union = shapely.union_all([o.polygon for o in occluders]) if occluders else Polygon()
    if not occ_union.is_empty and shapely.difference(outline, occ_union).area <= 0:
        raise r.fail("static_occluders", "the static occluders cover the whole floor")

    model_raw = r.table(doc.get("camera_model", {}), "camera_model")
    r.keys(model_raw, _MODEL_KEYS | {"name"}, "camera_model")
    model = _read_model(r, model_raw, "camera_model", CameraModel())
    if "name" in model_raw:  # what to buy, for the bill of materials (issue 15)
        model = replace(model, name=r.string(model_raw["name"], "camera_model.name"))
    catalogue = read_catalogue(r, doc.get("camera_models", []), model)

    mounts_raw = r.required(doc, "mounts", "")
    if not isinstance(mounts_raw, list) or not mounts_raw:
        raise r.fail(
            "mounts", f"expected a non-empty list of mounts{list_hint(mounts_raw, 'mounts')}"
        )
    mounts: list[Mount] = []
    mount_fits: list[list[Fit]] = []
    seen_ids: set[str] = set()
    tol = 1e-9 * max(1.0, math.sqrt(outline.area))
    shapely.prepare(outline)
    occ_core = occ_union.buffer(-tol) if not occ_union.is_empty else occ_union
    shapely.prepare(occ_core)
    for i, m_raw in enumerate(mounts_raw):
        path = f"mounts[{i}]"
        m = r.table(m_raw, path)
        r.keys(m, _MOUNT_KEYS, path)
        mid = r.string(r.required(m, "id", path), f"{path}.id")
        if "," in mid or mid != mid.strip():
            raise r.fail(
                f"{path}.id", f"mount id {mid!r} must not contain commas or spaces at its ends"
            )
        if mid in seen_ids:
            raise r.fail(f"{path}.id", f"duplicate mount id {mid!r}")
        seen_ids.add(mid)
        pos = r.point(r.required(m, "position", path), f"{path}.position")
        pt = Point(pos)
        if not outline.covers(pt) and outline.distance(pt) > tol:
            raise r.fail(f"{path}.position", f"mount {mid!r} at {list(pos)} is outside the floor")
        inside = (
            [o for o in occluders if o.polygon.distance(pt) <= tol]
            if not occ_core.is_empty and occ_core.contains(pt)
            else []
        )
        headings = read_aims(r, m, path, pos, tol)
        fits, n_heights = read_fits(r, m, path, model, catalogue)
        for fit in fits:  # a camera above a counter is fine; inside its volume it is not
            h = fit.model.height
            for o in inside:
                if o.height is None or h is None or h <= o.height:
                    where = "" if o.height is None else f" ({o.name!r}, its top at {o.height:g})"
                    at = f" at height {h:g}" if len(fits) > 1 and h is not None else ""
                    raise r.fail(
                        f"{path}.position",
                        f"mount {mid!r} at {list(pos)}{at} is inside a static occluder{where}",
                    )
        options = expand_options(fits, n_heights, headings)
        if options and "/" in mid:
            raise r.fail(f"{path}.id", f"mount id {mid!r} has options: it must not contain '/'")
        mount_fits.append(fits)
        first = options[0] if options else None
        mounts.append(
            Mount(
                mid,
                pos,
                first.heading if first else headings[0],
                first.model if first else fits[0].model,
                options,
            )
        )
    option_ids = {f"{m.id}/{o.label}": m.id for m in mounts for o in m.options}
    for i, mount in enumerate(mounts):
        if mount.id in option_ids:
            raise r.fail(
                f"mounts[{i}].id",
                f"mount id {mount.id!r} is also the id of an option of mount"
                f" {option_ids[mount.id]!r} (ambiguous)",
            )

    camera_sets: dict[str, tuple[str, ...]] = {}
    sets_raw = doc.get("camera_sets", [])
    if not isinstance(sets_raw, list):
        raise r.fail(
            "camera_sets",
            f"expected a list, got {type_name(sets_raw)}{list_hint(sets_raw, 'camera_sets')}",
        )
    for i, s_raw in enumerate(sets_raw):
        path = f"camera_sets[{i}]"
        s = r.table(s_raw, path)
        r.keys(s, {"id", "mounts"}, path)
        sid = r.string(r.required(s, "id", path), f"{path}.id")
        if sid in camera_sets:
            raise r.fail(f"{path}.id", f"duplicate camera set id {sid!r}")
        if sid in seen_ids:
            raise r.fail(f"{path}.id", f"camera set id {sid!r} is also a mount id (ambiguous)")
        if sid.strip().isdigit() or "," in sid or sid.strip() == "all":
            raise r.fail(
                f"{path}.id",
                f"camera set id {sid!r} reads as a camera count, a list of mounts or 'all'; rename it",
            )
        ids = r.required(s, "mounts", path)
        if not isinstance(ids, list) or not ids:
            raise r.fail(f"{path}.mounts", "expected a non-empty list of mount ids")
        for j, mid in enumerate(ids):
            r.string(mid, f"{path}.mounts[{j}]")
            if mid not in seen_ids:
                close = difflib.get_close_matches(str(mid), sorted(seen_ids), n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                raise r.fail(f"{path}.mounts[{j}]", f"unknown mount {mid!r}{hint}")
        if len(set(ids)) != len(ids):
            raise r.fail(f"{path}.mounts", "a mount is listed twice")
        camera_sets[sid] = tuple(ids)

    crowd = _read_simple(r, doc.get("crowd", {}), "crowd", Crowd(), _CROWD_KEYS)
    if crowd.count != int(crowd.count):
        raise r.fail("crowd.count", f"expected an integer, got {crowd.count!r}")
    crowd = replace(crowd, count=int(crowd.count))
    target = _read_simple(r, doc.get("target", {}), "target", TargetMotion(), _TARGET_KEYS)
    # The file gives speeds per second; the simulation moves per time step.
    crowd = replace(crowd, speed=crowd.speed * time_step_s)
    target = replace(target, speed=target.speed * time_step_s)
    _check_heights(r, doc, mounts, mount_fits, occluders, crowd, target, catalogue)
    costs = read_costs(r, doc.get("costs", {}), outline.area)
    requirements = read_requirements(r, doc.get("requirements", {}))
    free = shapely.difference(outline, occ_union) if occluders else outline
    zones = read_zones(r, doc.get("zones", []), outline, free)
    north = r.number(doc["north_deg"], "north_deg") if "north_deg" in doc else None
    drawing = read_drawing(r, doc["drawing"], units) if "drawing" in doc else None

    return Room(
        name=name,
        outline=outline,
        static_occluders=tuple(occluders),
        mounts=tuple(mounts),
        camera_model=model,
        camera_sets=camera_sets,
        crowd=crowd,
        target=target,
        costs=costs,
        units=units,
        time_step_s=time_step_s,
        source=source,
        camera_models=catalogue,
        requirements=requirements,
        zones=zones,
        north_deg=north,
        drawing=drawing,
    )


def _read_occluders(r: RoomReader, raw: Any, outline: Polygon) -> list[StaticOccluder]:
    if not isinstance(raw, list):
        raise r.fail(
            "static_occluders",
            f"expected a list, got {type_name(raw)}{list_hint(raw, 'static_occluders')}",
        )
    out: list[StaticOccluder] = []
    tol = 1e-9 * max(1.0, math.sqrt(outline.area))
    floor_grown = outline.buffer(tol)
    shapely.prepare(floor_grown)
    for i, o_raw in enumerate(raw):
        path = f"static_occluders[{i}]"
        o = r.table(o_raw, path)
        r.keys(o, _OCCLUDER_KEYS, path)
        name = r.string(o.get("name", f"occluder {i + 1}"), f"{path}.name")
        if "polygon" in o:
            if "center" in o or "radius" in o:
                raise r.fail(path, "give either 'polygon' or 'center' and 'radius', not both")
            poly = r.polygon(o["polygon"], f"{path}.polygon")
        elif "center" in o or "radius" in o:
            c = r.point(r.required(o, "center", path), f"{path}.center")
            rad = r.number(r.required(o, "radius", path), f"{path}.radius", positive=True)
            poly = shapely.normalize(Point(c).buffer(rad, quad_segs=8))
        else:
            raise r.fail(path, "missing required key 'polygon' (or 'center' and 'radius')")
        if not floor_grown.contains(poly):
            where = "extends outside" if outline.intersection(poly).area > 0 else "is outside"
            raise r.fail(path, f"static occluder {name!r} {where} the floor")
        height = None
        if "height" in o:
            height = r.number(o["height"], f"{path}.height", positive=True)
        out.append(StaticOccluder(name, poly, height))
    return out


def _read_simple(r: RoomReader, raw: Any, path: str, base: Any, allowed: set[str]) -> Any:
    t = r.table(raw, path)
    r.keys(t, allowed, path)
    vals: dict[str, float] = {}
    for k, v in t.items():
        fp = join_path(path, k)
        if k == "count":
            vals[k] = int(r.number(v, fp, minimum=0.0, integer=True, limit=MAX_CROWD))
        elif k in ("diameter", "height", "visible_height"):
            vals[k] = r.number(v, fp, positive=True)
        else:
            vals[k] = r.number(v, fp, minimum=0.0)
    return replace(base, **vals)


def _check_heights(
    r: RoomReader,
    doc: dict[str, Any],
    mounts: list[Mount],
    mount_fits: list[list[Fit]],
    occluders: list[StaticOccluder],
    crowd: Crowd,
    target: TargetMotion,
    catalogue: tuple[CameraModel, ...],
) -> None:
    """Mounting heights (issue 13): every camera (every option of every mount) has one or none
    does; without them (the paper's 2-D model) no other height key may be given; with them the
    target's visible point is defined and lies on the target."""
    fits = [(i, f) for i, fs in enumerate(mount_fits) for f in fs]
    with_height = [f.model.height is not None for _, f in fits]
    if any(with_height) and not all(with_height):
        i, fit = fits[with_height.index(False)]
        field = f"mounts[{i}].height" if fit.field == f"mounts[{i}]" else fit.field
        raise r.fail(
            field,
            f"mount {mounts[i].id!r} has no height while others have one; give every camera a"
            " height (camera_model.height or each mount's) or none",
        )
    if not any(with_height):
        stated = [
            *(
                f"static_occluders[{i}].height"
                for i, o in enumerate(occluders)
                if o.height is not None
            ),
            *(["crowd.height"] if crowd.height is not None else []),
            *(["target.height"] if target.height is not None else []),
            *(["target.visible_height"] if target.visible_height is not None else []),
            *(
                ["camera_model.tilt_deg"]
                if r.table(doc.get("camera_model", {}), "camera_model").get("tilt_deg", 0) != 0
                else [f"mounts[{i}].tilt_deg" for i, m in enumerate(mounts) if m.model.tilt_deg]
            ),
            *(f"camera_models[{k}].tilt_deg" for k, c in enumerate(catalogue) if c.tilt_deg),
            *(f"{f.field}.tilt_deg" for _, f in fits if f.model.tilt_deg),
        ]
        if stated:
            raise r.fail(
                stated[0],
                "needs the cameras' mounting height (camera_model.height or each mount's"
                " height); without it the room is the paper's flat 2-D model",
            )
        return
    height = target.height if target.height is not None else crowd.height
    if target.visible_height is None and height is None:
        raise r.fail(
            "target.height",
            "missing: with camera heights, give target.height, target.visible_height or"
            " crowd.height (the point of the target a camera must see)",
        )
    if target.visible_height is not None and height is not None and target.visible_height > height:
        what = "target.height" if target.height is not None else "crowd.height"
        raise r.fail(
            "target.visible_height",
            f"must not exceed the target's height ({what} = {height:g}),"
            f" got {target.visible_height:g}",
        )
