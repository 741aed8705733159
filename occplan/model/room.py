"""The room: floor plan, static occluders, candidate camera mounts, crowd and costs (format occplan-room/1).

A `Room` is immutable and holds shapely geometry. `load_room` reads TOML or JSON; every problem raises
`RoomError(file, field_path, reason)`, which the CLI prints as one line with exit code 2.
"""

from __future__ import annotations

import difflib
import hashlib
import json
import math
import re
import tomllib
from dataclasses import dataclass, field, fields, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Point, Polygon
from shapely.validation import explain_validity

from occplan.errors import RoomError
from occplan.prior_spec import PriorMode, PriorSpec

FORMAT = "occplan-room/1"
UNITS = ("m", "cm", "mm", "ft", "in", "unit")
PRIOR_MODE_KINDS = ("none", "visual-hull", "sensors", "perfect")
MAX_MAGNITUDE = 1e12  # any number in a room file
MAX_COORDINATE = 1e9  # coordinates: keeps areas and shapely's arithmetic far from overflow
MAX_CROWD = 100_000  # people in a crowd


@dataclass(frozen=True)
class CameraModel:
    """Per-camera optics and noise (paper eqs. 1-2, section 5 values by default)."""

    fov_deg: float = 90.0
    image_width_px: float = 640.0
    sigma_pos: float = 1.0
    sigma_theta: float = 0.01
    sigma_read_px: float = 2.0
    max_range: float = 0.0  # 0 = unlimited
    cost: float = 1.0
    p_detect: float = 1.0  # beyond the paper (end of 4.3): P(detect | clear view)

    @property
    def focal_px(self) -> float:
        """f = (image_width_px / 2) / tan(fov / 2), in pixels."""
        return (self.image_width_px / 2.0) / math.tan(math.radians(self.fov_deg) / 2.0)


@dataclass(frozen=True)
class Mount:
    """A candidate camera position: where it is, where it looks (radians, CCW from +x) and its model."""

    id: str
    position: tuple[float, float]
    heading: float
    model: CameraModel


@dataclass(frozen=True)
class StaticOccluder:
    name: str
    polygon: Polygon


@dataclass(frozen=True)
class Crowd:
    """The moving occluders (people): design count M, cylinder diameter D, speed and motion noise.

    `speed` is the distance moved per time step: the room file states it per second and the loader
    multiplies by `time_step_s`. `motion_noise` is the noise std per step, as in the file.
    """

    count: int = 40
    diameter: float = 3.33
    speed: float = 1.0
    motion_noise: float = 0.33


@dataclass(frozen=True)
class TargetMotion:
    """The tracked object's random-waypoint motion: distance per time step (the file's per-second
    speed times `time_step_s`) and noise std per step."""

    speed: float = 1.0
    motion_noise: float = 0.33


@dataclass(frozen=True)
class PriorModeCost:
    """Cost of obtaining occluder priors one way (`spec`): a fixed cost plus a cost per installed
    camera. The room file's `sensors` mode with `sigma_v = S` is `PriorSpec.sensors(S)`."""

    spec: PriorSpec
    cost: float = 0.0
    cost_per_camera: float = 0.0

    @property
    def mode(self) -> str:
        """The mode as the room file spells it (one of PRIOR_MODE_KINDS: `sensors`, not `sigma-v`)."""
        return "sensors" if self.spec.mode is PriorMode.SIGMA_V else self.spec.mode.value

    @property
    def sigma_v(self) -> float | None:
        return self.spec.sigma_v

    def to_dict(self) -> dict[str, Any]:
        """The `[[costs.prior_modes]]` entry of a room file (unset fields left out)."""
        fields = (
            ("mode", self.mode),
            ("cost", self.cost),
            ("cost_per_camera", self.cost_per_camera),
            ("sigma_v", self.sigma_v),
        )
        return {k: v for k, v in fields if v is not None}


