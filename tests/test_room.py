"""Room files (format occplan-room/1): loading, every documented bad input, choosing cameras."""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from occplan.cli import app
from occplan.errors import ParameterError, RoomError
from occplan.model.room import load_room, room_from_dict, select_mounts

ROOMS = Path(__file__).resolve().parent.parent / "rooms"
SAMPLE_ROOMS = sorted(ROOMS.glob("*.toml"))

BASE = """\
format = "occplan-room/1"
name = "test room"
units = "m"
time_step_s = 0.5

[floor]
outline = [[0, 0], [10, 0], [10, 8], [0, 8]]

[[static_occluders]]
name = "box"
polygon = [[4, 3], [6, 3], [6, 5], [4, 5]]

[[static_occluders]]
name = "pillar"
center = [8, 6]
radius = 0.5

[camera_model]
fov_deg = 90.0
sigma_pos = 0.05
cost = 300.0

[[mounts]]
id = "a"
position = [0, 0]
aim_at = [5, 4]

[[mounts]]
id = "b"
position = [10, 0]
aim_at = [5, 4]

[[mounts]]
id = "c"
position = [10, 8]
heading_deg = -135.0

[[mounts]]
id = "d"
position = [2, 7]
heading_deg = -60.0

[[camera_sets]]
id = "pair"
mounts = ["a", "b"]

[crowd]
count = 5
diameter = 0.5
speed = 0.6

[target]
speed = 0.6
motion_noise = 0.2

[costs]
currency = "EUR"
prior_modes = [{ mode = "none" }, { mode = "sensors", cost = 10.0, sigma_v = 0.5 }]
"""


def edit(old: str, new: str) -> str:
    assert BASE.count(old) == 1, old
    return BASE.replace(old, new)


def test_base_room_is_valid() -> None:
    room = room_from_dict(__import__("tomllib").loads(BASE))
    assert room.mount_ids == ("a", "b", "c", "d")
    assert room.free_floor.area == pytest.approx(80 - 4 - math.pi * 0.25, rel=0.01)


# ---------------------------------------------------------------------------------------------
# Every bad input the issue lists: (case id, file suffix, file text, field path, words of the reason)
# ---------------------------------------------------------------------------------------------

