"""The camera catalogue and mount options of issue 14: reading, errors, the round trip, the rooms
without them unchanged, `option_room`, `deployment_room` and option ids in `select_mounts`."""

from __future__ import annotations

import copy
import hashlib
import json
import math
import sys
import tomllib
from pathlib import Path
from typing import Any

import pytest

from occplan.errors import ParameterError, RoomError
from occplan.model.options import (
    deployment_room,
    deployment_toml,
    option_room,
    sites,
)
from occplan.model.room import load_room, room_from_dict, select_mounts

HERE = Path(__file__).resolve().parent
ROOMS = HERE.parent / "rooms"
HASHES = HERE / "golden" / "room_hashes.json"

#: The keys issue 14/15 added; a room without them is the room of before (stripped below).
NEW_TOP = ("camera_models", "requirements", "zones", "north_deg", "drawing")
NEW_MOUNT = ("models", "aim_options", "headings_deg", "heights")


def _doc() -> dict[str, Any]:
    return {
        "format": "occplan-room/1",
        "name": "options",
        "units": "m",
        "floor": {"outline": [[0, 0], [10, 0], [10, 8], [0, 8]]},
        "static_occluders": [
            {"name": "desk", "polygon": [[4, 3], [6, 3], [6, 5], [4, 5]], "height": 1}
        ],
        "camera_model": {"image_width_px": 1920, "height": 3.0, "tilt_deg": 15.0, "cost": 300},
        "camera_models": [
            {"id": "wide", "name": "Dome 1080p"},
            {"id": "tele", "name": "Bullet 4K", "fov_deg": 40, "image_width_px": 3840, "cost": 700},
        ],
        "mounts": [
            {
                "id": "m1",
                "position": [0, 0],
                "aim_at": [5, 4],
                "models": ["wide", "tele"],
                "headings_deg": [0, 90],
                "heights": [3, 4.5],
            },
            {"id": "m2", "position": [10, 8], "aim_at": [5, 4]},
            {"id": "m3", "position": [10, 0], "models": ["tele"], "aim_options": [[5, 4], [0, 4]]},
            {"id": "m4", "position": [0, 8], "heading_deg": -45, "models": ["tele"], "height": 4.0},
        ],
        "camera_sets": [{"id": "pair", "mounts": ["m1", "m2"]}],
        "crowd": {"height": 1.75},
    }


def _strip_new_keys(doc: dict[str, Any]) -> dict[str, Any]:
    d = {k: v for k, v in doc.items() if k not in NEW_TOP}
    d["mounts"] = [{k: v for k, v in m.items() if k not in NEW_MOUNT} for m in doc["mounts"]]
    if "camera_model" in d:  # its `name` (what to buy) is new too
        d["camera_model"] = {k: v for k, v in d["camera_model"].items() if k != "name"}
    return d


def room_hashes() -> dict[str, dict[str, str]]:
    """Content hash and full to_dict digest of every sample room without the new keys."""
    out = {}
    for p in sorted(ROOMS.glob("*.toml")):
        room = room_from_dict(_strip_new_keys(tomllib.loads(p.read_text())), source=str(p))
        full = json.dumps(room.to_dict(), sort_keys=True).encode()
        out[p.name] = {
            "content_hash": room.content_hash,
            "to_dict": hashlib.sha256(full).hexdigest(),
        }
    return out


def test_rooms_without_the_new_keys_are_the_rooms_of_before() -> None:
    """Absent keys = today exactly: every sample room, its new keys removed, has the content hash
    and the to_dict it had before issue 14 (tests/golden/room_hashes.json, written by this file's
    __main__ at commit 91db3d5, before the loader read the new keys)."""
    expected = json.loads(HASHES.read_text())
    assert room_hashes() == expected
    for name in ("paper-sim.toml", "paper-sim-open.toml", "paper-lab.toml"):  # no new keys at all
        room = load_room(ROOMS / name)
        assert room.content_hash == expected[name]["content_hash"]
        assert not room.camera_models and not room.zones and room.requirements.is_empty
        assert all(not m.options for m in room.mounts)
        assert option_room(room) is room


def test_options_expand_model_x_aim_x_height_with_short_unique_labels() -> None:
    room = room_from_dict(_doc())
    m1, m2, m3, m4 = room.mounts
    assert len(m1.options) == 2 * 3 * 2  # models x (aim_at + 2 headings) x heights
    labels = [o.label for o in m1.options]
    assert len(set(labels)) == len(labels) and not any("," in s for s in labels)
    assert labels[0] == "wide/h3/39" and labels[-1] == "tele/h4.5/90"
    assert (m1.heading, m1.model) == (m1.options[0].heading, m1.options[0].model)
    assert m1.model.model_id == "wide" and m1.model.name == "Dome 1080p"
    assert {o.model.height for o in m1.options} == {3.0, 4.5}
    tele = [o.model for o in m1.options if o.model.model_id == "tele"]
    assert all(t.fov_deg == 40 and t.cost == 700 and t.tilt_deg == 15.0 for t in tele)
    assert m2.options == () and m2.model.model_id == ""
    assert [o.label for o in m3.options] == ["141", "158"]  # only the aim varies
    assert m4.options == () and m4.model.model_id == "tele" and m4.model.height == 4.0
    assert math.isclose(math.degrees(m4.heading), -45)