DEFAULT_PRIOR_MODE_COSTS: tuple[PriorModeCost, ...] = (
    PriorModeCost(PriorSpec(PriorMode.NONE), 0.0, 0.0),
    PriorModeCost(PriorSpec(PriorMode.VISUAL_HULL), 0.0, 0.05),
    PriorModeCost(PriorSpec.sensors(8.0), 2.0, 0.0),
    PriorModeCost(PriorSpec(PriorMode.PERFECT), 20.0, 0.0),
)


@dataclass(frozen=True)
class Costs:
    currency: str = "unit"
    prior_modes: tuple[PriorModeCost, ...] = DEFAULT_PRIOR_MODE_COSTS


@dataclass(frozen=True)
class Room:
    """Everything a facility engineer states about a room. Geometry in the room's own units."""

    name: str
    outline: Polygon
    static_occluders: tuple[StaticOccluder, ...]
    mounts: tuple[Mount, ...]
    camera_model: CameraModel = CameraModel()
    camera_sets: dict[str, tuple[str, ...]] = field(default_factory=dict)
    crowd: Crowd = Crowd()
    target: TargetMotion = TargetMotion()
    costs: Costs = Costs()
    units: str = "unit"
    time_step_s: float = 1.0
    source: str = "<dict>"

    def __hash__(self) -> int:  # geometry is not hashable by value; the content hash is
        return hash(self.content_hash)

    @cached_property
    def occluder_union(self) -> shapely.Geometry:
        """Union of the static occluders, clipped to the floor (overlapping occluders merged)."""
        if not self.static_occluders:
            return Polygon()
        merged = shapely.union_all([o.polygon for o in self.static_occluders])
        return shapely.intersection(merged, self.outline)

    @cached_property
    def free_floor(self) -> shapely.Geometry:
        """The floor where people can stand: outline minus static occluders."""
        return (
            shapely.difference(self.outline, self.occluder_union)
            if self.static_occluders
            else self.outline
        )

    @cached_property
    def free_centroid(self) -> np.ndarray:
        """Centroid of the free floor (the 'room centre' of RMSE_max on non-convex floors)."""
        c = self.free_floor.centroid
        return np.array([c.x, c.y])

    @property
    def mount_ids(self) -> tuple[str, ...]:
        return tuple(m.id for m in self.mounts)

    def mount(self, mount_id: str) -> Mount:
        for m in self.mounts:
            if m.id == mount_id:
                return m
        raise KeyError(mount_id)

    @cached_property
    def content_hash(self) -> str:
        """SHA-256 of everything that determines a simulation in this room (not its name or file path)."""
        return hashlib.sha256(
            json.dumps(self.to_dict(include_meta=False), sort_keys=True).encode()
        ).hexdigest()

    def to_dict(self, include_meta: bool = True) -> dict[str, Any]:
        """The room as a plain dict in the file format (round-trips through `room_from_dict`)."""

        def model_dict(m: CameraModel) -> dict[str, float]:
            return {f.name: getattr(m, f.name) for f in fields(CameraModel)}

        base = model_dict(self.camera_model)
        d: dict[str, Any] = {
            "format": FORMAT,
            "units": self.units,
            "time_step_s": self.time_step_s,
            "floor": {"outline": _coords(self.outline)},
            "static_occluders": [
                {"name": o.name, "polygon": _coords(o.polygon)} for o in self.static_occluders
            ],
            "camera_model": base,
            "mounts": [],
            "camera_sets": [{"id": k, "mounts": list(v)} for k, v in self.camera_sets.items()],
            "crowd": {f.name: getattr(self.crowd, f.name) for f in fields(Crowd)},
            "target": {f.name: getattr(self.target, f.name) for f in fields(TargetMotion)},
        }
        for part in ("crowd", "target"):  # the file states speeds per second
            d[part]["speed"] = _per_second(d[part]["speed"], self.time_step_s)
        for m in self.mounts:
            md: dict[str, Any] = {
                "id": m.id,
                "position": list(m.position),
                "heading_deg": math.degrees(m.heading),
            }
            for k, v in model_dict(m.model).items():
                if v != base[k]:
                    md[k] = v
            d["mounts"].append(md)
        if include_meta:
            d["name"] = self.name
            d["costs"] = {
                "currency": self.costs.currency,
                "prior_modes": [p.to_dict() for p in self.costs.prior_modes],
            }
        return d

    def with_crowd(self, **changes: Any) -> Room:
        return replace(self, crowd=replace(self.crowd, **changes))


