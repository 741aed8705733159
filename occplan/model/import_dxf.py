"""Import a DXF floor plan: the largest closed polyline (or one on a given layer) is the floor,
the other closed shapes inside it are occluders, open lines become walls of a given thickness.
"""

from __future__ import annotations

import contextlib
import math
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon
from shapely.geometry.base import BaseGeometry

from occplan.errors import InputError
from occplan.model.floor_plan import (
    METRES_PER_UNIT,
    FloorPlan,
    ImportOptions,
    clean_plan_heights,
    default_height,
    quiet_trimesh,
    room_length,
    why,
)

# DXF $INSUNITS codes that are occplan units (others with a known length are converted to metres).
_INSUNITS = {1: "in", 2: "ft", 4: "mm", 5: "cm", 6: "m"}
_DEFAULT_WALL_THICKNESS_M = 0.15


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


def _dxf_heights(path: Path) -> list[dict[str, Any]]:
    """The extruded entities of the ENTITIES section: LWPOLYLINE, POLYLINE, LINE and CIRCLE with
    a non-zero thickness (group 39), each as {kind, x, y, r, top}: the first vertex (a circle's
    centre and radius) and the top above the floor, elevation (38 for LWPOLYLINE, the z of the
    entity's point otherwise) plus the thickness (negative: extruded downwards). trimesh drops
    thickness, so it is read from the group codes (docs/import.md, "Heights")."""
    text = path.read_bytes().decode("utf-8", errors="replace")
    lines = [s.strip() for s in text.splitlines()]
    pairs = list(zip(lines[0::2], lines[1::2], strict=False))
    out: list[dict[str, Any]] = []
    in_entities = False
    cur: dict[str, Any] | None = None
    vertex = False  # reading a POLYLINE's first VERTEX

    def num(v: str) -> float | None:
        try:
            x = float(v)
        except ValueError:
            return None
        return x if math.isfinite(x) else None

    def flush() -> None:
        if cur is None:
            return
        thick, x, y = cur.get("39"), cur.get("vx", cur.get("10")), cur.get("vy", cur.get("20"))
        if not thick or x is None or y is None:
            return
        elev = (cur.get("38") if cur["kind"] == "LWPOLYLINE" else cur.get("30")) or 0.0
        top = max(elev, elev + thick)
        if top > 0:
            out.append({"kind": cur["kind"], "x": x, "y": y, "r": cur.get("40"), "top": top})

    for i, (code, value) in enumerate(pairs):
        if code == "0":
            kind = value.upper()
            if kind == "SECTION" and i + 1 < len(pairs):
                in_entities = pairs[i + 1][1].upper() == "ENTITIES"
                continue
            if not in_entities:
                continue
            if kind == "VERTEX" and cur is not None and cur["kind"] == "POLYLINE":
                vertex = "vx" not in cur
                continue
            if kind == "SEQEND":
                continue
            flush()
            vertex = False
            cur = {"kind": kind} if kind in ("LWPOLYLINE", "POLYLINE", "LINE", "CIRCLE") else None
            continue
        if cur is None:
            continue
        if vertex and code in ("10", "20"):
            key = "vx" if code == "10" else "vy"
            if key not in cur:
                cur[key] = num(value)
        elif not vertex and code in ("10", "20", "30", "38", "39", "40") and code not in cur:
            cur[code] = num(value)
    flush()
    return out


def _height_for(
    geom: BaseGeometry, records: list[dict[str, Any]], kinds: tuple[str, ...], tol: float
) -> float | None:
    """The top of the first extruded entity of one of `kinds` that draws `geom`: a polyline or
    line whose first vertex lies on its boundary, a circle whose centre is inside at its radius."""
    edge = geom.boundary if isinstance(geom, Polygon) else geom
    for rec in records:
        if rec["kind"] not in kinds:
            continue
        pt = shapely.Point(rec["x"], rec["y"])
        if rec["kind"] == "CIRCLE":
            r = rec["r"] or 0.0
            if geom.contains(pt) and abs(edge.distance(pt) - r) <= 1e-3 * r + tol:
                return float(rec["top"])
        elif edge.distance(pt) <= tol:
            return float(rec["top"])
    return None


def _layer_for(geom: BaseGeometry, records: list[tuple[str, tuple[float, float]]], tol: float):
    """The layer of the first recovered polyline whose first vertex lies on `geom`'s boundary."""
    edge = geom.boundary if isinstance(geom, Polygon) else geom
    for layer, xy in records:
        if edge.distance(shapely.Point(xy)) <= tol:
            return layer
    return "0"


