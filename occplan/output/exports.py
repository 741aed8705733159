"""The placement handed back to CAD and GIS (issue 15, docs/export.md): `placement.dxf`
(`export_dxf`) and `placement.geojson` (`export_geojson`) of a camera set, in the coordinates and
units of the drawing the room was imported from (`export_placement`: room = (drawing - origin) x
scale, undone; a room without `[drawing]` is its own drawing).

    paths = write_exports(room, ["c1", "c2"], "report")   # {"placement.dxf": Path, ...}
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from occplan.errors import InputError
from occplan.model.room_schema import Room
from occplan.output.export_dxf import write_dxf
from occplan.output.export_geojson import placement_geojson, write_geojson
from occplan.output.export_placement import Placement, drawing_frame, placement

__all__ = [
    "DXF_NAME",
    "GEOJSON_NAME",
    "Placement",
    "drawing_frame",
    "placement",
    "placement_geojson",
    "write_exports",
]

DXF_NAME = "placement.dxf"
GEOJSON_NAME = "placement.geojson"


def write_exports(room: Room, camera_ids: Sequence[str], out_dir: str | Path) -> dict[str, Path]:
    """Write placement.dxf and placement.geojson for the cameras `camera_ids` into `out_dir`
    (created if missing); returns {file name: path}."""
    place = placement(room, camera_ids)
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{out}: cannot create the folder ({exc.strerror or exc})") from None
    paths = {DXF_NAME: out / DXF_NAME, GEOJSON_NAME: out / GEOJSON_NAME}
    write_dxf(place, paths[DXF_NAME])
    write_geojson(place, paths[GEOJSON_NAME])
    return paths
