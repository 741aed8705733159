"""Build a room in Python, save it as a JSON room file, load it back and see a validation error.

    python examples/build_room.py [OUT.json]

Room files are plain data (format occplan-room/1), so a script can generate them: here a 30 m x 6 m
corridor with a row of pillars and a candidate mount every 5 m along both long walls.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

from occplan.errors import RoomError
from occplan.model.room import load_room, room_from_dict, room_summary, select_mounts


def corridor(length: float = 30.0, width: float = 6.0, spacing: float = 5.0) -> dict:
    mounts = []
    for k, x in enumerate(range(0, int(length) + 1, int(spacing))):
        ahead = [x + 2.5 if x < length / 2 else x - 2.5, width / 2]  # look along the corridor
        mounts.append({"id": f"s{k + 1}", "position": [x, 0], "aim_at": ahead})
        mounts.append({"id": f"n{k + 1}", "position": [x, width], "aim_at": ahead})
    return {
        "format": "occplan-room/1",
        "name": "Generated corridor",
        "units": "m",
        "time_step_s": 0.5,
        "floor": {"outline": [[0, 0], [length, 0], [length, width], [0, width]]},
        "static_occluders": [
            {"name": f"pillar {i}", "center": [x, width / 2], "radius": 0.3}
            for i, x in enumerate(range(5, int(length), 10))
        ],
        "camera_model": {
            "fov_deg": 75.0,
            "image_width_px": 1920,
            "sigma_pos": 0.05,
            "sigma_theta": 0.005,
            "cost": 400.0,
        },
        "mounts": mounts,
        "camera_sets": [{"id": "south", "mounts": [m["id"] for m in mounts[::2]]}],
        "crowd": {"count": 12, "diameter": 0.5, "speed": 0.6, "motion_noise": 0.2},
        "target": {"speed": 0.6, "motion_noise": 0.2},
    }


def main() -> None:
    data = corridor()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tmp) / "corridor.json"
        out.write_text(json.dumps(data, indent=2))
        room = load_room(out)
        print(f"wrote {out}")
    print(room_summary(room))
    print("--cameras 4 ->", ", ".join(m.id for m in select_mounts(room, 4)))
    print("--cameras south ->", ", ".join(m.id for m in select_mounts(room, "south")))

    # The same dict with a mount pushed through the wall: one line naming the field and reason.
    data["mounts"][3]["position"] = [5, 6.5]
    try:
        room_from_dict(data, source="corridor (edited)")
    except RoomError as exc:
        print(f"as expected: {exc}")
        print(f"  field path {exc.field!r}, reason {exc.reason!r}")


if __name__ == "__main__":
    main()
