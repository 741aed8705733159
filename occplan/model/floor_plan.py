"""The floor plan every importer produces, and its repair (`clean_plan`): a floor polygon and named
occluder polygons inside it, in the file's units (docs/import.md).
"""

from __future__ import annotations

import contextlib
import logging
import math
import re
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry
from shapely.geometry.polygon import orient

from occplan.errors import InputError, ParameterError

METRES_PER_UNIT = {"m": 1.0, "cm": 0.01, "mm": 0.001, "ft": 0.3048, "in": 0.0254}
#: Most candidate mounts an import writes: the planner screens subsets of them (docs/import.md).
MAX_MOUNTS = 2000
_LENGTH = re.compile(r"^\s*([-+]?[0-9.]+(?:[eE][-+]?[0-9]+)?)\s*([A-Za-z]+)\s*$")


def parse_length(value: float | str, parameter: str) -> tuple[float, str | None]:
    """A length option: a bare number (unit None: the option's own unit) or a number followed by
    one of METRES_PER_UNIT's units (`3m`, `3000mm`, `300cm`, `10ft`, `120in`)."""
    if isinstance(value, int | float):
        return float(value), None
    text = str(value).strip()
    try:
        return float(text), None
    except ValueError:
        pass
    m = _LENGTH.match(text)
    unit = m.group(2).lower() if m else None
    if m is None or unit not in METRES_PER_UNIT:
        raise ParameterError(
            parameter,
            f"{text!r} is not a length; give a number or a number with a unit "
            f"({', '.join(METRES_PER_UNIT)}), e.g. 3m or 3000mm",
        )
    try:
        return float(m.group(1)), unit
    except ValueError:
        raise ParameterError(parameter, f"{text!r} is not a length") from None


def length_in_metres(value: float | str | None, parameter: str) -> float | None:
    """A length option whose bare number is metres (heights), in metres."""
    if value is None:
        return None
    v, unit = parse_length(value, parameter)
    return v if unit is None else v * METRES_PER_UNIT[unit]


def room_length(
    value: float | str | None, parameter: str, units: str, bare_factor: float = 1.0
) -> float | None:
    """A length option whose bare number is in the drawing's units (times `bare_factor`), in the
    room's `units`; a length with a unit on a unitless ('unit') drawing is refused."""
    if value is None:
        return None
    v, unit = parse_length(value, parameter)
    if unit is None:
        return v * bare_factor
    if units not in METRES_PER_UNIT:
        raise ParameterError(
            parameter,
            f"the drawing states no units, so {value!r} cannot be placed on it; give a bare "
            "number in the drawing's units, or state the drawing's units",
        )
    return v * METRES_PER_UNIT[unit] / METRES_PER_UNIT[units]


@dataclass(frozen=True)
class ImportOptions:
    """What `occplan import` takes besides the file (None = the documented default)."""

    name: str | None = None
    units: str | None = None  # units of the file's coordinates; overrides what the file states
    outline_layer: str | None = None  # DXF
    occluder_layers: tuple[str, ...] = ()  # DXF; () = every layer
    wall_thickness: float | str | None = None  # DXF: file units, or a length such as "15cm"
    height: float = 1.5  # mesh: cut height above the mesh's lowest point, metres
    up: str = "auto"  # mesh: "z", "y" or "auto" (y for glTF/GLB, z otherwise)
    # room units, or a length such as "3m"; None = mounts at the outline's corners
    mount_spacing: float | str | None = None
    fov_deg: float = 90.0
    camera_height: float | None = None  # metres (room units if unitless); None = a 2-D room
    occluder_height: float | None = None  # metres; occluders without a height of their own


def check_height_options(opts: ImportOptions) -> None:
    """The height options: finite and positive; an occluder height only with a camera height."""
    for name in ("camera_height", "occluder_height"):
        v = getattr(opts, name)
        if v is not None and not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise ParameterError(name, f"must be a positive number of metres, got {v!r}")
    if opts.occluder_height is not None and opts.camera_height is None:
        raise ParameterError(
            "occluder_height",
            "needs a camera height: without one the room is the paper's flat 2-D model",
        )


def in_units(metres: float, units: str) -> float:
    """A length given in metres in a room's units (abstract units: the number itself)."""
    per = METRES_PER_UNIT.get(units)
    return metres / per if per else metres


def default_height(opts: ImportOptions, units: str) -> float:
    """The height of an occluder the file gives none: the occluder-height option (metres, in the
    plan's units) or, without it, a wall (math.inf: floor to ceiling)."""
    if opts.occluder_height is None:
        return math.inf
    return in_units(opts.occluder_height, units)


@dataclass(frozen=True)
class FloorPlan:
    """A cleaned plan: the floor polygon and named occluders inside it, in `units`."""

    floor: Polygon
    occluders: tuple[tuple[str, Polygon], ...]
    units: str
    source: str
    kind: str  # "dxf", "mesh" or "geojson"
    notes: tuple[str, ...] = field(default=())
    # the top of each occluder above the floor, in `units`, parallel to `occluders`; math.inf is a
    # wall (floor to ceiling); () = every occluder a wall
    heights: tuple[float, ...] = field(default=())
    # room coordinates = the drawing's coordinates times `scale` (no shift: the origin is kept)
    scale: float = 1.0

    def height_of(self, i: int) -> float:
        return self.heights[i] if self.heights else math.inf

    @property
    def free_floor(self) -> BaseGeometry:
        if not self.occluders:
            return self.floor
        return shapely.difference(self.floor, shapely.union_all([p for _, p in self.occluders]))


