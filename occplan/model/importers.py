"""Import a room from a CAD floor plan (DXF), a 3-D mesh (OBJ/STL/PLY/GLB) or GeoJSON.

Each reader (`import_dxf`, `import_mesh`, `import_geojson`) turns a file into a raw floor plan (a
floor polygon and named occluder polygons); `floor_plan.clean_plan` repairs it (shapely.make_valid,
tiny segments simplified, touching occluders merged, occluders clipped to the floor, slivers
dropped); `room_document` adds candidate mounts along the walls and the camera, crowd and cost
defaults, giving an occplan-room/1 document that `room_toml` writes. `import_room` does all of it.
Every problem with the input file raises a one-line `InputError` naming the file and the reason;
a bad option, a `ParameterError` naming the `ImportOptions` field. See docs/import.md.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

from occplan.errors import InputError, ParameterError
from occplan.model.floor_plan import (
    MAX_MOUNTS,
    METRES_PER_UNIT,
    FloorPlan,
    ImportOptions,
    check_height_options,
    clean_plan,
    length_in_metres,
    parse_length,
    room_length,
)
from occplan.model.import_dxf import read_dxf
from occplan.model.import_geojson import read_geojson
from occplan.model.import_mesh import read_mesh
from occplan.model.room_document import candidate_mounts, room_document, room_toml, write_room
from occplan.model.room_schema import UNITS

__all__ = [
    "DXF_SUFFIXES",
    "GEOJSON_SUFFIXES",
    "MESH_SUFFIXES",
    "MAX_MOUNTS",
    "METRES_PER_UNIT",
    "FloorPlan",
    "ImportOptions",
    "candidate_mounts",
    "clean_plan",
    "import_room",
    "length_in_metres",
    "parse_length",
    "read_floor_plan",
    "room_document",
    "room_length",
    "room_toml",
    "write_room",
]

DXF_SUFFIXES = (".dxf",)
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".glb", ".gltf")
GEOJSON_SUFFIXES = (".geojson", ".json")


def import_room(path: str | Path, options: ImportOptions | None = None) -> dict[str, Any]:
    """Read a DXF, mesh or GeoJSON file and return a validated occplan-room/1 document."""
    opts = options or ImportOptions()
    plan = read_floor_plan(path, opts)
    return room_document(plan, opts)


def read_floor_plan(path: str | Path, options: ImportOptions | None = None) -> FloorPlan:
    """Read and clean the floor plan of a file, choosing the reader by its extension."""
    opts = options or ImportOptions()
    p = Path(path)
    src = str(path)
    check_height_options(opts)
    if opts.wall_thickness is not None:
        thick, _ = parse_length(opts.wall_thickness, "wall_thickness")
        if not (thick > 0 and math.isfinite(thick)):
            raise ParameterError("wall_thickness", f"must be positive, got {opts.wall_thickness}")
    if opts.mount_spacing is not None:
        spacing, _ = parse_length(opts.mount_spacing, "mount_spacing")
        if not (spacing > 0 and math.isfinite(spacing)):
            raise ParameterError(
                "mount_spacing", f"must be a positive number, got {opts.mount_spacing!r}"
            )
    if opts.units is not None and opts.units not in UNITS:
        raise ParameterError(
            "units", f"unknown units {opts.units!r}; use one of {', '.join(UNITS)}"
        )
    suffix = p.suffix.lower()
    known = DXF_SUFFIXES + MESH_SUFFIXES + GEOJSON_SUFFIXES
    if suffix not in known:
        raise InputError(
            f"{src}: unsupported file type {suffix or '(no extension)'!r}; "
            f"occplan import reads {', '.join(known)}"
        )
    if not p.exists():
        raise InputError(f"{src}: file not found")
    if p.is_dir():
        raise InputError(f"{src}: is a directory, not a file")
    if suffix in DXF_SUFFIXES:
        plan = read_dxf(p, opts)
    elif suffix in MESH_SUFFIXES:
        plan = read_mesh(p, opts)
    else:
        plan = read_geojson(p, opts)
    given = sum(math.isfinite(h) for h in plan.heights)
    if opts.camera_height is None and given:
        note = (
            f"the file gives {given} occluder height(s); without a camera height the room is 2-D"
            " and they are not used"
        )
        plan = dataclasses.replace(plan, notes=(*plan.notes, note))
    return plan