def _per_second(step_speed: float, time_step_s: float) -> float:
    """Inverse of the loader's per-second -> per-step conversion, rounded so files round-trip."""
    return float(f"{step_speed / time_step_s:.12g}")


def _coords(poly: Polygon) -> list[list[float]]:
    return [[float(x), float(y)] for x, y in list(poly.exterior.coords)[:-1]]


# ---------------------------------------------------------------------------------------------
# Loading and validation
# ---------------------------------------------------------------------------------------------

_TOP_KEYS = {
    "format",
    "name",
    "units",
    "time_step_s",
    "floor",
    "static_occluders",
    "camera_model",
    "mounts",
    "camera_sets",
    "crowd",
    "target",
    "costs",
}
_MODEL_KEYS = {f.name for f in fields(CameraModel)}
_MOUNT_KEYS = {"id", "position", "aim_at", "heading_deg"} | _MODEL_KEYS
_OCCLUDER_KEYS = {"name", "polygon", "center", "radius"}
_CROWD_KEYS = {f.name for f in fields(Crowd)}
_TARGET_KEYS = {f.name for f in fields(TargetMotion)}
_COST_KEYS = {"currency", "prior_modes"}
_PRIOR_COST_KEYS = {"mode", "cost", "cost_per_camera", "sigma_v"}


