"""Import a 3-D mesh (OBJ, STL, PLY, GLB/glTF): the cross-section at the scan lines' height is the
plan; solid walls enclose the floor, or the outer loop of a shell is the floor.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from occplan.errors import InputError, ParameterError
from occplan.model.floor_plan import (
    METRES_PER_UNIT,
    FloorPlan,
    ImportOptions,
    area,
    clean_plan_heights,
    default_height,
    fill,
    polygons,
    quiet_trimesh,
    why,
)

# trimesh's unit names (mesh.units, DXF metadata) for occplan units.
_TRIMESH_UNITS = {
    "meters": "m",
    "m": "m",
    "centimeters": "cm",
    "cm": "cm",
    "millimeters": "mm",
    "mm": "mm",
    "feet": "ft",
    "ft": "ft",
    "inches": "in",
    "in": "in",
}


def read_mesh(path: Path, opts: ImportOptions) -> FloorPlan:
    import trimesh

    src = str(path)
    if opts.up not in ("auto", "y", "z"):
        raise ParameterError("up", f"expected z, y or auto, got {opts.up!r}")
    if not (opts.height > 0 and math.isfinite(opts.height)):
        raise ParameterError("height", f"must be a positive number, got {opts.height!r}")
    try:
        with quiet_trimesh():
            mesh = trimesh.load(str(path), force="mesh")
    except Exception as exc:
        raise InputError(f"{src}: not a readable mesh file ({why(exc)})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError(f"{src}: not a readable mesh file (no triangles found)")
    if np.shape(mesh.vertices)[1:] != (3,):
        raise InputError(f"{src}: not a readable mesh file (vertices are not 3-D points)")
    faces = np.asarray(mesh.faces)
    if faces.min() < 0 or faces.max() >= len(mesh.vertices):
        raise InputError(f"{src}: not a readable mesh file (a face refers to a missing vertex)")
    if not np.isfinite(mesh.vertices).all():
        raise InputError(f"{src}: the mesh has non-finite vertex coordinates")
    notes: list[str] = []
    units = opts.units or _TRIMESH_UNITS.get(str(mesh.units).lower()) or "m"
    up = (
        opts.up if opts.up != "auto" else ("y" if path.suffix.lower() in (".glb", ".gltf") else "z")
    )
    if up == "y":  # glTF is Y-up: plan (x, y) = (X, -Z)
        mesh.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [1, 0, 0]))
    metres = METRES_PER_UNIT.get(units)
    cut = opts.height / metres if metres else opts.height
    if metres is None:
        notes.append("mesh units are 'unit': the cut height taken in the mesh's own units")
    z0, z1 = (float(v) for v in mesh.bounds[:, 2])
    z = z0 + cut

    def empty(reason: str) -> InputError:
        shown = f"{opts.height:g} m" if metres else f"{opts.height:g}"
        tall = (z1 - z0) * (metres or 1.0)
        return InputError(
            f"{src}: the mesh cross-section at height {shown} is empty ({reason}; the mesh is "
            f"{tall:.3g} {'m' if metres else units} tall, {up.upper()} up)"
        )

    if not z0 < z < z1:
        raise empty("the cut is above the mesh")
    loops: list[Polygon] = []
    material: list[BaseGeometry] = []
    cut_vertices: list[np.ndarray] = []  # the vertices of the bodies the cut passes through
    to_plane = trimesh.transformations.translation_matrix([0.0, 0.0, -z])
    with quiet_trimesh():
        for body in mesh.split(only_watertight=False):
            lo, hi = body.bounds[:, 2]
            if not lo < z < hi:
                continue
            try:  # trimesh asserts on degenerate geometry (e.g. a corrupted, huge coordinate)
                section = body.section(plane_origin=[0.0, 0.0, z], plane_normal=[0.0, 0.0, 1.0])
                if section is None:
                    continue
                plane, _ = section.to_2D(to_2D=to_plane)
                closed = list(plane.polygons_closed)
            except Exception as exc:
                raise InputError(
                    f"{src}: cannot cut the mesh at the scan-line height ({why(exc)})"
                ) from None
            polys = [
                g
                for p in closed
                if p is not None
                for g in polygons(shapely.make_valid(p))
                if g.area > 0
            ]
            loops += polys
            if polys:
                cut_vertices.append(
                    np.asarray(body.vertices, dtype=float)
                )  # the body's solid part at the cut: loops filled by parity (even-odd)
                material.append(functools.reduce(shapely.symmetric_difference, polys))
    if not loops:
        raise empty("no closed loop")
    # Solid walls (boxes, extruded walls): the floor is the largest void the material encloses,
    # when that void is larger than the material itself. Otherwise the mesh is a shell (a scan,
    # a room volume): the outer loop is the floor and the inner loops are occluders.
    solid = shapely.union_all(material)
    filled = shapely.union_all([fill(g) for g in polygons(solid)])
    voids = sorted(polygons(shapely.difference(filled, solid)), key=area, reverse=True)
    if voids and voids[0].area > solid.area:
        floor: BaseGeometry = fill(voids[0])
        occluders = [("obstacle", g) for g in polygons(shapely.intersection(solid, floor))]
        notes.append("solid walls: the floor is the largest space they enclose")
    else:
        loops.sort(key=area, reverse=True)
        floor = fill(loops[0])
        occluders = [("obstacle", g) for g in loops[1:]]
        notes.append("the outer loop of the cross-section is the floor")
    floor, occ, more, _ = clean_plan_heights(floor, occluders, src, rename="obstacle")
    notes.append(f"cut at {opts.height:g}{' m' if metres else ''} above the mesh's lowest point")
    tops = obstacle_heights(
        [g for _, g in occ], np.concatenate(cut_vertices), z0, z1, default_height(opts, units)
    )
    walls = sum(not math.isfinite(t) for t in tops)
    if walls and len(tops) > walls:
        notes.append(f"{walls} obstacle(s) reach the top of the mesh: walls")
    return FloorPlan(floor, tuple(occ), units, src, "mesh", tuple(notes + more), tuple(tops))


#: An obstacle whose top is within this share of the mesh's height of its highest point reaches
#: the ceiling: a wall (docs/import.md, "Heights").
CEILING_SHARE = 0.01


def obstacle_heights(
    obstacles: list[Polygon], vertices: np.ndarray, z0: float, z1: float, fallback: float
) -> list[float]:
    """The top of each obstacle above the mesh's lowest point z0: the highest vertex, among the
    bodies the cut passes through, that lies over the obstacle's footprint (grown by a thousandth
    of the footprint's size, so the corners of a box count). Tops within CEILING_SHARE of the
    mesh's top z1 are walls (math.inf); an obstacle with no vertex over it takes `fallback`."""
    out: list[float] = []
    for g in obstacles:
        grown = g.buffer(1e-3 * math.sqrt(g.area) + 1e-9 * max(1.0, abs(z1)))
        over = shapely.contains_xy(grown, vertices[:, 0], vertices[:, 1])
        if not over.any():
            out.append(fallback)
            continue
        top = float(vertices[over, 2].max())
        out.append(math.inf if top >= z1 - CEILING_SHARE * (z1 - z0) else top - z0)
    return out
