"""The room's schema (format occplan-room/1): floor plan, static occluders, candidate camera mounts,
crowd, target motion and costs, as immutable dataclasses holding shapely geometry.

`occplan.model.room_loader` reads and validates a file into a `Room`; `Room.to_dict` writes it back.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields, replace
from functools import cached_property
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Polygon

from occplan.model.costs import Costs
from occplan.model.requirements import DEFAULT_DORI_PROBABILITY, Requirements, Zone

FORMAT = "occplan-room/1"
UNITS = ("m", "cm", "mm", "ft", "in", "unit")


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
    # Mounting height (issue 13, docs/geometry.md). None: the paper's flat 2-D model.
    height: float | None = None  # camera above the floor
    tilt_deg: float = 0.0  # optical axis below horizontal
    image_height_px: float | None = None  # None: 9/16 of image_width_px
    # The catalogue (issue 14): the entry's id and what to buy; "" for the room's default model.
    model_id: str = ""
    name: str = ""

    @property
    def focal_px(self) -> float:
        """f = (image_width_px / 2) / tan(fov / 2), in pixels."""
        return (self.image_width_px / 2.0) / math.tan(math.radians(self.fov_deg) / 2.0)

    @property
    def vfov_deg(self) -> float:
        """Vertical field of view 2 atan(image_height_px / 2f) (image height 9/16 of the width when
        not given); the 2-D model (no height) ignores it."""
        ih = (
            self.image_height_px
            if self.image_height_px is not None
            else self.image_width_px * 9 / 16
        )
        return math.degrees(2.0 * math.atan(ih / (2.0 * self.focal_px)))


@dataclass(frozen=True)
class MountOption:
    """One way to fit a mount (issue 14): a catalogue model (with this option's height) and an aim.
    `label` names it inside the mount (e.g. ``wide-1080p/h3/90``)."""

    label: str
    heading: float
    model: CameraModel


@dataclass(frozen=True)
class Mount:
    """A candidate camera position: where it is, where it looks (radians, CCW from +x) and its model.

    `options`: the (model x aim x height) choices the file lists for this mount (issue 14); empty
    when the mount has one fixed fit (its `heading` and `model`, which are also its first option's).
    `site`: for a mount that stands for one option of a physical mount (`occplan.model.options`),
    the physical mount's id; "" for a physical mount."""

    id: str
    position: tuple[float, float]
    heading: float
    model: CameraModel
    options: tuple[MountOption, ...] = ()
    site: str = ""

    @property
    def site_id(self) -> str:
        """The physical mount this camera hangs on (its own id unless it stands for an option)."""
        return self.site or self.id


@dataclass(frozen=True)
class StaticOccluder:
    """A static occluder: its floor polygon and the height of its top (None: floor to ceiling)."""

    name: str
    polygon: Polygon
    height: float | None = None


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
    height: float | None = None  # the people's height (None: they block the whole line of sight)


@dataclass(frozen=True)
class TargetMotion:
    """The tracked object's random-waypoint motion: distance per time step (the file's per-second
    speed times `time_step_s`) and noise std per step; with mounting heights, the tracked person's
    `height` and `visible_height`, the lowest point of them a camera must see (issue 13)."""

    speed: float = 1.0
    motion_noise: float = 0.33
    height: float | None = None
    visible_height: float | None = None


VISIBLE_SHARE = 2.0 / 3.0  # default visible_height / height: head and shoulders must be seen
_OPTIONAL_KEYS = ("height", "image_height_px", "visible_height")  # None = absent from the file
_EMPTY_KEYS = ("model_id", "name")  # "" = absent from the file


@dataclass(frozen=True)
class DrawingFrame:
    """Where the room sits in the drawing it was imported from (issue 15): room = (drawing -
    origin) x scale, in the drawing's `units`. The exports undo it so they lie over the drawing."""

    units: str
    origin: tuple[float, float] = (0.0, 0.0)
    scale: float = 1.0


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
    # Issue 14: the camera catalogue, requirements and zones; issue 15: north and the drawing.
    camera_models: tuple[CameraModel, ...] = ()
    requirements: Requirements = Requirements()
    zones: tuple[Zone, ...] = ()
    north_deg: float | None = None  # direction of north, degrees CCW from +x (None: not given)
    drawing: DrawingFrame | None = None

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
    def is_2d(self) -> bool:
        """True when no camera has a mounting height: the paper's flat model, exactly."""
        return all(m.model.height is None for m in self.mounts)

    @property
    def crowd_height(self) -> float:
        """The people's height; +inf when not given (they block the whole line of sight)."""
        return math.inf if self.crowd.height is None else self.crowd.height

    @property
    def target_height(self) -> float:
        """The tracked person's height (the crowd's when not given); 0 in a 2-D room."""
        if self.is_2d:
            return 0.0
        h = self.target.height if self.target.height is not None else self.crowd.height
        return 0.0 if h is None else h

    @property
    def visible_height(self) -> float:
        """Height of the point P a camera must see (issue 13): `target.visible_height`, else
        VISIBLE_SHARE of the target's height; 0 in a 2-D room (the camera's own height there)."""
        if self.is_2d:
            return 0.0
        if self.target.visible_height is not None:
            return self.target.visible_height
        return VISIBLE_SHARE * self.target_height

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
        import hashlib  # here: its OpenSSL start is 3 ms of `occplan validate`, which needs no hash

        return hashlib.sha256(
            json.dumps(self.to_dict(include_meta=False), sort_keys=True).encode()
        ).hexdigest()

    def to_dict(self, include_meta: bool = True) -> dict[str, Any]:
        """The room as a plain dict in the file format (round-trips through `room_from_dict`)."""

        def model_dict(m: CameraModel) -> dict[str, float]:
            return {f.name: getattr(m, f.name) for f in fields(CameraModel)}

        def present(d: dict[str, Any]) -> dict[str, Any]:
            """The keys a file states: the optional height keys only when given (2-D rooms keep
            their dict, and so their content hash)."""
            out = {
                k: v
                for k, v in d.items()
                if not (k in _OPTIONAL_KEYS and v is None) and not (k in _EMPTY_KEYS and v == "")
            }
            if out.get("tilt_deg", None) == 0.0:
                del out["tilt_deg"]
            return out

        base = model_dict(self.camera_model)
        d: dict[str, Any] = {
            "format": FORMAT,
            "units": self.units,
            "time_step_s": self.time_step_s,
            "floor": {"outline": _coords(self.outline)},
            "static_occluders": [
                present({"name": o.name, "polygon": _coords(o.polygon), "height": o.height})
                for o in self.static_occluders
            ],
            "camera_model": present(base),
            "mounts": [],
            "camera_sets": [{"id": k, "mounts": list(v)} for k, v in self.camera_sets.items()],
            "crowd": present({f.name: getattr(self.crowd, f.name) for f in fields(Crowd)}),
            "target": present({f.name: getattr(self.target, f.name) for f in fields(TargetMotion)}),
        }
        for part in ("crowd", "target"):  # the file states speeds per second
            d[part]["speed"] = _per_second(d[part]["speed"], self.time_step_s)
        catalogue = {c.model_id: c for c in self.camera_models}
        if self.camera_models:
            d["camera_models"] = [
                {
                    "id": c.model_id,
                    **({"name": c.name} if c.name else {}),
                    **_differing(model_dict(c), base),
                }
                for c in self.camera_models
            ]
        for m in self.mounts:
            if not m.options and not m.model.model_id:  # the format before issue 14, exactly
                md: dict[str, Any] = {
                    "id": m.id,
                    "position": list(m.position),
                    "heading_deg": math.degrees(m.heading),
                }
                for k, v in model_dict(m.model).items():
                    if v != base[k]:
                        md[k] = v
            else:
                md = _mount_with_options(m, catalogue, base, model_dict)
            d["mounts"].append(md)
        if not self.requirements.is_empty:
            d["requirements"] = _requirements_dict(self.requirements)
        if self.zones:
            d["zones"] = [_zone_dict(z) for z in self.zones]
        if include_meta:
            d["name"] = self.name
            d["costs"] = {
                "currency": self.costs.currency,
                "prior_modes": [p.to_dict() for p in self.costs.prior_modes],
            }
            # Where north is and the drawing's frame change no number: not in the content hash.
            if self.north_deg is not None:
                d["north_deg"] = self.north_deg
            if self.drawing is not None:
                d["drawing"] = {
                    "units": self.drawing.units,
                    "origin": list(self.drawing.origin),
                    "scale": self.drawing.scale,
                }
        return d

    def with_crowd(self, **changes: Any) -> Room:
        return replace(self, crowd=replace(self.crowd, **changes))


def _differing(model: dict[str, Any], ref: dict[str, Any]) -> dict[str, Any]:
    """The model keys a file states over `ref` (not the catalogue's id and name)."""
    return {k: v for k, v in model.items() if k not in _EMPTY_KEYS and v != ref[k]}


def _mount_with_options(
    m: Mount, catalogue: dict[str, CameraModel], base: dict[str, Any], model_dict: Any
) -> dict[str, Any]:
    """A mount with catalogue models or options as the file states it: `models`, `headings_deg`
    and `heights` that expand (model x aim x height) back into the same options."""
    opts = m.options or (MountOption("", m.heading, m.model),)
    ids = list(dict.fromkeys(o.model.model_id for o in opts))
    headings = list(dict.fromkeys(o.heading for o in opts))
    n_heights = len(opts) // (len(ids) * len(headings))

    def ref(o: MountOption) -> dict[str, Any]:
        return model_dict(catalogue[o.model.model_id]) if o.model.model_id else base

    md: dict[str, Any] = {"id": m.id, "position": list(m.position)}
    if ids != [""]:
        md["models"] = ids
    if len(headings) == 1:
        md["heading_deg"] = math.degrees(headings[0])
    else:
        md["headings_deg"] = [math.degrees(h) for h in headings]
    by_height = bool(m.options) and any(o.model.height != ref(o)["height"] for o in opts)
    if by_height:
        md["heights"] = [o.model.height for o in opts[:n_heights]]
    over = _differing(model_dict(opts[0].model), ref(opts[0]))
    if by_height:
        over.pop("height", None)
    md.update(over)
    return md


def _requirements_dict(q: Requirements) -> dict[str, Any]:
    """The `[requirements]` table (only the keys set)."""
    d: dict[str, Any] = {}
    for f in fields(Requirements):
        v = getattr(q, f.name)
        if v is None or v is False:
            continue
        d[f.name] = (
            {"cameras": v.cameras, "fraction": v.fraction} if f.name == "min_coverage" else v
        )
    return d


def _zone_dict(z: Zone) -> dict[str, Any]:
    """A `[[zones]]` entry (only the keys set)."""
    d: dict[str, Any] = {"name": z.name, "polygon": _coords(z.polygon)}
    for k in ("max_rmse", "p95_error", "min_cameras", "dori", "min_px_per_m"):
        if getattr(z, k) is not None:
            d[k] = getattr(z, k)
    if z.dori_probability != DEFAULT_DORI_PROBABILITY:
        d["dori_probability"] = z.dori_probability
    return d


def _per_second(step_speed: float, time_step_s: float) -> float:
    """Inverse of the loader's per-second -> per-step conversion, rounded so files round-trip."""
    return float(f"{step_speed / time_step_s:.12g}")


def _coords(poly: Polygon) -> list[list[float]]:
    return [[float(x), float(y)] for x, y in list(poly.exterior.coords)[:-1]]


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
        f"{len(room.mounts)} mounts"
        + (
            f" ({n_opt} camera options)"
            if (n_opt := sum(len(m.options) or 1 for m in room.mounts)) > len(room.mounts)
            else ""
        ),
        f"{n_occ} static occluder{'s' if n_occ != 1 else ''}",
        f"{len(room.camera_sets)} camera set{'s' if len(room.camera_sets) != 1 else ''}",
    ]
    return ", ".join(parts)