BAD_INPUTS = [
    # syntax
    ("toml-syntax", ".toml", edit('name = "test room"', "name = test room"), "", "line 2"),
    ("toml-syntax-late", ".toml", BASE + "\n[unclosed\n", "", f"line {BASE.count(chr(10)) + 2},"),
    ("toml-duplicate-table", ".toml", BASE + "\n[floor]\n", "", "Cannot declare ('floor',) twice"),
    ("json-syntax", ".json", '{\n  "format": "occplan-room/1",\n  "name": \n}\n', "", "line 4"),
    ("not-utf8", ".toml", None, "", "not a UTF-8"),
    # missing required keys
    ("missing-format", ".toml", edit('format = "occplan-room/1"\n', ""), "format", "missing"),
    ("missing-name", ".toml", edit('name = "test room"\n', ""), "name", "missing"),
    (
        "missing-outline",
        ".toml",
        edit("outline = [[0, 0], [10, 0], [10, 8], [0, 8]]", ""),
        "floor.outline",
        "missing",
    ),
    (
        "missing-position",
        ".toml",
        edit("position = [10, 8]\n", ""),
        "mounts[2].position",
        "missing",
    ),
    ("missing-aim", ".toml", edit("heading_deg = -135.0\n", ""), "mounts[2]", "exactly one"),
    (
        "aim-and-heading",
        ".toml",
        edit("heading_deg = -135.0", "heading_deg = 1\naim_at = [5, 4]"),
        "mounts[2]",
        "exactly one",
    ),
    ("no-mounts", ".json", lambda d: d.update(mounts=[]), "mounts", "non-empty"),
    (
        "missing-sigma-v",
        ".toml",
        edit("cost = 10.0, sigma_v = 0.5", "cost = 10.0"),
        "costs.prior_modes[1].sigma_v",
        "missing",
    ),
    # unknown keys, with the closest valid one suggested
    (
        "unknown-key-mount",
        ".toml",
        edit("heading_deg = -135.0", "heading_deg = -135.0\nfov = 60"),
        "mounts[2].fov",
        "did you mean 'fov_deg'",
    ),
    (
        "unknown-key-top",
        ".toml",
        edit('units = "m"', 'units = "m"\ncamera_set = []'),
        "camera_set",
        "did you mean 'camera_sets'",
    ),
    (
        "unknown-key-crowd",
        ".toml",
        edit("diameter = 0.5", "diamter = 0.5"),
        "crowd.diamter",
        "did you mean 'diameter'",
    ),
    ("unknown-key-misplaced", ".toml", BASE + "\n[crowd.extra]\n", "crowd.extra", "unknown key"),
    (
        "inline-list-under-table",
        ".toml",
        edit(
            "cost = 300.0",
            'cost = 300.0\nmounts = [{ id = "e", position = [1, 1], heading_deg = 0 }]',
        ),
        "camera_model.mounts",
        "'mounts' is a top-level key",
    ),
    (
        "wrong-format",
        ".toml",
        edit('"occplan-room/1"', '"occplan-room/2"'),
        "format",
        "unsupported format",
    ),
    # wrong types
    ("type-name", ".toml", edit('name = "test room"', "name = 5"), "name", "expected a string"),
    (
        "type-position",
        ".toml",
        edit("position = [10, 0]", 'position = "ten"'),
        "mounts[1].position",
        "expected a point",
    ),
    (
        "type-coordinate",
        ".toml",
        edit("position = [10, 0]", 'position = [10, "0"]'),
        "mounts[1].position[1]",
        "expected a number",
    ),
    (
        "type-count",
        ".toml",
        edit("count = 5", 'count = "many"'),
        "crowd.count",
        "expected a number",
    ),
    (
        "type-count-fraction",
        ".toml",
        edit("count = 5", "count = 5.5"),
        "crowd.count",
        "expected an integer",
    ),
    (
        "type-bool",
        ".toml",
        edit("fov_deg = 90.0", "fov_deg = true"),
        "camera_model.fov_deg",
        "expected a number",
    ),
    ("type-floor", ".json", lambda d: d.update(floor=3), "floor", "expected a table"),
    ("type-document", ".json", lambda d: d.clear(), "format", "missing required key"),
    ("json-not-an-object", ".json", "[1, 2]\n", "(document)", "expected a table, got a list"),
    (
        "type-occluders",
        ".toml",
        edit('[[static_occluders]]\nname = "box"', '[static_occluders]\nname = "box"').replace(
            '[[static_occluders]]\nname = "pillar"\ncenter = [8, 6]\nradius = 0.5\n', ""
        ),
        "static_occluders",
        "got a table (in TOML, write one [[static_occluders]] block per entry)",
    ),
    (
        "type-set-member",
        ".toml",
        edit('mounts = ["a", "b"]', 'mounts = ["a", 2]'),
        "camera_sets[0].mounts[1]",
        "expected a string",
    ),
    (
        "type-mode",
        ".toml",
        edit('{ mode = "none" }', "{ mode = 0 }"),
        "costs.prior_modes[0].mode",
        "expected a string",
    ),
    # NaN and infinities (TOML has nan / inf literals; JSON has NaN / Infinity and 1e999)
    (
        "nan",
        ".toml",
        edit("sigma_pos = 0.05", "sigma_pos = nan"),
        "camera_model.sigma_pos",
        "finite",
    ),
    (
        "inf",
        ".toml",
        edit("position = [10, 0]", "position = [inf, 0]"),
        "mounts[1].position[0]",
        "finite",
    ),
    (
        "neg-inf-heading",
        ".toml",
        edit("heading_deg = -135.0", "heading_deg = -inf"),
        "mounts[2].heading_deg",
        "finite",
    ),
    ("json-nan", ".json", lambda d: d["crowd"].update(speed=float("nan")), "crowd.speed", "finite"),
    (
        "json-null",
        ".json",
        lambda d: d["crowd"].update(speed=None),
        "crowd.speed",
        "expected a number, got null",
    ),
    ("json-overflow", ".json", None, "floor.outline[1][0]", "finite"),
    ("huge-integer", ".toml", edit("count = 5", "count = 1" + "0" * 400), "crowd.count", "at most"),
    ("huge-crowd", ".toml", edit("count = 5", "count = 10000000"), "crowd.count", "at most 100000"),
    (
        "huge-coordinate",
        ".toml",
        edit("[10, 8], [0, 8]]", "[10, 8e300], [0, 8]]"),
        "floor.outline[2][1]",
        "at most 1e+09 in magnitude",
    ),
    # polygons
    (
        "outline-2-vertices",
        ".toml",
        edit("[[0, 0], [10, 0], [10, 8], [0, 8]]", "[[0, 0], [10, 0]]"),
        "floor.outline",
        "at least 3 vertices",
    ),
    (
        "outline-closed-2",
        ".toml",
        edit("[[0, 0], [10, 0], [10, 8], [0, 8]]", "[[0, 0], [10, 0], [0, 0]]"),
        "floor.outline",
        "at least 3 vertices",
    ),
    (
        "outline-zero-area",
        ".toml",
        edit("[[0, 0], [10, 0], [10, 8], [0, 8]]", "[[0, 0], [5, 0], [10, 0], [7, 0]]"),
        "floor.outline",
        "zero area",
    ),
    (
        "outline-self-intersection",
        ".toml",
        edit("[[0, 0], [10, 0], [10, 8], [0, 8]]", "[[0, 0], [10, 8], [10, 0], [0, 8]]"),
        "floor.outline",
        "crosses or touches itself near (5, 4)",
    ),
    (
        "occluder-self-intersection",
        ".toml",
        edit("[[4, 3], [6, 3], [6, 5], [4, 5]]", "[[4, 3], [6, 5], [6, 3], [4, 5]]"),
        "static_occluders[0].polygon",
        "crosses or touches itself",
    ),
    (
        "occluder-point-type",
        ".toml",
        edit("[[4, 3], [6, 3], [6, 5], [4, 5]]", "[[4, 3], [6, 3, 1], [6, 5]]"),
        "static_occluders[0].polygon[1]",
        "expected a point",
    ),
    # static occluders vs the floor
    (
        "occluder-outside",
        ".toml",
        edit("[[4, 3], [6, 3], [6, 5], [4, 5]]", "[[14, 3], [16, 3], [16, 5], [14, 5]]"),
        "static_occluders[0]",
        "is outside the floor",
    ),
    (
        "occluder-partly-outside",
        ".toml",
        edit("center = [8, 6]", "center = [9.8, 6]"),
        "static_occluders[1]",
        "extends outside the floor",
    ),
    (
        "occluder-polygon-and-center",
        ".toml",
        edit("radius = 0.5", "radius = 0.5\npolygon = [[1, 1], [2, 1], [2, 2]]"),
        "static_occluders[1]",
        "not both",
    ),
    (
        "occluder-covers-floor",
        ".toml",
        edit("[[4, 3], [6, 3], [6, 5], [4, 5]]", "[[0, 0], [10, 0], [10, 8], [0, 8]]"),
        "static_occluders",
        "cover the whole floor",
    ),
    # mounts
    (
        "mount-outside",
        ".toml",
        edit("position = [10, 0]", "position = [10.5, 0]"),
        "mounts[1].position",
        "outside the floor",
    ),
    (
        "mount-in-occluder",
        ".toml",
        edit("position = [2, 7]", "position = [5, 4]"),
        "mounts[3].position",
        "inside a static occluder",
    ),
    (
        "mount-in-pillar",
        ".toml",
        edit("position = [2, 7]", "position = [8.1, 6]"),
        "mounts[3].position",
        "inside a static occluder",
    ),
    (
        "duplicate-mount-id",
        ".toml",
        edit('id = "b"', 'id = "a"'),
        "mounts[1].id",
        "duplicate mount id 'a'",
    ),
    ("mount-id-comma", ".toml", edit('id = "b"', 'id = "b,c"'), "mounts[1].id", "commas"),
    (
        "aim-at-position",
        ".toml",
        edit("position = [10, 0]\naim_at = [5, 4]", "position = [10, 0]\naim_at = [10, 0]"),
        "mounts[1].aim_at",
        "equals the mount position",
    ),
    # camera sets
    (
        "set-unknown-mount",
        ".toml",
        edit('mounts = ["a", "b"]', 'mounts = ["a", "bb"]'),
        "camera_sets[0].mounts[1]",
        "unknown mount 'bb' (did you mean 'b'?)",
    ),
    (
        "set-duplicate-member",
        ".toml",
        edit('mounts = ["a", "b"]', 'mounts = ["a", "a"]'),
        "camera_sets[0].mounts",
        "listed twice",
    ),
    (
        "set-id-is-count",
        ".toml",
        edit('id = "pair"', 'id = "2"'),
        "camera_sets[0].id",
        "reads as a camera count",
    ),
    (
        "set-id-is-mount",
        ".toml",
        edit('id = "pair"', 'id = "a"'),
        "camera_sets[0].id",
        "also a mount id",
    ),
    # ranges
    (
        "fov-180",
        ".toml",
        edit("fov_deg = 90.0", "fov_deg = 180"),
        "camera_model.fov_deg",
        "(0, 180)",
    ),
    (
        "fov-0-mount",
        ".toml",
        edit("heading_deg = -60.0", "heading_deg = -60.0\nfov_deg = 0"),
        "mounts[3].fov_deg",
        "(0, 180)",
    ),
    (
        "fov-negative",
        ".toml",
        edit("fov_deg = 90.0", "fov_deg = -30"),
        "camera_model.fov_deg",
        "(0, 180)",
    ),
    (
        "negative-sigma",
        ".toml",
        edit("sigma_pos = 0.05", "sigma_pos = -0.05"),
        "camera_model.sigma_pos",
        "negative",
    ),
    (
        "negative-sigma-theta-mount",
        ".toml",
        edit("heading_deg = -60.0", "heading_deg = -60.0\nsigma_theta = -1"),
        "mounts[3].sigma_theta",
        "negative",
    ),
    (
        "negative-motion-noise",
        ".toml",
        edit("motion_noise = 0.2", "motion_noise = -0.2"),
        "target.motion_noise",
        "negative",
    ),
    (
        "negative-diameter",
        ".toml",
        edit("diameter = 0.5", "diameter = -0.5"),
        "crowd.diameter",
        "positive",
    ),
    (
        "negative-radius",
        ".toml",
        edit("radius = 0.5", "radius = -0.5"),
        "static_occluders[1].radius",
        "positive",
    ),
    ("negative-count", ".toml", edit("count = 5", "count = -5"), "crowd.count", "negative"),
    (
        "negative-range",
        ".toml",
        edit("cost = 300.0", "cost = 300.0\nmax_range = -1"),
        "camera_model.max_range",
        "negative",
    ),
    (
        "negative-camera-cost",
        ".toml",
        edit("cost = 300.0", "cost = -300.0"),
        "camera_model.cost",
        "negative",
    ),
    (
        "negative-prior-cost",
        ".toml",
        edit("cost = 10.0, sigma_v", "cost = -10.0, sigma_v"),
        "costs.prior_modes[1].cost",
        "negative",
    ),
    (
        "zero-time-step",
        ".toml",
        edit("time_step_s = 0.5", "time_step_s = 0"),
        "time_step_s",
        "positive",
    ),
    (
        "unknown-prior-mode",
        ".toml",
        edit('{ mode = "none" }', '{ mode = "perfekt" }'),
        "costs.prior_modes[0].mode",
        "did you mean 'perfect'",
    ),
    # units
    ("unknown-units", ".toml", edit('units = "m"', 'units = "feet"'), "units", "unknown units"),
    (
        "unknown-units-hint",
        ".toml",
        edit('units = "m"', 'units = "inch"'),
        "units",
        "did you mean 'in'",
    ),
]


