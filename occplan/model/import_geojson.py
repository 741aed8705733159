"""Import a GeoJSON FeatureCollection: features with role `floor` (or `outline`) form the floor,
those with role `occluder` (or `static_occluder`) the static occluders.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from occplan.errors import InputError
from occplan.model.floor_plan import (
    FloorPlan,
    ImportOptions,
    clean_plan_heights,
    default_height,
    polygons,
    why,
)
from occplan.model.room_schema import UNITS

FLOOR_ROLES = ("floor", "outline")
OCCLUDER_ROLES = ("occluder", "static_occluder")


def read_geojson(path: Path, opts: ImportOptions) -> FloorPlan:
    from shapely.geometry import shape

    src = str(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{src}: not a GeoJSON file (not UTF-8 text)") from None
    except OSError as exc:
        raise InputError(f"{src}: cannot read file ({exc.strerror or exc})") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(
            f"{src}: not a GeoJSON file (JSON error at line {exc.lineno}: {exc.msg})"
        ) from None
    if not isinstance(doc, dict) or doc.get("type") != "FeatureCollection":
        raise InputError(f"{src}: expected a GeoJSON FeatureCollection")
    features = doc.get("features")
    if not isinstance(features, list):
        raise InputError(f"{src}: features: expected a list of features")
    floors: list[BaseGeometry] = []
    occluders: list[tuple[str, BaseGeometry]] = []
    tops: list[float | None] = []  # an occluder's `height` property (None: not given)
    for i, feat in enumerate(features):
        where = f"{src}: features[{i}]"
        if not isinstance(feat, dict) or feat.get("type") != "Feature":
            raise InputError(f"{where}: expected a Feature")
        props = feat.get("properties") or {}
        if not isinstance(props, dict):
            raise InputError(f"{where}.properties: expected an object")
        role = props.get("role")
        if role is None:
            raise InputError(
                f"{where}.properties.role: missing (use {', '.join(FLOOR_ROLES + OCCLUDER_ROLES)})"
            )
        if role not in FLOOR_ROLES + OCCLUDER_ROLES:
            raise InputError(
                f"{where}.properties.role: unknown role {role!r} "
                f"(use {', '.join(FLOOR_ROLES + OCCLUDER_ROLES)})"
            )
        geom_raw = feat.get("geometry")
        if not isinstance(geom_raw, dict) or geom_raw.get("type") not in (
            "Polygon",
            "MultiPolygon",
        ):
            got = geom_raw.get("type") if isinstance(geom_raw, dict) else geom_raw
            raise InputError(f"{where}.geometry: expected a Polygon or MultiPolygon, got {got!r}")
        try:
            geom = shape(geom_raw)
            coords = shapely.get_coordinates(geom)
        except Exception as exc:
            raise InputError(f"{where}.geometry: invalid coordinates ({why(exc)})") from None
        if len(coords) == 0 or not np.isfinite(coords).all():
            raise InputError(f"{where}.geometry: empty or non-finite coordinates")
        if role in FLOOR_ROLES:
            floors.append(shapely.make_valid(geom))
        else:
            name = props.get("name")
            occluders.append((str(name) if name else f"occluder {len(occluders) + 1}", geom))
            top = props.get("height")
            if top is not None and not (
                isinstance(top, int | float)
                and not isinstance(top, bool)
                and math.isfinite(top)
                and top > 0
            ):
                raise InputError(
                    f"{where}.properties.height: must be a positive number, got {top!r}"
                )
            tops.append(None if top is None else float(top))
    if not floors:
        raise InputError(f"{src}: no feature with role 'floor' (the floor outline)")
    floor = shapely.union_all(floors)
    if len(polygons(floor)) > 1:
        raise InputError(f"{src}: the floor features form {len(polygons(floor))} separate polygons")
    member = doc.get("units")
    if opts.units is not None:
        units = opts.units
    elif member is not None:
        if member not in UNITS:
            raise InputError(
                f"{src}: units: unknown units {member!r}; use one of {', '.join(UNITS)}"
            )
        units = member
    else:
        units = "m"
    fallback = default_height(opts, units)  # the height property is in the file's units
    heights = [fallback if t is None else t for t in tops]
    f, occ, notes, cleaned = clean_plan_heights(floor, occluders, src, heights=heights)
    return FloorPlan(f, tuple(occ), units, src, "geojson", tuple(notes), tuple(cleaned))
