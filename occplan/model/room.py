"""The room: floor plan, static occluders, candidate camera mounts, crowd and costs (format occplan-room/1).

The names callers use, gathered from the modules that own them:

- `occplan.model.room_schema`: `Room`, `CameraModel`, `Mount`, `StaticOccluder`, `Crowd`,
  `TargetMotion`, `FORMAT`, `UNITS`, `room_summary` (the immutable dataclasses);
- `occplan.model.costs`: the `[costs]` table (`Costs`, `PriorModeCost`, `DEFAULT_PRIOR_MODE_COSTS`,
  `PRIOR_MODE_KINDS`);
- `occplan.model.room_loader`: `load_room` (a file or a bundled room's name) and `room_from_dict`;
  every problem raises `RoomError(file, field_path, reason)`;
- `occplan.model.camera_selection`: `select_mounts` (a camera-set id, a count, mount ids or
  option ids `<mount>/<label>`) and `evenly_spaced_mounts`;
- `occplan.model.options`: `option_room`, `sites`, `deployment_room`, `deployment_toml` (a
  mount's options as cameras, and the deployment chosen among them).
"""

from __future__ import annotations

from occplan.model.camera_selection import evenly_spaced_mounts, select_mounts
from occplan.model.costs import DEFAULT_PRIOR_MODE_COSTS, PRIOR_MODE_KINDS, Costs, PriorModeCost
from occplan.model.options import deployment_room, deployment_toml, option_room, sites
from occplan.model.room_loader import load_room, room_from_dict
from occplan.model.room_schema import (
    FORMAT,
    UNITS,
    CameraModel,
    Crowd,
    DrawingFrame,
    Mount,
    MountOption,
    Room,
    StaticOccluder,
    TargetMotion,
    room_summary,
)

__all__ = [
    "DEFAULT_PRIOR_MODE_COSTS",
    "FORMAT",
    "PRIOR_MODE_KINDS",
    "UNITS",
    "CameraModel",
    "Costs",
    "Crowd",
    "DrawingFrame",
    "Mount",
    "MountOption",
    "PriorModeCost",
    "Room",
    "StaticOccluder",
    "TargetMotion",
    "deployment_room",
    "deployment_toml",
    "evenly_spaced_mounts",
    "load_room",
    "option_room",
    "room_from_dict",
    "room_summary",
    "select_mounts",
    "sites",
]
