"""The sample rooms that ship with occplan: found by name wherever a command takes ROOM, listed by
`occplan rooms`, and inside the wheel as package data."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest
from typer.testing import CliRunner

from occplan.cli import app, main
from occplan.errors import InputError
from occplan.model.bundled import bundled_rooms, resolve_room_path
from occplan.model.room import load_room

REPO = Path(__file__).resolve().parent.parent


def _run(args: list[str]):
    return CliRunner().invoke(app, args)


def test_every_sample_room_is_bundled_under_its_file_name(rooms_dir: Path) -> None:
    files = sorted(p.stem for p in rooms_dir.glob("*.toml"))
    assert list(bundled_rooms()) == files
    assert {p.name for p in bundled_rooms().values()} == {f"{s}.toml" for s in files}


def test_a_bundled_name_loads_the_same_room_as_its_file(rooms_dir: Path) -> None:
    by_name = load_room("paper-sim")
    by_file = load_room(rooms_dir / "paper-sim.toml")
    assert by_name.content_hash == by_file.content_hash
    assert by_name.name == by_file.name


def test_an_existing_file_wins_over_a_bundled_name(tmp_path: Path, monkeypatch) -> None:
    (tmp_path / "paper-sim").write_text((REPO / "rooms" / "l-shaped.toml").read_text())
    monkeypatch.chdir(tmp_path)
    assert load_room("paper-sim").name == "L-shaped room"


@pytest.mark.parametrize(
    ("arg", "bundled_listed"),
    [("paper-simm", True), ("missing.toml", False), ("some/dir/paper-sim", False)],
)
def test_a_missing_file_that_is_no_bundled_name_is_one_input_error(
    arg: str, bundled_listed: bool, tmp_path: Path, monkeypatch, capsys
) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError) as info:
        resolve_room_path(arg)
    message = str(info.value)
    assert message.startswith(f"{arg}: file not found")
    assert ("paper-sim-open" in message) is bundled_listed
    with pytest.raises(SystemExit) as done:
        main(["regions", arg])
    assert done.value.code == 2
    assert capsys.readouterr().err.strip() == f"error: {message}"


def test_occplan_rooms_lists_each_bundled_room_on_one_line() -> None:
    result = _run(["rooms"])
    assert result.exit_code == 0, result.output
    lines = result.stdout.strip().splitlines()
    assert [ln.split()[0] for ln in lines] == list(bundled_rooms())
    lab = next(ln for ln in lines if ln.startswith("paper-lab "))
    room = load_room("paper-lab")
    assert repr(room.name) in lab
    assert f"floor {room.outline.area:.6g} in²" in lab
    assert f"{len(room.mounts)} mounts" in lab
    assert ", ".join(room.camera_sets) in lab


def test_occplan_rooms_json_gives_the_rooms_figures() -> None:
    result = _run(["rooms", "--json"])
    assert result.exit_code == 0, result.output
    entries = json.loads(result.stdout)["rooms"]
    assert [e["name"] for e in entries] == list(bundled_rooms())
    for e in entries:
        room = load_room(e["path"])
        assert e["room"] == room.name and e["units"] == room.units
        assert e["floor_area"] == room.outline.area
        assert e["free_floor_area"] == room.free_floor.area
        assert e["mounts"] == len(room.mounts)
        assert e["camera_sets"] == list(room.camera_sets)


def test_commands_taking_room_take_a_bundled_name(rooms_dir: Path) -> None:
    by_name = _run(["regions", "paper-sim-open", "--cameras", "n4", "--json"])
    by_file = _run(["regions", str(rooms_dir / "paper-sim-open.toml"), "--cameras", "n4", "--json"])
    assert by_name.exit_code == 0 and by_file.exit_code == 0, by_name.output
    assert json.loads(by_name.stdout) == json.loads(by_file.stdout)
    validated = _run(["validate", "paper-lab"])
    assert validated.exit_code == 0 and validated.stdout.startswith("OK paper-lab: ")


def test_the_wheel_ships_the_sample_rooms(tmp_path: Path, rooms_dir: Path) -> None:
    """`pip wheel .` puts rooms/*.toml into occplan/rooms/ (hatch force-include), so bundled
    names work from an installed, non-editable copy."""
    cmd = [sys.executable, "-m", "pip", "wheel", str(REPO), "--no-deps", "-q", "-w", str(tmp_path)]
    if importlib.util.find_spec("hatchling") is not None:
        cmd.append("--no-build-isolation")
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    if done.returncode != 0 and "hatchling" in done.stderr and "No matching" in done.stderr:
        pytest.skip("no hatchling to build the wheel with (offline, not installed)")
    assert done.returncode == 0, done.stderr
    (wheel,) = tmp_path.glob("occplan-*.whl")
    with zipfile.ZipFile(wheel) as z:
        shipped = {n: z.read(n) for n in z.namelist() if n.startswith("occplan/rooms/")}
    expected = {f"occplan/rooms/{p.name}": p.read_bytes() for p in rooms_dir.glob("*.toml")}
    assert shipped == expected
    for text in shipped.values():
        assert tomllib.loads(text.decode())["format"] == "occplan-room/1"


@pytest.mark.parametrize(
    ("arg", "hint"),
    [
        ("rooms/paper-sim", "did you mean rooms/paper-sim.toml or the bundled room paper-sim?"),
        ("elsewhere/paper-sim", "did you mean the bundled room paper-sim?"),
        ("paper_sim", "did you mean the bundled room paper-sim?"),
        ("mine", "did you mean mine.json?"),
    ],
)
def test_a_room_name_without_its_suffix_suggests_the_file_or_the_bundled_room(
    arg: str, hint: str, tmp_path: Path, monkeypatch, capsys
) -> None:
    """`occplan validate rooms/paper-sim` (the suffix forgotten) names the file that exists and
    the bundled room, in the one error line (issue 12, section 5)."""
    (tmp_path / "rooms").mkdir()
    text = (REPO / "rooms" / "paper-sim.toml").read_text()
    (tmp_path / "rooms" / "paper-sim.toml").write_text(text)
    (tmp_path / "mine.json").write_text("{}")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as done:
        main(["regions", arg])
    err = capsys.readouterr().err.strip()
    assert done.value.code == 2 and len(err.splitlines()) == 1
    assert err.startswith(f"error: {arg}: file not found") and err.endswith(f"({hint})"), err


def test_a_count_without_a_set_picks_wall_mounts_spread_along_the_outline() -> None:
    """`--cameras 3` in retail-store (no set of three) is "spread evenly along the outline", so it
    picks wall mounts, none of the aisle heads a1..a5 inside the shop (it picked a2 before)."""
    import shapely

    from occplan.model.room import select_mounts

    room = load_room("retail-store")
    assert all(len(ids) != 3 for ids in room.camera_sets.values())
    picked = [m.id for m in select_mounts(room, 3)]
    assert picked == ["w1", "w5", "w9"]
    ring = room.outline.exterior
    assert all(ring.distance(shapely.Point(room.mount(m).position)) < 1e-9 for m in picked)
    assert [m.id for m in select_mounts(room, 5)] == list(room.camera_sets["aisles"])
