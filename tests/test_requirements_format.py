"""`[requirements]`, `[[zones]]`, `north_deg` and `[drawing]` in a room file (issues 14, 15): the
values read, and every bad value a one-line error naming its field."""

from __future__ import annotations

import copy
from typing import Any

import pytest

from occplan.errors import RoomError
from occplan.model.requirements import DORI_PX_PER_M, Coverage, Requirements
from occplan.model.room import room_from_dict
from occplan.model.room_schema import DrawingFrame


def _doc() -> dict[str, Any]:
    return {
        "format": "occplan-room/1",
        "name": "zones",
        "units": "m",
        "floor": {"outline": [[0, 0], [12, 0], [12, 5], [5, 5], [5, 10], [0, 10]]},
        "static_occluders": [{"name": "pillar", "polygon": [[8, 1], [9, 1], [9, 2], [8, 2]]}],
        "mounts": [{"id": "c1", "position": [0, 0], "aim_at": [5, 5]}],
        "requirements": {
            "target_rmse": 0.5,
            "p95_error": 1.2,
            "max_blind_fraction": 0.05,
            "min_coverage": {"cameras": 2, "fraction": 0.8},
            "survive_camera_loss": True,
            "max_track_loss": 0.02,
            "track_loss_distance": 1.0,
        },
        "zones": [
            {"name": "door", "polygon": [[0, 0], [2, 0], [2, 2], [0, 2]], "dori": "identify"},
            {
                "name": "desk",
                "polygon": [[6, 0], [10, 0], [10, 4], [6, 4]],
                "min_px_per_m": 100,
                "dori_probability": 0.8,
                "min_cameras": 2,
                "max_rmse": 0.4,
                "p95_error": 0.9,
            },
        ],
        "north_deg": 90,
        "drawing": {"units": "mm", "origin": [125000, 3000], "scale": 0.001},
    }


def test_the_new_keys_are_read_into_the_room() -> None:
    room = room_from_dict(_doc())
    assert room.requirements == Requirements(
        target_rmse=0.5,
        p95_error=1.2,
        max_blind_fraction=0.05,
        min_coverage=Coverage(2, 0.8),
        survive_camera_loss=True,
        max_track_loss=0.02,
        track_loss_distance=1.0,
    )
    door, desk = room.zones
    assert door.px_per_m == DORI_PX_PER_M["identify"] and door.dori_probability == 0.9
    assert desk.px_per_m == 100 and desk.dori is None and desk.min_cameras == 2
    assert (desk.max_rmse, desk.p95_error, desk.dori_probability) == (0.4, 0.9, 0.8)
    assert room.north_deg == 90.0
    assert room.drawing == DrawingFrame("mm", (125000.0, 3000.0), 0.001)
    again = room_from_dict(room.to_dict())
    assert (again.requirements, again.zones, again.drawing) == (
        room.requirements,
        room.zones,
        room.drawing,
    )


def test_absent_keys_mean_no_requirement_and_the_drawing_units_default_to_the_rooms() -> None:
    doc = _doc()
    for k in ("requirements", "zones", "north_deg"):
        del doc[k]
    doc["drawing"] = {"origin": [1, 2]}
    room = room_from_dict(doc)
    assert room.requirements.is_empty and room.zones == () and room.north_deg is None
    assert room.drawing == DrawingFrame("m", (1.0, 2.0), 1.0)


def _set(path: str, value: Any):
    def change(doc: dict[str, Any]) -> None:
        keys = path.replace("]", "").replace("[", ".").split(".")
        node: Any = doc
        for k in keys[:-1]:
            node = node[int(k)] if k.isdigit() else node[k]
        if value is None:
            del node[keys[-1]]
        else:
            node[keys[-1]] = value

    return change