def read_dxf(path: Path, opts: ImportOptions) -> FloorPlan:
    import trimesh
    from trimesh.path.entities import Text

    src = str(path)
    try:
        with quiet_trimesh():
            drawing = trimesh.load_path(str(path), file_type="dxf")
    except Exception as exc:
        raise InputError(f"{src}: not a readable DXF file ({why(exc)})") from None
    entities = [e for e in getattr(drawing, "entities", []) if not isinstance(e, Text)]
    if not entities:
        raise InputError(f"{src}: the DXF file has no lines, polylines, arcs or circles")
    vertices = np.asarray(drawing.vertices, dtype=float)[:, :2]
    notes: list[str] = []

    # Units: the units option wins; else the header's $INSUNITS; else "unit".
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
            notes.append(f"the DXF header says {header_units}; using the given units, {opts.units}")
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

    extruded = [
        rec
        | {"x": rec["x"] * factor, "y": rec["y"] * factor, "r": (rec["r"] or 0.0) * factor}
        | {"top": rec["top"] * factor}
        for rec in _dxf_heights(path)
    ]
    fallback = default_height(opts, units)
    closed: list[tuple[str, Polygon]] = []  # (layer, polygon)
    closed_tops: list[float | None] = []  # the drawing's height of each, if it has one
    walls: list[tuple[str, LineString]] = []
    wall_tops: list[float | None] = []

    def top_of(geom: BaseGeometry, kinds: tuple[str, ...]) -> float | None:
        return _height_for(geom, extruded, kinds, tol) if extruded else None

    by_layer: dict[Any, list[Any]] = {}
    for e in entities:
        if e.closed:
            pts = e.discrete(vertices)
            if len(pts) >= 4:
                poly = Polygon(pts)
                closed.append((layer_of(e.layer, poly), poly))
                closed_tops.append(top_of(poly, ("LWPOLYLINE", "POLYLINE", "CIRCLE")))
        else:
            by_layer.setdefault(e.layer, []).append(e)
    for layer, group in by_layer.items():
        sub = trimesh.path.Path2D(entities=[e.copy() for e in group], vertices=vertices.copy())
        for pts in sub.discrete:
            if len(pts) >= 4:
                poly = Polygon(pts)
                closed.append((layer_of(layer, poly), poly))
                closed_tops.append(top_of(poly, ("LINE", "LWPOLYLINE", "POLYLINE")))
        for i in sub.dangling:
            pts = sub.entities[i].discrete(sub.vertices)
            if len(pts) >= 2:
                line = LineString(pts)
                if line.length > 0:
                    walls.append((layer_of(layer, line), line))
                    wall_tops.append(top_of(line, ("LINE", "LWPOLYLINE", "POLYLINE")))

    keep = [shapely.make_valid(p).area > 0 for _, p in closed]
    closed = [it for it, k in zip(closed, keep, strict=True) if k]
    closed_tops = [t for t, k in zip(closed_tops, keep, strict=True) if k]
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
    heights: list[float] = []
    counts: dict[str, int] = {}
    for i, (ly, p) in enumerate(closed):
        if i == outline_index or not wanted(ly):
            continue
        g = shapely.make_valid(p)
        if shapely.intersection(g, floor_geom).area < 0.5 * g.area:
            continue  # not inside the outline (a title-block frame, a neighbouring room)
        counts[ly] = counts.get(ly, 0) + 1
        occluders.append((f"{ly} {counts[ly]}", g))
        top = closed_tops[i]
        heights.append(fallback if top is None else top)
    chosen = [k for k, (ly, _) in enumerate(walls) if wanted(ly)]
    chosen_walls = [walls[k] for k in chosen]
    if chosen_walls:
        if opts.wall_thickness is not None:
            thickness = room_length(opts.wall_thickness, "wall_thickness", units, factor)
        elif units in METRES_PER_UNIT:
            thickness = _DEFAULT_WALL_THICKNESS_M / METRES_PER_UNIT[units]
        else:
            thickness = 0.01 * float(np.ptp(np.asarray(outline.exterior.coords), axis=0).max())
        for k, (ly, w) in enumerate(chosen_walls):
            poly = w.buffer(thickness / 2, cap_style="square", join_style="mitre")
            occluders.append((f"wall {k + 1}" if ly == "0" else f"{ly} wall {k + 1}", poly))
            wall_top = wall_tops[chosen[k]]
            # a wall line without thickness: floor to ceiling
            heights.append(math.inf if wall_top is None else wall_top)
        notes.append(
            f"buffered {len(chosen_walls)} open line(s) into walls {thickness:.3g} {units} thick"
        )
    floor, occ, more, tops = clean_plan_heights(floor_geom, occluders, src, heights=heights)
    notes = [f"outline: the largest closed polyline on layer {outline_layer!r}"] + notes + more
    if units == "unit" and code in (None, 0):
        notes.append("the DXF header states no units ($INSUNITS); coordinates kept as 'unit'")
    return FloorPlan(floor, tuple(occ), units, src, "dxf", tuple(notes), tuple(tops), factor)
