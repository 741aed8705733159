"""The geometry a run derives from a room and a camera set, built once and handed down (paper 4.3).

One run needs the visibility map (world and tracker both ask "does camera i see x through the
walls and static occluders?") and the free floor at two clearances (the object, a point: 0; the
people, cylinders of diameter D: D/2), which the world, the tracker and the Kalman filter's motion
model all walk on. A `Scene` owns them: each is built on first use and kept by the scene, so the
caller that holds the scene decides how long they live (no module-level cache keyed by the room).

    scene = Scene(room, "n4")              # cameras: a Cameras, mounts, a camera-set name or a count
    trace = simulate_world(room, scene.cameras, 40, 1000, seed, scene=scene)
    priors = make_priors(trace, "sigma-v=8", room, rng, scene=scene)
    result = track(room, scene.cameras, trace, priors, settings, rng, scene=scene)

Functions that take `scene=` build one from their other arguments when it is not given, and check
that a given one belongs to their room and cameras (`Scene.of`).
"""

from __future__ import annotations

from collections.abc import Sequence

from occplan.errors import ParameterError
from occplan.model.camera import Cameras
from occplan.model.motion import FreeSpace
from occplan.model.room import Mount, Room, select_mounts
from occplan.model.visibility import VisibilityMap, build_visibility

__all__ = ["CameraChoice", "Scene", "resolve_cameras"]

CameraChoice = Cameras | Sequence[Mount] | str | int | None


def resolve_cameras(room: Room, cameras: CameraChoice) -> Cameras:
    """A `Cameras` from a Cameras object, a sequence of mounts, or a camera-set spec of the room
    (a set name, a count, or None for the default set)."""
    if isinstance(cameras, Cameras):
        return cameras
    if cameras is None or isinstance(cameras, str | int):
        return Cameras.from_mounts(select_mounts(room, cameras))
    return Cameras.from_mounts(list(cameras))


class Scene:
    """A room, a camera set and what is derived from them: the visibility map and the free floor
    by clearance, each built on first use and kept by this scene."""

    def __init__(
        self, room: Room, cameras: CameraChoice = None, visibility: VisibilityMap | None = None
    ) -> None:
        self.room = room
        self.cameras = resolve_cameras(room, cameras)
        if visibility is not None and tuple(visibility.cameras.ids) != tuple(self.cameras.ids):
            raise ParameterError("visibility", "the visibility map was built for other cameras")
        self._visibility = visibility
        self._free: dict[float, FreeSpace] = {}

    @property
    def visibility(self) -> VisibilityMap:
        """The visibility map of these cameras in this room (4.3)."""
        if self._visibility is None:
            self._visibility = build_visibility(self.room, self.cameras)
        return self._visibility

    def free_space(self, clearance: float = 0.0) -> FreeSpace:
        """The free floor eroded by `clearance` (0 for the object, D/2 for the people)."""
        key = float(clearance)
        space = self._free.get(key)
        if space is None:
            space = self._free[key] = FreeSpace(self.room, key)
        return space

    @property
    def object_space(self) -> FreeSpace:
        """Where the object (a point) walks: the free floor itself."""
        return self.free_space(0.0)

    def belongs_to(self, room: Room, cameras: Cameras | None = None) -> bool:
        """True when this scene was built for `room` (same content) and, if given, `cameras`."""
        same_room = self.room is room or self.room.content_hash == room.content_hash
        return same_room and (cameras is None or tuple(cameras.ids) == tuple(self.cameras.ids))

    @classmethod
    def of(
        cls,
        room: Room,
        cameras: CameraChoice = None,
        *,
        scene: Scene | None = None,
        visibility: VisibilityMap | None = None,
    ) -> Scene:
        """`scene` after checking it belongs to `room` and `cameras`, else a new scene of them."""
        if scene is None:
            return cls(room, cameras, visibility)
        cams = None if cameras is None else resolve_cameras(room, cameras)
        if not scene.belongs_to(room, cams):
            raise ParameterError("scene", "the scene was built for another room or camera set")
        return scene