def test_the_room_round_trips_through_to_dict_and_toml(tmp_path: Path) -> None:
    from occplan.model.room_document import write_room

    doc = _doc()
    doc["requirements"] = {"p95_error": 1.5, "min_coverage": {"cameras": 2, "fraction": 0.8}}
    doc["zones"] = [
        {"name": "door", "polygon": [[0, 0], [2, 0], [2, 2], [0, 2]], "dori": "identify"}
    ]
    doc["north_deg"] = 90.0
    doc["drawing"] = {"units": "mm", "origin": [125000, 3000], "scale": 0.001}
    room = room_from_dict(doc, source="r")
    again = room_from_dict(room.to_dict(), source="r")
    assert again == room and again.content_hash == room.content_hash
    write_room(room.to_dict(), tmp_path / "r.toml")
    from_toml = load_room(tmp_path / "r.toml")
    assert from_toml.mounts == room.mounts and from_toml.zones == room.zones
    assert from_toml.content_hash == room.content_hash
    assert (from_toml.north_deg, from_toml.drawing) == (room.north_deg, room.drawing)


def test_content_hash_covers_what_changes_a_number_and_not_north_or_the_drawing() -> None:
    base = room_from_dict(_doc()).content_hash

    def hash_with(**keys: Any) -> str:
        return room_from_dict({**_doc(), **keys}).content_hash

    assert hash_with(north_deg=30.0) == base
    assert hash_with(drawing={"units": "mm", "origin": [1, 2]}) == base
    assert hash_with(requirements={"p95_error": 2.0}) != base
    zone = {"name": "z", "polygon": [[0, 0], [2, 0], [2, 2]], "min_cameras": 2}
    assert hash_with(zones=[zone]) != base
    d = _doc()
    d["mounts"][0]["heights"] = [3, 5]
    assert room_from_dict(d).content_hash != base


def _set(path: str, value: Any):
    """A change to the base document: set the value at a dotted path with [i] indices."""

    def change(doc: dict[str, Any]) -> None:
        keys = path.replace("]", "").replace("[", ".").split(".")
        node: Any = doc
        for k in keys[:-1]:
            node = node[int(k)] if k.isdigit() else node[k]
        last = keys[-1]
        if value is DELETE:
            del node[last]
        else:
            node[int(last) if last.isdigit() else last] = value

    return change


DELETE = object()

#: (change, field the one-line error names, words of the reason)
BAD_OPTIONS = [
    (_set("camera_models", {"id": "x"}), "camera_models", "one [[camera_models]] block"),
    (_set("camera_models[1].id", "wide"), "camera_models[1].id", "duplicate camera model id"),
    (_set("camera_models[1].id", "te,le"), "camera_models[1].id", "commas or slashes"),
    (_set("camera_models[1].id", "te/le"), "camera_models[1].id", "commas or slashes"),
    (_set("camera_models[1].fov_deg", 200), "camera_models[1].fov_deg", "(0, 180)"),
    (_set("camera_models[1].zoom", 2), "camera_models[1].zoom", "unknown key"),
    (_set("camera_models[0].name", 3), "camera_models[0].name", "expected a string"),
    (_set("camera_model.name", 3), "camera_model.name", "string"),
    (_set("mounts[0].models[1]", "tel"), "mounts[0].models[1]", "did you mean 'tele'"),
    (_set("mounts[0].models", []), "mounts[0].models", "must not be empty"),
    (_set("mounts[0].models[1]", "wide"), "mounts[0].models[1]", "listed twice"),
    (_set("mounts[0].headings_deg", []), "mounts[0].headings_deg", "must not be empty"),
    (_set("mounts[0].headings_deg", 5), "mounts[0].headings_deg", "expected a list"),
    (_set("mounts[0].headings_deg[1]", 360), "mounts[0].headings_deg[1]", "same heading"),
    (_set("mounts[2].aim_options[1]", [10, 0]), "mounts[2].aim_options[1]", "equals the mount"),
    (_set("mounts[2].aim_options[1]", [0, 8]), "mounts[2].aim_options[1]", "same heading"),
    (_set("mounts[0].heights", []), "mounts[0].heights", "must not be empty"),
    (_set("mounts[0].heights[1]", 0), "mounts[0].heights[1]", "must be positive"),
    (_set("mounts[0].heights[1]", 3), "mounts[0].heights[1]", "listed twice"),
    (_set("mounts[0].height", 3), "mounts[0].heights", "not both"),
    (_set("mounts[0].aim_at", DELETE), "", ""),  # the headings alone are aims: fine
    (_set("mounts[1].aim_at", DELETE), "mounts[1]", "give exactly one of 'aim_at'"),
    (_set("mounts[0].id", "m/1"), "mounts[0].id", "must not contain '/'"),
    (_set("mounts[1].id", "m3/141"), "mounts[1].id", "also the id of an option"),
    (_set("mounts[0].models", ["nope"]), "mounts[0].models[0]", "unknown camera model"),
]