def _json_base() -> dict:
    import tomllib

    return tomllib.loads(BASE)


def _write_case(tmp_path: Path, case: str, suffix: str, text: str | None) -> Path:
    path = tmp_path / f"{case}{suffix}"
    if case == "not-utf8":
        path.write_bytes(BASE.encode().replace(b"test room", b"caf\xe9"))
    elif callable(text):
        d = _json_base()
        text(d)
        path.write_text(json.dumps(d, indent=2))  # writes NaN as the NaN literal
    elif case == "json-overflow":
        d = _json_base()
        text = json.dumps(d, indent=2).replace(
            "[\n        10,\n        0\n      ]", "[\n        1e999,\n        0\n      ]", 1
        )
        assert "1e999" in text
        path.write_text(text)
    else:
        path.write_text(text)
    return path


def _validate(*paths: Path | str):
    return CliRunner().invoke(app, ["validate", *map(str, paths)])


@pytest.mark.parametrize(
    ("case", "suffix", "text", "field", "reason"), BAD_INPUTS, ids=[c[0] for c in BAD_INPUTS]
)
def test_bad_input_is_one_line_with_field_and_exit_2(
    tmp_path: Path, case: str, suffix: str, text: str | None, field: str, reason: str
) -> None:
    path = _write_case(tmp_path, case, suffix, text)
    result = _validate(path)
    assert result.exit_code == 2, result.output
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, result.stderr
    line = lines[0]
    assert "Traceback" not in result.output
    assert str(path) in line
    if field:
        assert f": {field}: " in line, line
    assert reason in line, line
    assert result.stdout.strip() == ""
    # the Python API raises the same error
    with pytest.raises(RoomError) as info:
        load_room(path)
    assert info.value.field == field
    assert reason in info.value.reason