Q = "requirements"
BAD = [
    (_set(f"{Q}.target_rmse", 0), f"{Q}.target_rmse", "must be positive"),
    (_set(f"{Q}.p95_error", -1), f"{Q}.p95_error", "must be positive"),
    (_set(f"{Q}.max_blind_fraction", 1.5), f"{Q}.max_blind_fraction", "[0, 1]"),
    (_set(f"{Q}.min_coverage", 2), f"{Q}.min_coverage", "expected a table"),
    (_set(f"{Q}.min_coverage.cameras", 0), f"{Q}.min_coverage.cameras", "at least 1"),
    (_set(f"{Q}.min_coverage.cameras", 1.5), f"{Q}.min_coverage.cameras", "an integer"),
    (_set(f"{Q}.min_coverage.fraction", 0), f"{Q}.min_coverage.fraction", "(0, 1]"),
    (_set(f"{Q}.min_coverage.fraction", None), f"{Q}.min_coverage.fraction", "missing"),
    (_set(f"{Q}.min_coverage.share", 1), f"{Q}.min_coverage.share", "unknown key"),
    (_set(f"{Q}.survive_camera_loss", 1), f"{Q}.survive_camera_loss", "true or false"),
    (_set(f"{Q}.max_track_loss", -0.1), f"{Q}.max_track_loss", "[0, 1]"),
    (_set(f"{Q}.track_loss_distance", 0), f"{Q}.track_loss_distance", "must be positive"),
    (_set(f"{Q}.p95_eror", 1), f"{Q}.p95_eror", "did you mean 'p95_error'"),
    (_set(Q, [1]), Q, "expected a table"),
    (_set("zones", {"name": "z"}), "zones", "one [[zones]] block"),
    (_set("zones[1].name", "door"), "zones[1].name", "duplicate zone name"),
    (_set("zones[0].name", None), "zones[0].name", "missing required key"),
    (_set("zones[0].polygon", [[0, 0], [1, 1], [2, 2]]), "zones[0].polygon", "zero area"),
    (_set("zones[0].polygon", [[0, 0], [2, 2], [2, 0], [0, 2]]), "zones[0].polygon", "crosses"),
    (
        _set("zones[0].polygon", [[4, 4], [7, 4], [7, 7], [4, 7]]),
        "zones[0].polygon",
        "extends outside",
    ),
    (
        _set("zones[0].polygon", [[20, 0], [21, 0], [21, 1]]),
        "zones[0].polygon",
        "is outside the floor",
    ),
    (
        _set("zones[0].polygon", [[8, 1], [9, 1], [9, 2], [8, 2]]),
        "zones[0].polygon",
        "no free floor",
    ),
    (_set("zones[0].dori", "recognize"), "zones[0].dori", "did you mean 'recognise'"),
    (_set("zones[0].dori", "spot"), "zones[0].dori", "use one of detect, observe"),
    (_set("zones[0].min_px_per_m", 80), "zones[0].dori", "not both"),
    (_set("zones[1].min_px_per_m", 0), "zones[1].min_px_per_m", "must be positive"),
    (_set("zones[1].dori_probability", 0), "zones[1].dori_probability", "(0, 1]"),
    (_set("zones[1].dori_probability", 1.2), "zones[1].dori_probability", "(0, 1]"),
    (_set("zones[1].min_cameras", 0), "zones[1].min_cameras", "at least 1"),
    (_set("zones[1].min_cameras", 1.5), "zones[1].min_cameras", "an integer"),
    (_set("zones[1].max_rmse", 0), "zones[1].max_rmse", "must be positive"),
    (_set("zones[1].p95_error", -2), "zones[1].p95_error", "must be positive"),
    (_set("zones[1].px", 1), "zones[1].px", "unknown key"),
    (_set("zones[1].min_px_per_m", None), "zones[1].dori_probability", "needs 'dori'"),
    (_set("north_deg", "north"), "north_deg", "expected a number"),
    (_set("drawing.units", "meter"), "drawing.units", "unknown units"),
    (_set("drawing.origin", [1]), "drawing.origin", "expected a point"),
    (_set("drawing.scale", 0), "drawing.scale", "must be positive"),
    (_set("drawing.offset", 0), "drawing.offset", "unknown key"),
]


@pytest.mark.parametrize(("change", "field", "reason"), BAD)
def test_every_bad_requirement_zone_or_frame_is_one_line_naming_the_field(
    change, field, reason
) -> None:
    doc = copy.deepcopy(_doc())
    change(doc)
    with pytest.raises(RoomError) as exc:
        room_from_dict(doc, source="room.toml")
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith(f"room.toml: {field}: "), msg
    assert reason in msg, msg