def _bad_room_2d_mix(doc: dict[str, Any]) -> None:
    """Heights on one mount of a room whose cameras have none."""
    del doc["camera_model"]["height"], doc["camera_model"]["tilt_deg"], doc["crowd"]
    del doc["static_occluders"][0]["height"], doc["mounts"][3]["height"]
    doc["mounts"][0] = {"id": "m1", "position": [0, 0], "heading_deg": 0, "heights": [3, 4]}


def _inside_occluder_at_one_height(doc: dict[str, Any]) -> None:
    doc["mounts"][1] = {"id": "m2", "position": [5, 4], "heading_deg": 0, "heights": [3, 0.5]}


BAD_OPTIONS += [
    (_bad_room_2d_mix, "mounts[1].height", "has no height while others have one"),
    (_inside_occluder_at_one_height, "mounts[1].position", "at height 0.5 is inside a static"),
]


@pytest.mark.parametrize(("change", "field", "reason"), BAD_OPTIONS)
def test_every_bad_catalogue_or_option_is_one_line_naming_the_field(change, field, reason) -> None:
    doc = copy.deepcopy(_doc())
    change(doc)
    if not field:
        room_from_dict(doc)
        return
    with pytest.raises(RoomError) as exc:
        room_from_dict(doc, source="room.toml")
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith(f"room.toml: {field}: "), msg
    assert reason in msg, msg


def test_option_room_makes_each_option_a_camera_at_its_site() -> None:
    room = room_from_dict(_doc())
    opt = option_room(room)
    assert len(opt.mounts) == 12 + 1 + 2 + 1
    assert opt.camera_sets == {"pair": ("m1/wide/h3/39", "m2")}
    assert all(not m.options for m in opt.mounts)
    assert {m.site_id for m in opt.mounts} == {"m1", "m2", "m3", "m4"}
    assert opt.camera_models == room.camera_models
    s = sites(room)
    assert list(s) == ["m1", "m2", "m3", "m4"] and len(s["m1"]) == 12 and s["m2"] == ("m2",)
    assert option_room(opt) is opt


def test_deployment_room_reloads_as_exactly_the_chosen_options(tmp_path: Path) -> None:
    room = room_from_dict(_doc())
    chosen = ("m3/158", "m1/tele/h4.5/90", "m2")
    dep = deployment_room(room, chosen)
    path = tmp_path / "deployment.toml"
    path.write_text(deployment_toml(dep))
    back = load_room(path)
    assert back.mounts == dep.mounts and back.content_hash == dep.content_hash
    assert back.mount_ids == ("m1", "m2", "m3") and back.camera_sets == {
        "recommended": ("m1", "m2", "m3")
    }
    pool = {m.id: m for m in option_room(room).mounts}
    for cid in chosen:
        want, got = pool[cid], back.mount(cid.split("/")[0])
        assert (got.position, got.heading, got.model) == (want.position, want.heading, want.model)
        assert got.options == ()
    assert select_mounts(back, "all") == back.mounts
    with pytest.raises(ParameterError, match="same mount 'm1'"):
        deployment_room(room, ("m1/tele/h4.5/90", "m1/wide/h3/0"))


def test_select_mounts_takes_option_ids_and_one_option_per_mount() -> None:
    room = room_from_dict(_doc(), source="room.toml")
    picked = select_mounts(room, "m1/tele/h4.5/90,m2")
    assert [m.id for m in picked] == ["m1/tele/h4.5/90", "m2"]
    assert picked[0].model.model_id == "tele" and picked[0].model.height == 4.5
    assert select_mounts(room, "m1")[0].heading == room.mounts[0].heading
    with pytest.raises(ParameterError, match="same mount 'm1'"):
        select_mounts(room, "m1,m1/wide/h3/0")
    with pytest.raises(ParameterError, match=r"MOUNT/OPTION, e\.g\. 'm1/wide/h3/39'"):
        select_mounts(room, "m1/wide/h9")


if __name__ == "__main__":  # rewrite the fixture, only on purpose (a change meant to move hashes)
    if sys.argv[1:] == ["--write"]:
        HASHES.write_text(json.dumps(room_hashes(), indent=2, sort_keys=True) + "\n")
