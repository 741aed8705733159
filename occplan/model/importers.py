"""Import a room from a CAD floor plan (DXF), a 3-D mesh (OBJ/STL/PLY/GLB) or GeoJSON.

Each reader turns a file into a raw floor plan (a floor polygon and named occluder polygons);
`clean_plan` repairs it (shapely.make_valid, tiny segments simplified, touching occluders merged,
occluders clipped to the floor, slivers dropped); `room_document` adds candidate mounts along the
walls and the camera, crowd and cost defaults, giving an occplan-room/1 document that `room_toml`
writes. `import_room` does all of it. Every problem with the input file raises a one-line
`InputError` naming the file and the reason. See docs/import.md.
"""

from __future__ import annotations

import contextlib
import functools
import json
import logging
import math
import re
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.geometry.polygon import orient

from occplan.errors import InputError, RoomError
from occplan.model.room import DEFAULT_PRIOR_MODE_COSTS, FORMAT, UNITS, room_from_dict

DXF_SUFFIXES = (".dxf",)
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".glb", ".gltf")
GEOJSON_SUFFIXES = (".geojson", ".json")

METRES_PER_UNIT = {"m": 1.0, "cm": 0.01, "mm": 0.001, "ft": 0.3048, "in": 0.0254}

# DXF $INSUNITS codes that are occplan units (others with a known length are converted to metres).
_INSUNITS = {1: "in", 2: "ft", 4: "mm", 5: "cm", 6: "m"}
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

FLOOR_ROLES = ("floor", "outline")
OCCLUDER_ROLES = ("occluder", "static_occluder")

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
_DEFAULT_WALL_THICKNESS_M = 0.15
_CORNER_TURN_DEG = 30.0


@dataclass(frozen=True)
class ImportOptions:
    """What `occplan import` takes besides the file (None = the documented default)."""

    name: str | None = None
    units: str | None = None  # units of the file's coordinates; overrides what the file states
    outline_layer: str | None = None  # DXF
    occluder_layers: tuple[str, ...] = ()  # DXF; () = every layer
    wall_thickness: float | None = None  # DXF, in the file's units
    height: float = 1.5  # mesh: cut height above the mesh's lowest point, metres
    up: str = "auto"  # mesh: "z", "y" or "auto" (y for glTF/GLB, z otherwise)
    mount_spacing: float | None = None  # room units; None = mounts at the outline's corners
    fov_deg: float = 90.0


@dataclass(frozen=True)
class FloorPlan:
    """A cleaned plan: the floor polygon and named occluders inside it, in `units`."""

    floor: Polygon
    occluders: tuple[tuple[str, Polygon], ...]
    units: str
    source: str
    kind: str  # "dxf", "mesh" or "geojson"
    notes: tuple[str, ...] = field(default=())

    @property
    def free_floor(self) -> BaseGeometry:
        if not self.occluders:
            return self.floor
        return shapely.difference(self.floor, shapely.union_all([p for _, p in self.occluders]))


# ---------------------------------------------------------------------------------------------
# Entry points
# ---------------------------------------------------------------------------------------------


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
    if opts.units is not None and opts.units not in UNITS:
        raise InputError(f"--units: unknown units {opts.units!r}; use one of {', '.join(UNITS)}")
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
        return _read_dxf(p, opts)
    if suffix in MESH_SUFFIXES:
        return _read_mesh(p, opts)
    return _read_geojson(p, opts)


# ---------------------------------------------------------------------------------------------
# Cleaning
# ---------------------------------------------------------------------------------------------


def _polygons(geom: BaseGeometry | None) -> list[Polygon]:
    """The polygonal parts of any geometry (collections flattened, lines and points dropped)."""
    if geom is None or geom.is_empty:
        return []
    if isinstance(geom, Polygon):
        return [geom]
    out: list[Polygon] = []
    for g in shapely.get_parts(geom):
        if isinstance(g, Polygon):
            out += [g] if not g.is_empty else []
        elif g.geom_type in ("MultiPolygon", "GeometryCollection"):
            out += _polygons(g)
    return out