class _Reader:
    """Typed access to a parsed document that reports errors with the field path."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, path: str, reason: str) -> RoomError:
        return RoomError(self.source, path, reason)

    def table(self, value: Any, path: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(path, f"expected a table, got {_type_name(value)}")
        return value

    def keys(self, table: dict[str, Any], allowed: set[str], path: str) -> None:
        for key in table:
            if key not in allowed:
                key = str(key)
                close = difflib.get_close_matches(key, sorted(allowed), n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                if not close and path and "." not in path and "[" not in path and key in _TOP_KEYS:
                    hint = (
                        f" ('{key}' is a top-level key: in TOML, write it before the first"
                        " [table] header, or as [[...]] blocks)"
                    )
                raise self.fail(_join(path, key), f"unknown key{hint}")

    def required(self, table: dict[str, Any], key: str, path: str) -> Any:
        if key not in table:
            raise self.fail(_join(path, key), "missing required key")
        return table[key]

    def number(
        self,
        value: Any,
        path: str,
        *,
        minimum: float | None = None,
        positive: bool = False,
        integer: bool = False,
        limit: float = MAX_MAGNITUDE,
    ) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(path, f"expected a number, got {_type_name(value)}")
        if integer and not (isinstance(value, int) or float(value).is_integer()):
            raise self.fail(path, f"expected an integer, got {value!r}")
        try:
            v = float(value)
        except OverflowError:  # a TOML / JSON integer beyond float range
            raise self.fail(path, f"must be at most {MAX_MAGNITUDE:g} in magnitude") from None
        if not math.isfinite(v):
            raise self.fail(path, f"must be a finite number, got {value!r}")
        if abs(v) > limit:
            raise self.fail(path, f"must be at most {limit:g} in magnitude, got {value!r}")
        if positive and v <= 0:
            raise self.fail(path, f"must be positive, got {value!r}")
        if minimum is not None and v < minimum:
            what = "negative" if minimum == 0 else f"below {minimum:g}"
            raise self.fail(path, f"must not be {what}, got {value!r}")
        return v

    def string(self, value: Any, path: str) -> str:
        if not isinstance(value, str):
            raise self.fail(path, f"expected a string, got {_type_name(value)}")
        if not value.strip():
            raise self.fail(path, "must not be empty")
        return value

    def point(self, value: Any, path: str) -> tuple[float, float]:
        if not isinstance(value, list | tuple) or len(value) != 2:
            raise self.fail(path, "expected a point [x, y]")
        return (
            self.number(value[0], f"{path}[0]", limit=MAX_COORDINATE),
            self.number(value[1], f"{path}[1]", limit=MAX_COORDINATE),
        )

    def polygon(self, value: Any, path: str) -> Polygon:
        if not isinstance(value, list | tuple):
            raise self.fail(path, f"expected a list of [x, y] points, got {_type_name(value)}")
        pts = [self.point(p, f"{path}[{i}]") for i, p in enumerate(value)]
        if len(pts) >= 2 and pts[0] == pts[-1]:
            pts = pts[:-1]  # an explicitly closed ring
        if len(pts) < 3:
            raise self.fail(path, f"a polygon needs at least 3 vertices, got {len(pts)}")
        poly = Polygon(pts)
        if poly.convex_hull.area <= 0:
            raise self.fail(path, "polygon has zero area (all its vertices lie on one line)")
        if not poly.is_valid:
            raise self.fail(path, _validity_reason(poly))
        if poly.area <= 0:
            raise self.fail(path, "polygon has zero area")
        return shapely.normalize(poly)


def _validity_reason(poly: Polygon) -> str:
    """Why a polygon is not simple, in words (shapely says e.g. 'Self-intersection[0.5 0.5]')."""
    why = explain_validity(poly)
    m = re.match(r"(Ring )?Self-intersection\[([-0-9.e+]+) ([-0-9.e+]+)\]", why)
    if m:
        return f"polygon crosses or touches itself near ({float(m[2]):g}, {float(m[3]):g})"
    return f"polygon is not simple ({why})"


def _canonical_heading(radians: float) -> float:
    """A heading with its degrees rounded to 12 significant digits and wrapped to (-180, 180], so
    that writing it in degrees (`Room.to_dict`) and reading it back gives the same float (and the same
    content hash). The rounding moves a heading by at most ~1e-11 rad."""

    def snap(deg: float) -> float:
        return float(f"{deg:.12g}") + 0.0  # + 0.0 turns -0.0 into 0.0

    d = math.fmod(snap(math.degrees(radians)), 360.0)  # fmod is exact
    if d > 180.0:
        d -= 360.0
    elif d <= -180.0:
        d += 360.0
    return math.radians(snap(d))


def _list_hint(value: Any, key: str) -> str:
    """For a table where a list of tables belongs: the TOML spelling of the list."""
    return f" (in TOML, write one [[{key}]] block per entry)" if isinstance(value, dict) else ""


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _type_name(value: Any) -> str:
    return {
        dict: "a table",
        list: "a list",
        str: "a string",
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        type(None): "null",
    }.get(type(value), type(value).__name__)


def load_room(path: str | Path) -> Room:
    """Read a room file (TOML, or JSON by extension or content) and validate it."""
    p = Path(path)
    source = str(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise RoomError(source, "", "file not found") from None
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
    r = _Reader(source)
    doc = r.table(data, "(document)")
    r.keys(doc, _TOP_KEYS, "")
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

    model = _read_model(r, doc.get("camera_model", {}), "camera_model", CameraModel())

    mounts_raw = r.required(doc, "mounts", "")
    if not isinstance(mounts_raw, list) or not mounts_raw:
        raise r.fail(
            "mounts", f"expected a non-empty list of mounts{_list_hint(mounts_raw, 'mounts')}"
        )
    mounts: list[Mount] = []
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
        if not occ_core.is_empty and occ_core.contains(pt):
            raise r.fail(
                f"{path}.position", f"mount {mid!r} at {list(pos)} is inside a static occluder"
            )
        has_aim, has_heading = "aim_at" in m, "heading_deg" in m
        if has_aim == has_heading:
            raise r.fail(path, "give exactly one of 'aim_at' and 'heading_deg'")
        if has_aim:
            aim = r.point(m["aim_at"], f"{path}.aim_at")
            if math.hypot(aim[0] - pos[0], aim[1] - pos[1]) <= tol:
                raise r.fail(f"{path}.aim_at", "aim_at equals the mount position")
            heading = math.atan2(aim[1] - pos[1], aim[0] - pos[0])
        else:
            heading = math.radians(r.number(m["heading_deg"], f"{path}.heading_deg"))
        overrides = {k: v for k, v in m.items() if k in _MODEL_KEYS}
        heading = _canonical_heading(heading)
        mounts.append(Mount(mid, pos, heading, _read_model(r, overrides, path, model)))

    camera_sets: dict[str, tuple[str, ...]] = {}
    sets_raw = doc.get("camera_sets", [])
    if not isinstance(sets_raw, list):
        raise r.fail(
            "camera_sets",
            f"expected a list, got {_type_name(sets_raw)}{_list_hint(sets_raw, 'camera_sets')}",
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
                f"camera set id {sid!r} reads as a --cameras count, list or 'all'; rename it",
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
    costs = _read_costs(r, doc.get("costs", {}))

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
    )


def _read_occluders(r: _Reader, raw: Any, outline: Polygon) -> list[StaticOccluder]:
    if not isinstance(raw, list):
        raise r.fail(
            "static_occluders",
            f"expected a list, got {_type_name(raw)}{_list_hint(raw, 'static_occluders')}",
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
        out.append(StaticOccluder(name, poly))
    return out


def _read_model(r: _Reader, raw: Any, path: str, base: CameraModel) -> CameraModel:
    t = r.table(raw, path)
    r.keys(
        t,
        _MODEL_KEYS
        | ({"id", "position", "aim_at", "heading_deg"} if path.startswith("mounts") else set()),
        path,
    )
    vals: dict[str, float] = {}
    for k, v in t.items():
        if k not in _MODEL_KEYS:
            continue
        fp = _join(path, k)
        if k == "fov_deg":
            x = r.number(v, fp)
            if not 0 < x < 180:
                raise r.fail(fp, f"must be in (0, 180) degrees, got {v!r}")
        elif k == "image_width_px":
            x = r.number(v, fp, positive=True)
        elif k == "p_detect":
            x = r.number(v, fp)
            if not 0 < x <= 1:
                raise r.fail(fp, f"must be in (0, 1], got {v!r}")
        else:
            x = r.number(v, fp, minimum=0.0)
        vals[k] = x
    return replace(base, **vals)


def _read_simple(r: _Reader, raw: Any, path: str, base: Any, allowed: set[str]) -> Any:
    t = r.table(raw, path)
    r.keys(t, allowed, path)
    vals: dict[str, float] = {}
    for k, v in t.items():
        fp = _join(path, k)
        if k == "count":
            vals[k] = int(r.number(v, fp, minimum=0.0, integer=True, limit=MAX_CROWD))
        elif k == "diameter":
            vals[k] = r.number(v, fp, positive=True)
        else:
            vals[k] = r.number(v, fp, minimum=0.0)
    return replace(base, **vals)


def _read_costs(r: _Reader, raw: Any) -> Costs:
    t = r.table(raw, "costs")
    r.keys(t, _COST_KEYS, "costs")
    currency = r.string(t.get("currency", "unit"), "costs.currency")
    if "prior_modes" not in t:
        return Costs(currency=currency)
    modes_raw = t["prior_modes"]
    if not isinstance(modes_raw, list):
        raise r.fail("costs.prior_modes", f"expected a list, got {_type_name(modes_raw)}")
    modes: list[PriorModeCost] = []
    for i, p_raw in enumerate(modes_raw):
        path = f"costs.prior_modes[{i}]"
        p = r.table(p_raw, path)
        r.keys(p, _PRIOR_COST_KEYS, path)
        mode = r.string(r.required(p, "mode", path), f"{path}.mode")
        if mode not in PRIOR_MODE_KINDS:
            close = difflib.get_close_matches(str(mode), PRIOR_MODE_KINDS, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise r.fail(
                f"{path}.mode",
                f"unknown mode {mode!r}; use one of {', '.join(PRIOR_MODE_KINDS)}{hint}",
            )
        cost = r.number(p.get("cost", 0.0), f"{path}.cost", minimum=0.0)
        per_cam = r.number(p.get("cost_per_camera", 0.0), f"{path}.cost_per_camera", minimum=0.0)
        if mode == "sensors":
            sigma_v = r.number(r.required(p, "sigma_v", path), f"{path}.sigma_v", positive=True)
            spec = PriorSpec.sensors(sigma_v)
        elif "sigma_v" in p:
            raise r.fail(f"{path}.sigma_v", "only a 'sensors' mode takes sigma_v")
        else:
            spec = PriorSpec(PriorMode(mode))
        modes.append(PriorModeCost(spec, cost, per_cam))
    return Costs(currency=currency, prior_modes=tuple(modes))


# ---------------------------------------------------------------------------------------------
# Choosing cameras: --cameras SET | N | id,id,...
# ---------------------------------------------------------------------------------------------


def select_mounts(room: Room, spec: str | int | None) -> tuple[Mount, ...]:
    """Resolve a `--cameras` value: a camera-set id, a count N, or a comma list of mount ids.

    A count N picks the room's camera set of that size when one exists (the first such set in file
    order), otherwise N mounts spread evenly along the outline (by arc length of their projection).
    `None` means all mounts.
    """
    from occplan.errors import InputError

    if spec is None or (isinstance(spec, str) and spec.strip() in ("", "all")):
        return room.mounts
    if isinstance(spec, str) and spec in room.camera_sets:
        return tuple(room.mount(m) for m in room.camera_sets[spec])
    if isinstance(spec, int) or (isinstance(spec, str) and spec.strip().isdigit()):
        n = int(spec)
        if not 1 <= n <= len(room.mounts):
            raise InputError(
                f"--cameras: {n} cameras asked for, the room has {len(room.mounts)} mounts"
            )
        for set_ids in room.camera_sets.values():
            if len(set_ids) == n:
                return tuple(room.mount(m) for m in set_ids)
        return evenly_spaced_mounts(room, n)
    ids = [s.strip() for s in str(spec).split(",") if s.strip()]
    out = []
    for mid in ids:
        if mid not in room.mount_ids:
            known = sorted(room.mount_ids) + sorted(room.camera_sets)
            close = difflib.get_close_matches(mid, known, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise InputError(
                f"--cameras: {mid!r} is neither a camera set nor a mount of {room.source}{hint}"
            )
        out.append(room.mount(mid))
    if len(set(ids)) != len(ids):
        raise InputError("--cameras: a mount is listed twice")
    return tuple(out)


def evenly_spaced_mounts(room: Room, n: int) -> tuple[Mount, ...]:
    """N mounts spread evenly along the outline: order mounts by the arc length of their projection on
    the outline and take every (len/N)-th, starting at the first; returned in the room's mount order."""
    ring = room.outline.exterior
    s = np.array([ring.project(Point(m.position)) for m in room.mounts])
    order = np.argsort(s, kind="stable")
    k = len(order)
    picks = sorted(int(order[int(math.floor(i * k / n))]) for i in range(n))
    return tuple(room.mounts[i] for i in picks)  # in the room's mount order


def room_summary(room: Room) -> str:
    """One line about a room: name, floor area (free area when occluders take part), mounts,
    static occluders and camera sets."""
    u = "unit" if room.units == "unit" else room.units
    area = f"{room.outline.area:.6g} {u}²"
    if room.static_occluders:
        area += f" ({room.free_floor.area:.6g} free)"
    n_occ = len(room.static_occluders)
    parts = [
        f"{room.name!r}",
        f"floor {area}",
        f"{len(room.mounts)} mounts",
        f"{n_occ} static occluder{'s' if n_occ != 1 else ''}",
        f"{len(room.camera_sets)} camera set{'s' if len(room.camera_sets) != 1 else ''}",
    ]
    return ", ".join(parts)