def test_missing_file_and_directory(tmp_path: Path) -> None:
    for path, reason in ((tmp_path / "nope.toml", "file not found"), (tmp_path, "is a directory")):
        result = _validate(path)
        assert result.exit_code == 2
        assert [ln for ln in result.stderr.splitlines() if ln.strip()] == [
            f"error: {path}: {reason}" + (", not a room file" if path == tmp_path else "")
        ]


def test_path_through_a_file_is_unreadable(tmp_path: Path) -> None:
    plain = tmp_path / "plain.toml"
    plain.write_text(BASE)
    result = _validate(plain / "room.toml")
    assert result.exit_code == 2
    assert (
        result.stderr.strip() == f"error: {plain / 'room.toml'}: cannot read file (Not a directory)"
    )


def test_unreadable_file(tmp_path: Path) -> None:
    import os

    path = tmp_path / "secret.toml"
    path.write_text(BASE)
    path.chmod(0)
    try:
        if os.access(path, os.R_OK):
            pytest.skip("running as a user who can read any file (root)")
        result = _validate(path)
        assert result.exit_code == 2
        assert "cannot read file" in result.stderr
    finally:
        path.chmod(0o644)


def test_validate_many_files_reports_each(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(edit('units = "m"', 'units = "feet"'))
    result = _validate(SAMPLE_ROOMS[0], bad, SAMPLE_ROOMS[1])
    assert result.exit_code == 2
    assert result.stdout.count("OK ") == 2
    assert len(result.stderr.strip().splitlines()) == 1


def test_python_m_occplan_validate(tmp_path: Path) -> None:
    """The installed entry point path: no traceback, exit 2, markup-like text printed verbatim."""
    bad = tmp_path / "bad.toml"
    bad.write_text(BASE + "\n[floor.extra]\n")
    out = subprocess.run(
        [sys.executable, "-m", "occplan", "validate", str(ROOMS / "paper-sim.toml"), str(bad)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    assert out.stderr.strip().splitlines() == [f"error: {bad}: floor.extra: unknown key"]
    assert out.stdout.startswith("OK ")


# ---------------------------------------------------------------------------------------------
# Good rooms
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("path", SAMPLE_ROOMS, ids=[p.stem for p in SAMPLE_ROOMS])
def test_sample_room_validates_and_round_trips(path: Path, tmp_path: Path) -> None:
    result = _validate(path)
    assert result.exit_code == 0, result.output
    assert result.stdout.startswith(f"OK {path}")
    room = load_room(path)
    again = room_from_dict(room.to_dict())
    assert again.content_hash == room.content_hash
    assert again.to_dict() == room.to_dict()
    # JSON with the same structure gives the same room
    js = tmp_path / f"{path.stem}.json"
    js.write_text(json.dumps(room.to_dict(), indent=2))
    assert load_room(js).content_hash == room.content_hash
    # every room has named camera sets of several sizes, costs and all the prior modes
    sizes = {len(v) for v in room.camera_sets.values()}
    assert len(sizes) >= 3
    modes = [p.mode for p in room.costs.prior_modes]
    assert {"none", "visual-hull", "perfect"} <= set(modes) and modes.count("sensors") >= 2
    assert room.to_dict()["costs"] == load_room(js).to_dict()["costs"]


def test_toml_and_json_files_agree(tmp_path: Path) -> None:
    js = tmp_path / "room.json"
    js.write_text(json.dumps(_json_base()))
    tm = tmp_path / "room.toml"
    tm.write_text(BASE)
    a, b = load_room(tm), load_room(js)
    assert a.content_hash == b.content_hash
    assert a.to_dict() == b.to_dict()
    # JSON is also recognised by content when the extension says neither
    other = tmp_path / "room.txt"
    other.write_text(json.dumps(_json_base()))
    assert load_room(other).content_hash == a.content_hash


def test_overlapping_occluders_are_merged() -> None:
    d = _json_base()
    d["static_occluders"].append({"name": "overlap", "polygon": [[5, 4], [7, 4], [7, 6], [5, 6]]})
    room = room_from_dict(d)
    # the box (4..6 x 3..5) and the overlap (5..7 x 4..6) share 1 m²; the pillar stays apart
    assert room.occluder_union.geom_type == "MultiPolygon"
    assert room.occluder_union.area == pytest.approx(4 + 4 - 1 + math.pi * 0.25, rel=0.01)


def test_mounts_on_walls_and_reflex_corners_are_accepted() -> None:
    d = _json_base()
    d["floor"]["outline"] = [[0, 0], [10, 0], [10, 4], [5, 4], [5, 8], [0, 8]]
    d["static_occluders"] = [
        {"name": "wall stub", "polygon": [[8, 1], [10, 1], [10, 1.2], [8, 1.2]]}
    ]
    d["mounts"] = [
        {"id": "reflex", "position": [5, 4], "aim_at": [0, 0]},
        {"id": "diag", "position": [2.5, 8], "heading_deg": -90},
        {"id": "on-occluder-face", "position": [9, 1.2], "heading_deg": 90},
    ]
    d["camera_sets"] = []
    room = room_from_dict(d)
    assert room.mount_ids == ("reflex", "diag", "on-occluder-face")


@settings(max_examples=200, deadline=None)
@given(st.floats(-720, 720, allow_nan=False))
@example(180.0)
@example(-180.0)
@example(540.0)
@example(-0.0)
def test_heading_round_trip_is_exact(heading_deg: float) -> None:
    d = _json_base()
    d["mounts"][2]["heading_deg"] = heading_deg
    room = room_from_dict(d)
    assert abs(math.remainder(room.mounts[2].heading - math.radians(heading_deg), math.tau)) < 1e-10
    assert -math.pi < room.mounts[2].heading <= math.pi
    assert room_from_dict(room.to_dict()).content_hash == room.content_hash


# Fuzz: replace or delete one value anywhere in a valid room; the loader either accepts the room or
# raises RoomError, never anything else.
def _leaves(obj, path=()):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _leaves(v, (*path, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _leaves(v, (*path, i))
    if path:
        yield path


_BASE_LEAVES = list(_leaves(_json_base()))
_JUNK = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-10, 10),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=5),
    st.lists(st.integers(-3, 12), max_size=4),
    st.lists(st.lists(st.floats(-2, 12), max_size=3), max_size=4),
    st.dictionaries(st.sampled_from(["id", "x", "mode", "polygon"]), st.integers(), max_size=2),
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(
        st.tuples(st.sampled_from(_BASE_LEAVES), st.one_of(st.just("del"), _JUNK)),
        min_size=1,
        max_size=3,
    )
)
def test_fuzzed_room_gives_room_error_or_room(edits) -> None:
    d = copy.deepcopy(_json_base())
    for path, value in edits:
        parent = d
        try:
            for key in path[:-1]:
                parent = parent[key]
            if value == "del":
                del parent[path[-1]]
            else:
                parent[path[-1]] = value
        except (KeyError, IndexError, TypeError):
            continue  # an earlier edit removed this path
    try:
        room = room_from_dict(d, source="fuzz.json")
    except RoomError as exc:
        assert "\n" not in str(exc)
        assert str(exc).startswith("fuzz.json")
    else:
        assert room.free_floor.area > 0


# ---------------------------------------------------------------------------------------------
# --cameras: set id | count N | comma list
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def paper_sim():
    return load_room(ROOMS / "paper-sim.toml")


def ids(mounts) -> tuple[str, ...]:
    return tuple(m.id for m in mounts)


def test_select_by_set_id(paper_sim) -> None:
    assert ids(select_mounts(paper_sim, "n4-mid")) == paper_sim.camera_sets["n4-mid"]


def test_select_by_count_uses_the_set_of_that_size(paper_sim) -> None:
    for n in (2, 4, 8):
        assert ids(select_mounts(paper_sim, n)) == paper_sim.camera_sets[f"n{n}"]
        assert ids(select_mounts(paper_sim, str(n))) == paper_sim.camera_sets[f"n{n}"]


def test_select_by_count_without_a_set_spreads_evenly() -> None:
    room = load_room(ROOMS / "paper-lab.toml")
    d = room.to_dict()
    d["camera_sets"] = []
    room = room_from_dict(d)
    picked = ids(select_mounts(room, 4))
    # 16 mounts every 1/16 of the way round: every 4th one, i.e. the four corners
    assert picked == ("c1", "c5", "c9", "c13")
    assert len(set(ids(select_mounts(room, 7)))) == 7


def test_select_by_comma_list_and_all(paper_sim) -> None:
    assert ids(select_mounts(paper_sim, "c5, c2")) == ("c5", "c2")
    assert select_mounts(paper_sim, None) == paper_sim.mounts
    assert select_mounts(paper_sim, "all") == paper_sim.mounts


@pytest.mark.parametrize(
    ("spec", "words"),
    [
        ("c9", "'c9' is neither a camera set nor a mount"),
        ("n44", "did you mean 'n4'"),
        ("c1,c1", "listed twice"),
        ("9", "9 cameras asked for, the room has 8 mounts"),
        ("0", "0 cameras asked for"),
        (0, "0 cameras asked for"),
    ],
)
def test_select_bad_spec_names_the_cameras_parameter(paper_sim, spec, words) -> None:
    with pytest.raises(ParameterError) as info:
        select_mounts(paper_sim, spec)
    assert info.value.parameter == "cameras"
    assert words in info.value.reason


def test_documented_error_messages_are_the_real_ones(tmp_path: Path) -> None:
    """Every message in docs/room-format.md's error table is what the loader really says."""
    import re

    doc = (ROOMS.parent / "docs" / "room-format.md").read_text()
    table = doc[doc.index("## Errors") : doc.index("## JSON rooms")]
    documented = re.findall(r"^\|[^|]*\| `(room\.(?:toml|json)|rooms): (.+)` \|$", table, re.M)
    assert len(documented) >= 30
    actual = {"file not found", "is a directory, not a room file"}
    for case, suffix, text, _, _ in BAD_INPUTS:
        try:
            load_room(_write_case(tmp_path, case, suffix, text))
        except RoomError as exc:
            actual.add(str(exc).split(": ", 1)[1])
    for _, message in documented:
        if message.startswith("cannot read file"):
            continue  # cannot be provoked when the tests run as root
        assert message in actual, message


def test_speeds_are_per_second_and_move_speed_times_time_step_per_step() -> None:
    """The file states speeds per second (issue 2); the simulation moves speed * time_step_s."""
    doc = json.loads(json.dumps(_json_base()))
    doc["time_step_s"] = 0.25
    doc["crowd"] = {"speed": 1.2, "motion_noise": 0.1}
    doc["target"] = {"speed": 1.0}
    room = room_from_dict(doc)
    assert room.crowd.speed == pytest.approx(0.3)
    assert room.target.speed == pytest.approx(0.25)
    assert room.crowd.motion_noise == pytest.approx(0.1)  # noise stays per step
    again = room.to_dict()
    assert again["crowd"]["speed"] == pytest.approx(1.2)
    assert room_from_dict(again).content_hash == room.content_hash


# ---------------------------------------------------------------------------------------------
# Mounting height (issue 13): the new optional keys
# ---------------------------------------------------------------------------------------------

HEIGHTS = edit("cost = 300.0", "cost = 300.0\nheight = 3.0\ntilt_deg = 20").replace(
    "speed = 0.6\n\n[target]", "speed = 0.6\nheight = 1.75\n\n[target]"
)

BAD_HEIGHTS = [
    (
        "camera-height-zero",
        HEIGHTS.replace("height = 3.0", "height = 0"),
        "camera_model.height",
        "must be positive",
    ),
    (
        "tilt-90",
        HEIGHTS.replace("tilt_deg = 20", "tilt_deg = 90"),
        "camera_model.tilt_deg",
        "(-90, 90)",
    ),
    (
        "image-height-negative",
        HEIGHTS.replace("tilt_deg = 20", "image_height_px = -5"),
        "camera_model.image_height_px",
        "must be positive",
    ),
    (
        "occluder-height-nan",
        HEIGHTS.replace('name = "box"', 'name = "box"\nheight = nan'),
        "static_occluders[0].height",
        "finite",
    ),
    (
        "crowd-height-negative",
        HEIGHTS.replace("height = 1.75", "height = -1"),
        "crowd.height",
        "positive",
    ),
    (
        "visible-above-target",
        HEIGHTS.replace(
            "motion_noise = 0.2", "motion_noise = 0.2\nheight = 1.8\nvisible_height = 1.9"
        ),
        "target.visible_height",
        "must not exceed the target's height",
    ),
    (
        "occluder-height-in-2d-room",
        edit('name = "box"', 'name = "box"\nheight = 1.0'),
        "static_occluders[0].height",
        "needs the cameras' mounting height",
    ),
    (
        "crowd-height-in-2d-room",
        edit("diameter = 0.5", "diameter = 0.5\nheight = 1.7"),
        "crowd.height",
        "needs the cameras' mounting height",
    ),
    (
        "one-mount-without-height",
        edit("heading_deg = -60.0", "heading_deg = -60.0\nheight = 2.5").replace(
            "speed = 0.6\n\n[target]", "speed = 0.6\nheight = 1.75\n\n[target]"
        ),
        "mounts[0].height",
        "has no height while others have one",
    ),
    (
        "no-target-reference",
        HEIGHTS.replace("height = 1.75\n", ""),
        "target.height",
        "give target.height, target.visible_height or crowd.height",
    ),
    (
        "camera-inside-counter",
        HEIGHTS.replace('name = "box"', 'name = "box"\nheight = 3.5').replace(
            "position = [2, 7]", "position = [5, 4]"
        ),
        "mounts[3].position",
        "inside a static occluder ('box', its top at 3.5)",
    ),
]


@pytest.mark.parametrize(
    ("case", "text", "field", "reason"), BAD_HEIGHTS, ids=[c[0] for c in BAD_HEIGHTS]
)
def test_bad_height_keys_are_one_line_errors(tmp_path: Path, case, text, field, reason) -> None:
    path = tmp_path / f"{case}.toml"
    path.write_text(text)
    result = _validate(path)
    assert result.exit_code == 2, result.output
    assert f": {field}: " in result.stderr and reason in result.stderr, result.stderr
    with pytest.raises(RoomError) as info:
        load_room(path)
    assert info.value.field == field


def test_height_keys_are_read_and_round_trip() -> None:
    import tomllib

    text = HEIGHTS.replace('name = "box"', 'name = "box"\nheight = 1.0').replace(
        "position = [2, 7]",
        "position = [5, 4]",  # above the 1 m box: allowed
    )
    room = room_from_dict(tomllib.loads(text))
    assert not room.is_2d
    assert room.mount("a").model.height == 3.0 and room.mount("a").model.tilt_deg == 20
    assert room.static_occluders[0].height == 1.0 and room.static_occluders[1].height is None
    assert room.crowd_height == 1.75
    assert room.visible_height == pytest.approx(1.75 * 2 / 3)  # documented default
    # vertical FOV from the default 9/16 image height: 2 atan(9/16 tan(45 deg))
    assert room.camera_model.vfov_deg == pytest.approx(math.degrees(2 * math.atan(9 / 16)))
    again = room_from_dict(room.to_dict())
    assert again == room and again.content_hash == room.content_hash
    # a height changes the content hash; the 2-D room's dict has no height key at all
    flat = room_from_dict(tomllib.loads(BASE))
    assert flat.is_2d and flat.content_hash != room.content_hash
    assert "height" not in json.dumps(flat.to_dict())
    assert flat.crowd_height == math.inf and flat.visible_height == 0.0


def test_two_d_cameras_reduce_to_the_flat_model(paper_sim) -> None:
    from occplan.model.camera import Cameras
    from occplan.model.sightline import people_block_from, people_block_span

    cams = Cameras.from_mounts(paper_sim.mounts)
    assert not cams.has_height
    assert np.all(cams.heights == 0) and np.all(cams.half_vfov == np.pi / 2)
    t0 = people_block_from(cams, paper_sim.crowd_height, paper_sim.visible_height)
    lo, hi = people_block_span(cams, paper_sim.crowd_height, paper_sim.visible_height)
    assert np.all(t0 == 0) and np.all(lo == 0) and np.all(hi == 1)


def test_a_room_without_costs_gets_sensor_priors_scaled_to_its_size():
    """The default sensors' sigma_v is 8% of the room's size, as the paper's 8 in 100 x 100 (issue 12):
    a 20 m square room gets 1.6 m, not a meaningless 8 m."""
    import tomllib

    from occplan.prior_spec import PriorMode

    def sigma_v(doc):
        room = room_from_dict(doc, source="test.toml")
        (mode,) = [p for p in room.costs.prior_modes if p.spec.mode is PriorMode.SIGMA_V]
        return mode.spec.sigma_v

    paper = tomllib.loads((ROOMS / "paper-sim-open.toml").read_text())
    paper.pop("costs", None)
    assert sigma_v(paper) == 8.0
    square = {
        "format": "occplan-room/1",
        "name": "square",
        "units": "m",
        "floor": {"outline": [[0, 0], [20, 0], [20, 20], [0, 20]]},
        "camera_model": {"fov_deg": 90},
        "mounts": [
            {"id": f"c{i}", "position": p, "heading_deg": h}
            for i, (p, h) in enumerate(
                [([0, 0], 45), ([20, 0], 135), ([20, 20], 225), ([0, 20], 315)]
            )
        ],
    }
    assert sigma_v(square) == 1.6