def _fill(poly: Polygon) -> Polygon:
    return Polygon(poly.exterior)


def clean_plan(
    floor: BaseGeometry,
    occluders: Sequence[tuple[str, BaseGeometry]],
    source: str,
    *,
    rename: str | None = None,
) -> tuple[Polygon, list[tuple[str, Polygon]], list[str]]:
    """Repair a raw plan: the floor as one simple polygon (its holes become occluders) and the
    occluders valid, hole-free, merged where they touch or overlap, clipped to the floor, with
    tiny segments simplified away and slivers dropped. Returns (floor, occluders, notes)."""
    notes: list[str] = []
    parts = _polygons(shapely.make_valid(floor))
    if not parts:
        raise InputError(f"{source}: the floor outline has no area")
    main = max(parts, key=lambda g: g.area)
    if len(parts) > 1:
        notes.append(f"the floor has {len(parts)} separate parts; kept the largest")
    scale = math.sqrt(main.area)
    grid = 10.0 ** math.floor(math.log10(scale * 1e-6))  # snaps float32 noise (4.19999981 -> 4.2)
    length_tol = 1e-4 * scale  # segments shorter than this are simplified away
    width_tol = 1e-3 * scale  # occluders thinner than this (2 area / perimeter) are slivers
    min_area = 1e-6 * main.area

    main = max(_polygons(shapely.make_valid(shapely.set_precision(main, grid))), key=_area)
    items: list[tuple[str, BaseGeometry]] = list(occluders)
    items += [(f"hole {i + 1}", Polygon(r)) for i, r in enumerate(main.interiors)]
    outline = _fill(main).simplify(length_tol, preserve_topology=True)
    outline = max(_polygons(shapely.make_valid(outline)), key=_area)
    outline = _start_low_left(orient(_fill(outline), sign=1.0))

    named: list[tuple[str, Polygon]] = []
    for name, geom in items:
        geom = shapely.set_precision(shapely.make_valid(geom), grid)
        named += [(name, _fill(g)) for g in _polygons(shapely.make_valid(geom))]
    result: list[tuple[str, Polygon]] = []
    if named:
        merged = shapely.intersection(shapely.union_all([g for _, g in named]), outline)
        cands: list[Polygon] = []
        for g in _polygons(merged):
            g = _fill(g).simplify(length_tol, preserve_topology=True)
            cands += _polygons(shapely.intersection(shapely.make_valid(g), outline))
        inputs = np.array([g for _, g in named], dtype=object)
        dropped = 0
        for g in cands:
            g = _fill(g)
            if g.area < min_area or 2 * g.area / g.length < width_tol:
                dropped += 1
                continue
            overlap = shapely.area(shapely.intersection(inputs, g)) > 0
            names = list(
                dict.fromkeys(n for (n, _), hit in zip(named, overlap, strict=True) if hit)
            )
            result.append((_merged_name(names), shapely.normalize(g)))
        if dropped:
            notes.append(f"dropped {dropped} sliver occluder(s) (thinner than {width_tol:.3g})")
    result.sort(key=lambda it: (it[1].bounds[1], it[1].bounds[0]))
    if rename:
        result = [(f"{rename} {i + 1}", g) for i, (_, g) in enumerate(result)]
    else:
        result = _unique_names(result)
    if result:
        covered = shapely.union_all([g for _, g in result]).area
        if covered >= outline.area * (1 - 1e-9):
            raise InputError(f"{source}: the occluders cover the whole floor")
    return outline, result, notes


def _start_low_left(poly: Polygon) -> Polygon:
    """The same ring, starting at its lowest (then leftmost) vertex, so mount m1 is there."""
    xy = np.asarray(poly.exterior.coords)[:-1]
    k = int(np.lexsort((xy[:, 0], xy[:, 1]))[0])
    return Polygon(np.roll(xy, -k, axis=0))


