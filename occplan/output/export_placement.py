"""What the exports draw (issue 15, docs/export.md): the placement of a camera set in the
coordinates and units of the drawing the room was imported from.

A room records where it sits in its drawing (`Room.drawing`, the `[drawing]` table that
`occplan import` writes): room = (drawing - origin) x scale. The exports undo it, so a camera at
room (x, y) is written at drawing (x / scale + origin); a room without `[drawing]` is its own
drawing (origin 0, scale 1, the room's units). The geometry is the plan drawing's
(`output/plot.py`): each camera's visible polygon (its field-of-view wedge clipped by walls,
static occluders, range and, with heights, its vertical limits; `VisibilityMap.visible_polygons`)
and the free floor no camera sees.

    place = placement(room, ["c1", "c2"])   # cameras, fields of view, blind floor, zones
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely

from occplan.errors import ParameterError
from occplan.model.camera import Cameras
from occplan.model.room_schema import DrawingFrame, Mount, Room
from occplan.model.visibility import build_visibility


def drawing_frame(room: Room) -> DrawingFrame:
    """The room's frame in its drawing: `Room.drawing`, or the identity in the room's units."""
    return room.drawing if room.drawing is not None else DrawingFrame(units=room.units)


def check_frame(frame: DrawingFrame) -> None:
    """A frame the exports can undo: a positive, finite scale and a finite origin."""
    if not (math.isfinite(frame.scale) and frame.scale > 0):
        raise ParameterError("drawing", f"scale must be a positive number, got {frame.scale!r}")
    if not all(math.isfinite(v) for v in frame.origin):
        raise ParameterError("drawing", f"origin must be finite, got {frame.origin!r}")


def to_drawing_xy(frame: DrawingFrame, xy: Any) -> np.ndarray:
    """Room coordinates (..., 2) to the drawing's: xy / scale + origin."""
    return np.asarray(xy, dtype=float) / frame.scale + np.asarray(frame.origin, dtype=float)


def to_drawing_geometry(frame: DrawingFrame, geom: shapely.Geometry) -> shapely.Geometry:
    """A shapely geometry in room coordinates, moved into the drawing's."""
    return shapely.transform(geom, lambda xy: to_drawing_xy(frame, xy))


@dataclass(frozen=True)
class CameraEntry:
    """One camera of the schedule, in the drawing's frame: lengths in the drawing's units,
    heading in degrees counter-clockwise from +x, bearing clockwise from north (None: the room
    gives no north)."""

    id: str
    x: float
    y: float
    units: str
    height: float | None
    heading_deg: float
    bearing_deg: float | None
    tilt_deg: float | None
    model_id: str
    model_name: str
    fov_deg: float
    range: float | None  # None: unlimited


@dataclass(frozen=True)
class Placement:
    """What the exports draw, in the drawing's frame: the cameras, each one's visible polygon,
    the blind free floor, the zones (name, polygon), and the extent of it all."""

    frame: DrawingFrame
    cameras: tuple[CameraEntry, ...]
    fov: tuple[shapely.Geometry, ...]
    blind: shapely.Geometry
    zones: tuple[tuple[str, shapely.Geometry], ...]
    outline: shapely.Geometry
    north_deg: float | None

    @property
    def size(self) -> float:
        """Diagonal of the floor's bounding box (symbol and text sizes are shares of it)."""
        minx, miny, maxx, maxy = self.outline.bounds
        return max(math.hypot(maxx - minx, maxy - miny), 1e-300)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        parts = [self.outline, *self.fov, shapely.points([(c.x, c.y) for c in self.cameras])]
        return tuple(float(v) for v in shapely.union_all(parts).bounds)  # type: ignore[return-value]


def camera_entry(mount: Mount, frame: DrawingFrame, north_deg: float | None) -> CameraEntry:
    """The schedule row of one mount, in the drawing's frame."""
    x, y = to_drawing_xy(frame, mount.position)
    m = mount.model
    heading = math.degrees(mount.heading) % 360.0
    bearing = None if north_deg is None else (north_deg - heading) % 360.0
    return CameraEntry(
        id=mount.id,
        x=float(x),
        y=float(y),
        units=frame.units,
        height=None if m.height is None else m.height / frame.scale,
        heading_deg=heading,
        bearing_deg=bearing,
        tilt_deg=None if m.height is None else m.tilt_deg,
        model_id=m.model_id,
        model_name=m.name,
        fov_deg=m.fov_deg,
        range=m.max_range / frame.scale if m.max_range > 0 else None,
    )


def placement(room: Room, camera_ids: Sequence[str]) -> Placement:
    """The geometry of the exports for the cameras `camera_ids` (mount ids of `room`)."""
    ids = list(camera_ids)
    if not ids:
        raise ParameterError("cameras", "no camera to export")
    unknown = [c for c in ids if c not in room.mount_ids]
    if unknown:
        raise ParameterError("cameras", f"{unknown[0]!r} is not a mount of {room.source}")
    if len(set(ids)) != len(ids):
        raise ParameterError("cameras", "a mount is listed twice")
    frame = drawing_frame(room)
    check_frame(frame)
    mounts = [room.mount(c) for c in ids]
    vis = build_visibility(room, Cameras.from_mounts(mounts))
    seen = shapely.union_all(vis.visible_polygons)
    blind = _polygonal(shapely.difference(room.free_floor, seen), 1e-9 * room.outline.area)
    move = lambda g: to_drawing_geometry(frame, g)  # noqa: E731
    return Placement(
        frame=frame,
        cameras=tuple(camera_entry(m, frame, room.north_deg) for m in mounts),
        fov=tuple(move(_polygonal(p, 0.0)) for p in vis.visible_polygons),
        blind=move(blind),
        zones=tuple((z.name, move(z.polygon)) for z in room.zones),
        outline=move(room.outline),
        north_deg=room.north_deg,
    )


def polygon_parts(geom: shapely.Geometry) -> list[shapely.Polygon]:
    """The non-empty polygons of a geometry, oriented counter-clockwise (holes clockwise)."""
    geom = shapely.orient_polygons(geom, exterior_cw=False)
    return [p for p in shapely.get_parts(geom) if isinstance(p, shapely.Polygon) and not p.is_empty]


def _polygonal(geom: shapely.Geometry, min_area: float) -> shapely.Geometry:
    polys = [p for p in polygon_parts(geom) if p.area > min_area]
    return shapely.MultiPolygon(polys) if polys else shapely.Polygon()