def polygons(geom: BaseGeometry | None) -> list[Polygon]:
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
            out += polygons(g)
    return out


def fill(poly: Polygon) -> Polygon:
    return Polygon(poly.exterior)


def clean_plan(
    floor: BaseGeometry,
    occluders: Sequence[tuple[str, BaseGeometry]],
    source: str,
    *,
    rename: str | None = None,
    heights: Sequence[float] | None = None,
) -> tuple[Polygon, list[tuple[str, Polygon]], list[str]]:
    """Repair a raw plan: the floor as one simple polygon (its holes become occluders) and the
    occluders valid, hole-free, merged where they touch or overlap, clipped to the floor, with
    tiny segments simplified away and slivers dropped. Returns (floor, occluders, notes).

    With `heights` (one per input occluder, math.inf = a wall), each returned occluder's name is
    paired with the tallest input it overlaps (holes in the floor are walls): use
    `clean_plan_heights` to get them."""
    return clean_plan_heights(floor, occluders, source, rename=rename, heights=heights)[:3]


def clean_plan_heights(
    floor: BaseGeometry,
    occluders: Sequence[tuple[str, BaseGeometry]],
    source: str,
    *,
    rename: str | None = None,
    heights: Sequence[float] | None = None,
) -> tuple[Polygon, list[tuple[str, Polygon]], list[str], list[float]]:
    """`clean_plan` that also returns each cleaned occluder's height: merged occluders take the
    tallest of the inputs they overlap (a wall among them makes a wall)."""
    notes: list[str] = []
    given = list(heights) if heights is not None else [math.inf] * len(occluders)
    parts = polygons(shapely.make_valid(floor))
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

    main = max(polygons(shapely.make_valid(shapely.set_precision(main, grid))), key=area)
    items: list[tuple[str, BaseGeometry]] = list(occluders)
    items += [(f"hole {i + 1}", Polygon(r)) for i, r in enumerate(main.interiors)]
    given += [math.inf] * len(main.interiors)
    outline = fill(main).simplify(length_tol, preserve_topology=True)
    outline = max(polygons(shapely.make_valid(outline)), key=area)
    outline = _start_low_left(orient(fill(outline), sign=1.0))

    named: list[tuple[str, Polygon]] = []
    named_h: list[float] = []
    for (name, geom), h in zip(items, given, strict=True):
        geom = shapely.set_precision(shapely.make_valid(geom), grid)
        parts_ = [(name, fill(g)) for g in polygons(shapely.make_valid(geom))]
        named += parts_
        named_h += [h] * len(parts_)
    result: list[tuple[str, Polygon]] = []
    tops: list[float] = []
    if named:
        merged = shapely.intersection(shapely.union_all([g for _, g in named]), outline)
        cands: list[Polygon] = []
        for g in polygons(merged):
            g = fill(g).simplify(length_tol, preserve_topology=True)
            cands += polygons(shapely.intersection(shapely.make_valid(g), outline))
        inputs = np.array([g for _, g in named], dtype=object)
        dropped = 0
        for g in cands:
            g = fill(g)
            if g.area < min_area or 2 * g.area / g.length < width_tol:
                dropped += 1
                continue
            overlap = shapely.area(shapely.intersection(inputs, g)) > 0
            names = list(
                dict.fromkeys(n for (n, _), hit in zip(named, overlap, strict=True) if hit)
            )
            result.append((_merged_name(names), shapely.normalize(g)))
            hits = [h for h, hit in zip(named_h, overlap, strict=True) if hit]
            tops.append(max(hits) if hits else math.inf)
        if dropped:
            notes.append(f"dropped {dropped} sliver occluder(s) (thinner than {width_tol:.3g})")
    order = sorted(
        range(len(result)), key=lambda i: (result[i][1].bounds[1], result[i][1].bounds[0])
    )
    result = [result[i] for i in order]
    tops = [tops[i] for i in order]
    if rename:
        result = [(f"{rename} {i + 1}", g) for i, (_, g) in enumerate(result)]
    else:
        result = _unique_names(result)
    if result:
        covered = shapely.union_all([g for _, g in result]).area
        if covered >= outline.area * (1 - 1e-9):
            raise InputError(f"{source}: the occluders cover the whole floor")
    return outline, result, notes, tops


def _start_low_left(poly: Polygon) -> Polygon:
    """The same ring, starting at its lowest (then leftmost) vertex, so mount m1 is there."""
    xy = np.asarray(poly.exterior.coords)[:-1]
    k = int(np.lexsort((xy[:, 0], xy[:, 1]))[0])
    return Polygon(np.roll(xy, -k, axis=0))


def area(g: BaseGeometry) -> float:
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


@contextlib.contextmanager
def quiet_trimesh() -> Iterator[None]:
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


def why(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    msg = f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__
    return msg if len(msg) <= 120 else msg[:117] + "..."