def _area(g: BaseGeometry) -> float:
    return g.area


def _merged_name(names: list[str]) -> str:
    if not names:
        return "occluder"
    if len(names) <= 3:
        return " + ".join(names)
    return f"{names[0]} + {len(names) - 1} more"


def _unique_names(items: list[tuple[str, Polygon]]) -> list[tuple[str, Polygon]]:
    counts: dict[str, int] = {}
    for n, _ in items:
        counts[n] = counts.get(n, 0) + 1
    seen: dict[str, int] = {}
    out = []
    for n, g in items:
        if counts[n] > 1:
            seen[n] = seen.get(n, 0) + 1
            n = f"{n} ({seen[n]})"
        out.append((n, g))
    return out


# ---------------------------------------------------------------------------------------------
# DXF
# ---------------------------------------------------------------------------------------------


@contextlib.contextmanager
def _quiet_trimesh() -> Iterator[None]:
    """trimesh logs (and numpy warns) about odd files; the import reports its own errors instead."""
    log = logging.getLogger("trimesh")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            yield
    finally:
        log.setLevel(level)


def _why(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    msg = f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__
    return msg if len(msg) <= 120 else msg[:117] + "..."


def _dxf_polyline_layers(path: Path) -> list[tuple[str, tuple[float, float]]]:
    """(layer, first vertex) of every LWPOLYLINE and POLYLINE in the ENTITIES section.

    trimesh (5.x) keeps `entity.layer` for LINE, ARC, CIRCLE and straight LWPOLYLINE entities but
    drops it for the pieces of a polyline with bulges (arcs) and for old-style POLYLINEs; this
    small scan of the group codes recovers those layers by the polyline's first vertex.
    """
    text = path.read_bytes().decode("utf-8", errors="replace")
    lines = [s.strip() for s in text.splitlines()]
    pairs = list(zip(lines[0::2], lines[1::2], strict=False))
    out: list[tuple[str, tuple[float, float]]] = []
    in_entities = False
    cur: dict[str, Any] | None = None  # the polyline being read
    reading = ""  # "header" (polyline group codes) or "vertex" (a POLYLINE's first VERTEX)

    def flush() -> None:
        if cur is not None and cur["x"] is not None and cur["y"] is not None:
            out.append((cur["layer"] or "0", (cur["x"], cur["y"])))

    for i, (code, value) in enumerate(pairs):
        if code == "0":
            kind = value.upper()
            if kind == "SECTION" and i + 1 < len(pairs):
                in_entities = pairs[i + 1][1].upper() == "ENTITIES"
                continue
            if not in_entities:
                continue
            if kind == "VERTEX" and cur is not None and cur["kind"] == "POLYLINE":
                reading = "vertex" if cur["x"] is None else ""
                continue
            if kind == "SEQEND" and cur is not None and cur["kind"] == "POLYLINE":
                flush()
                cur, reading = None, ""
                continue
            if cur is not None and cur["kind"] == "LWPOLYLINE":
                flush()
            cur, reading = None, ""
            if kind in ("LWPOLYLINE", "POLYLINE"):
                cur = {"kind": kind, "layer": None, "x": None, "y": None}
                reading = "header"
            continue
        if cur is None or not reading:
            continue
        if code == "8" and reading == "header" and cur["layer"] is None:
            cur["layer"] = value
        elif code in ("10", "20") and (reading == "vertex" or cur["kind"] == "LWPOLYLINE"):
            key = "x" if code == "10" else "y"
            if cur[key] is None:
                with contextlib.suppress(ValueError):
                    cur[key] = float(value)
    if cur is not None and cur["kind"] == "LWPOLYLINE":
        flush()
    return out


def _layer_for(geom: BaseGeometry, records: list[tuple[str, tuple[float, float]]], tol: float):
    """The layer of the first recovered polyline whose first vertex lies on `geom`'s boundary."""
    edge = geom.boundary if isinstance(geom, Polygon) else geom
    for layer, xy in records:
        if edge.distance(shapely.Point(xy)) <= tol:
            return layer
    return "0"


def _read_dxf(path: Path, opts: ImportOptions) -> FloorPlan:
    import trimesh
    from trimesh.path.entities import Text

    src = str(path)
    try:
        with _quiet_trimesh():
            drawing = trimesh.load_path(str(path), file_type="dxf")
    except Exception as exc:
        raise InputError(f"{src}: not a readable DXF file ({_why(exc)})") from None
    entities = [e for e in getattr(drawing, "entities", []) if not isinstance(e, Text)]
    if not entities:
        raise InputError(f"{src}: the DXF file has no lines, polylines, arcs or circles")
    vertices = np.asarray(drawing.vertices, dtype=float)[:, :2]
    notes: list[str] = []

    # Units: --units wins; else the header's $INSUNITS; else "unit".
    code = drawing.metadata.get("$INSUNITS")
    factor = 1.0
    header_units: str | None = None
    if code is not None and int(code) in _INSUNITS:
        header_units = _INSUNITS[int(code)]
    elif code is not None and int(code) != 0 and drawing.metadata.get("units"):
        try:
            factor = float(trimesh.units.unit_conversion(drawing.metadata["units"], "meters"))
            header_units = "m"
            notes.append(f"converted the drawing from {drawing.metadata['units']} to metres")
        except Exception:
            factor = 1.0
    if opts.units is not None:
        if header_units is not None and header_units != opts.units:
            notes.append(f"the DXF header says {header_units}; using --units {opts.units}")
        units, factor = opts.units, 1.0
    else:
        units = header_units or "unit"
    vertices = vertices * factor

    # Closed entities (closed polylines, circles) are polygons; open ones are grouped by layer
    # and their closed cycles are polygons too (outlines drawn as separate lines); the rest,
    # the dangling open entities, are walls.
    span = float(np.ptp(vertices, axis=0).max()) if len(vertices) else 0.0
    tol = 1e-6 * max(span, 1e-12)
    records: list[tuple[str, tuple[float, float]]] | None = None

    def layer_of(layer: Any, geom: BaseGeometry) -> str:
        nonlocal records
        if layer is not None:
            return str(layer)
        if records is None:
            records = [(ly, (x * factor, y * factor)) for ly, (x, y) in _dxf_polyline_layers(path)]
        return _layer_for(geom, records, tol)

    closed: list[tuple[str, Polygon]] = []  # (layer, polygon)
    walls: list[tuple[str, LineString]] = []
    by_layer: dict[Any, list[Any]] = {}
    for e in entities:
        if e.closed:
            pts = e.discrete(vertices)
            if len(pts) >= 4:
                poly = Polygon(pts)
                closed.append((layer_of(e.layer, poly), poly))
        else:
            by_layer.setdefault(e.layer, []).append(e)
    for layer, group in by_layer.items():
        sub = trimesh.path.Path2D(entities=[e.copy() for e in group], vertices=vertices.copy())
        for pts in sub.discrete:
            if len(pts) >= 4:
                poly = Polygon(pts)
                closed.append((layer_of(layer, poly), poly))
        for i in sub.dangling:
            pts = sub.entities[i].discrete(sub.vertices)
            if len(pts) >= 2:
                line = LineString(pts)
                if line.length > 0:
                    walls.append((layer_of(layer, line), line))

    closed = [(ly, p) for ly, p in closed if shapely.make_valid(p).area > 0]
    layers_found = sorted({ly for ly, _ in closed})
    if opts.outline_layer is not None:
        cands = [(ly, p) for ly, p in closed if ly == opts.outline_layer]
        if not cands:
            have = ", ".join(layers_found) if layers_found else "none"
            raise InputError(
                f"{src}: no closed polyline on layer {opts.outline_layer!r} "
                f"(layers with closed polylines: {have})"
            )
    else:
        cands = closed
    if not cands:
        raise InputError(f"{src}: no closed outline found (draw the floor as a closed polyline)")
    outline_layer, outline = max(cands, key=lambda it: shapely.make_valid(it[1]).area)
    outline_index = next(i for i, it in enumerate(closed) if it[1] is outline)

    occl_layers = set(opts.occluder_layers)
    if occl_layers:
        missing = occl_layers - {ly for ly, _ in closed} - {ly for ly, _ in walls}
        if missing:
            notes.append(f"no geometry on occluder layer(s) {', '.join(sorted(missing))}")

    def wanted(layer: str) -> bool:
        return layer in occl_layers if occl_layers else True

    floor_geom = shapely.make_valid(outline)
    occluders: list[tuple[str, BaseGeometry]] = []
    counts: dict[str, int] = {}
    for i, (ly, p) in enumerate(closed):
        if i == outline_index or not wanted(ly):
            continue
        g = shapely.make_valid(p)
        if shapely.intersection(g, floor_geom).area < 0.5 * g.area:
            continue  # not inside the outline (a title-block frame, a neighbouring room)
        counts[ly] = counts.get(ly, 0) + 1
        occluders.append((f"{ly} {counts[ly]}", g))
    chosen_walls = [(ly, w) for ly, w in walls if wanted(ly)]
    if chosen_walls:
        if opts.wall_thickness is not None:
            thickness = opts.wall_thickness * factor
        elif units in METRES_PER_UNIT:
            thickness = _DEFAULT_WALL_THICKNESS_M / METRES_PER_UNIT[units]
        else:
            thickness = 0.01 * float(np.ptp(np.asarray(outline.exterior.coords), axis=0).max())
        for k, (ly, w) in enumerate(chosen_walls):
            poly = w.buffer(thickness / 2, cap_style="square", join_style="mitre")
            occluders.append((f"wall {k + 1}" if ly == "0" else f"{ly} wall {k + 1}", poly))
        notes.append(
            f"buffered {len(chosen_walls)} open line(s) into walls {thickness:.3g} {units} thick"
        )
    floor, occ, more = clean_plan(floor_geom, occluders, src)
    notes = [f"outline: the largest closed polyline on layer {outline_layer!r}"] + notes + more
    if units == "unit" and code in (None, 0):
        notes.append("the DXF header states no units ($INSUNITS); coordinates kept as 'unit'")
    return FloorPlan(floor, tuple(occ), units, src, "dxf", tuple(notes))


# ---------------------------------------------------------------------------------------------
# Meshes
# ---------------------------------------------------------------------------------------------


def _read_mesh(path: Path, opts: ImportOptions) -> FloorPlan:
    import trimesh

    src = str(path)
    if opts.up not in ("auto", "y", "z"):
        raise InputError(f"--up: expected z, y or auto, got {opts.up!r}")
    if not (opts.height > 0 and math.isfinite(opts.height)):
        raise InputError(f"--height: must be a positive number, got {opts.height!r}")
    try:
        with _quiet_trimesh():
            mesh = trimesh.load(str(path), force="mesh")
    except Exception as exc:
        raise InputError(f"{src}: not a readable mesh file ({_why(exc)})") from None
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
        notes.append("mesh units are 'unit': --height taken in the mesh's own units")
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
    to_plane = trimesh.transformations.translation_matrix([0.0, 0.0, -z])
    with _quiet_trimesh():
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
                    f"{src}: cannot cut the mesh at the scan-line height ({_why(exc)})"
                ) from None
            polys = [
                g
                for p in closed
                if p is not None
                for g in _polygons(shapely.make_valid(p))
                if g.area > 0
            ]
            loops += polys
            if polys:  # the body's solid part at the cut: loops filled by parity (even-odd)
                material.append(functools.reduce(shapely.symmetric_difference, polys))
    if not loops:
        raise empty("no closed loop")
    # Solid walls (boxes, extruded walls): the floor is the largest void the material encloses,
    # when that void is larger than the material itself. Otherwise the mesh is a shell (a scan,
    # a room volume): the outer loop is the floor and the inner loops are occluders.
    solid = shapely.union_all(material)
    filled = shapely.union_all([_fill(g) for g in _polygons(solid)])
    voids = sorted(_polygons(shapely.difference(filled, solid)), key=_area, reverse=True)
    if voids and voids[0].area > solid.area:
        floor: BaseGeometry = _fill(voids[0])
        occluders = [("obstacle", g) for g in _polygons(shapely.intersection(solid, floor))]
        notes.append("solid walls: the floor is the largest space they enclose")
    else:
        loops.sort(key=_area, reverse=True)
        floor = _fill(loops[0])
        occluders = [("obstacle", g) for g in loops[1:]]
        notes.append("the outer loop of the cross-section is the floor")
    floor, occ, more = clean_plan(floor, occluders, src, rename="obstacle")
    notes.append(f"cut at {opts.height:g}{' m' if metres else ''} above the mesh's lowest point")
    return FloorPlan(floor, tuple(occ), units, src, "mesh", tuple(notes + more))


