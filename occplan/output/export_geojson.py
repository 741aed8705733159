"""placement.geojson (issue 15, docs/export.md): a FeatureCollection in the drawing's coordinates
(a local, planar frame in the drawing's units, not WGS84 longitude/latitude): each camera a Point
with its schedule as properties, each camera's field of view (its visible polygon), the blind
free floor and the zones as (Multi)Polygons; every feature's `kind` says which.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import shapely

from occplan.errors import InputError
from occplan.output.export_placement import Placement, polygon_parts


def placement_geojson(place: Placement) -> dict[str, Any]:
    """The placement as a GeoJSON FeatureCollection (a dict)."""
    features: list[dict[str, Any]] = []
    for cam in place.cameras:
        props = {"kind": "camera"} | dataclasses.asdict(cam)
        if cam.bearing_deg is None:
            del props["bearing_deg"]  # only with the room's north
        features.append(_feature({"type": "Point", "coordinates": [cam.x, cam.y]}, props))
    for cam, geom in zip(place.cameras, place.fov, strict=True):
        features.append(_feature(_polygonal(geom), {"kind": "fov", "camera": cam.id}))
    if not place.blind.is_empty:
        area = float(place.blind.area)
        features.append(_feature(_polygonal(place.blind), {"kind": "blind", "area": area}))
    for name, geom in place.zones:
        features.append(_feature(_polygonal(geom), {"kind": "zone", "name": name}))
    doc: dict[str, Any] = {
        "type": "FeatureCollection",
        "units": place.frame.units,
        "coordinates": "local: the drawing's frame in its units, not WGS84 (docs/export.md)",
        "features": features,
    }
    if place.north_deg is not None:
        doc["north_deg"] = place.north_deg
    return doc


def write_geojson(place: Placement, path: str | Path) -> None:
    """Write the placement as GeoJSON."""
    try:
        Path(path).write_text(json.dumps(placement_geojson(place), indent=1) + "\n", "utf-8")
    except OSError as exc:
        raise InputError(f"{path}: cannot write the GeoJSON file ({exc.strerror or exc})") from None


def _feature(geometry: dict[str, Any], properties: dict[str, Any]) -> dict[str, Any]:
    return {"type": "Feature", "geometry": geometry, "properties": properties}


def _polygonal(geom: shapely.Geometry) -> dict[str, Any]:
    """A Polygon (one part) or MultiPolygon, rings closed, exteriors counter-clockwise (RFC 7946)."""
    parts = [
        [[[float(x), float(y)] for x, y in ring.coords] for ring in (p.exterior, *p.interiors)]
        for p in polygon_parts(geom)
    ]
    if len(parts) == 1:
        return {"type": "Polygon", "coordinates": parts[0]}
    return {"type": "MultiPolygon", "coordinates": parts}
