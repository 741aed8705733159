"""How a configuration is named in the faces of occplan (tables, CSV, JSON)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # a type only: the CLI's start-up does not pay for the room's geometry stack
    from occplan.model.room import Room

__all__ = ["camera_set_label"]


def camera_set_label(room: Room, cameras: Sequence[str]) -> str:
    """The room's name for a camera set when it has one, else the mount ids joined by commas."""
    for sid, ids in room.camera_sets.items():
        if tuple(ids) == tuple(cameras):
            return sid
    return ",".join(cameras)