# ---------------------------------------------------------------------------------------------
# GeoJSON
# ---------------------------------------------------------------------------------------------


def _read_geojson(path: Path, opts: ImportOptions) -> FloorPlan:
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
            raise InputError(f"{where}.geometry: invalid coordinates ({_why(exc)})") from None
        if len(coords) == 0 or not np.isfinite(coords).all():
            raise InputError(f"{where}.geometry: empty or non-finite coordinates")
        if role in FLOOR_ROLES:
            floors.append(shapely.make_valid(geom))
        else:
            name = props.get("name")
            occluders.append((str(name) if name else f"occluder {len(occluders) + 1}", geom))
    if not floors:
        raise InputError(f"{src}: no feature with role 'floor' (the floor outline)")
    floor = shapely.union_all(floors)
    if len(_polygons(floor)) > 1:
        raise InputError(
            f"{src}: the floor features form {len(_polygons(floor))} separate polygons"
        )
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
    f, occ, notes = clean_plan(floor, occluders, src)
    return FloorPlan(f, tuple(occ), units, src, "geojson", tuple(notes))


# ---------------------------------------------------------------------------------------------
# Mounts and the room document
# ---------------------------------------------------------------------------------------------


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
    inner = _polygons(floor.buffer(-inset, join_style="mitre"))
    if inner:
        inner_ring = max(inner, key=_area).exterior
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


def room_document(plan: FloorPlan, options: ImportOptions | None = None) -> dict[str, Any]:
    """The occplan-room/1 document of a cleaned plan: mounts m1, m2, ... along the walls, the
    camera model with --fov, crowd and target from the defaults in docs/import.md. Validated
    with `room_from_dict`."""
    opts = options or ImportOptions()
    if not 0 < opts.fov_deg < 180:
        raise InputError(f"--fov: must be in (0, 180) degrees, got {opts.fov_deg:g}")
    if opts.mount_spacing is not None and not (
        opts.mount_spacing > 0 and math.isfinite(opts.mount_spacing)
    ):
        raise InputError(f"--mount-spacing: must be a positive number, got {opts.mount_spacing!r}")
    free = plan.free_floor
    mounts = candidate_mounts(plan.floor, free, opts.mount_spacing)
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
            "prior_modes": [p.to_dict() for p in DEFAULT_PRIOR_MODE_COSTS],
        },
    }
    if not doc["static_occluders"]:
        del doc["static_occluders"]
    try:
        room_from_dict(doc, source=plan.source)
    except RoomError as exc:
        raise InputError(
            f"{plan.source}: the imported geometry is not a valid room ({exc.field}: {exc.reason})"
        ) from None
    return doc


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
