"""Visibility (paper 4.3): per-camera visible polygons, the regions they partition the floor into,
and the point query the tracker and the world use: which cameras see each point, through static
occluders, walls and FOV.

NOTE: this first version is a simple exact reference (shapely line-of-sight tests); the visibility
issue replaces the internals with the fast query, keeping this interface.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from occplan.camera import Cameras, in_field_of_view
from occplan.room import Room


@dataclass(frozen=True)
class Region:
    """A maximal part of the free floor seen by exactly the same set of cameras."""

    id: int
    cameras: tuple[int, ...]  # indices into the VisibilityMap's cameras
    polygon: shapely.Geometry


class VisibilityMap:
    """Geometry computed once per (room, camera set), queried for every particle at every step."""

    def __init__(self, room: Room, cameras: Cameras) -> None:
        self.room = room
        self.cameras = cameras
        self._free = room.free_floor
        shapely.prepare(self._free)

    def sees(self, points: np.ndarray) -> np.ndarray:
        """(L, N) bool: camera i has a clear line of sight to point l (static occluders, walls, FOV,
        range). Moving occluders are not considered here."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        ok = in_field_of_view(self.cameras, pts)
        li, ci = np.nonzero(ok)
        if len(li):
            coords = np.stack([self.cameras.positions[ci], pts[li]], axis=1)
            lines = shapely.linestrings(coords)
            ok[li, ci] = shapely.covers(self._free, lines)
        return ok


def build_visibility(room: Room, cameras: Cameras) -> VisibilityMap:
    return VisibilityMap(room, cameras)
