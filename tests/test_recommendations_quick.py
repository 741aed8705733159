"""The planner recommends on every sample room what it recommended before the speed work (issue 17).

`tests/golden/recommendations_quick.json` holds, per sample room, the quick-fidelity plan's
recommendation (camera set with its options, prior mode, cost; the best achievable when nothing
meets the target) as the commit named in the file gave it, with the command's arguments. It is
written by running this file's collecting code against that commit's tree:

    git worktree add /tmp/pl_base f4e4232
    python tests/test_recommendations_quick.py --write --pythonpath /tmp/pl_base --commit f4e4232

(the other tree's plans run in a subprocess from the temporary folder: `python -m` puts the working
directory first on sys.path). The test plans every room again with today's code and asserts the
same recommendation; a room whose entry carries a `note` may instead get a cheaper configuration
that meets the target (the note says why it moved). Every room is behind `slow`: the fastest
(l-shaped) took 47 s at f4e4232 under load 9; in-process today 412 s at load ~10, 58 s at load
3-5, 18-39 s at load 1-2; the others 3-21 minutes each under load 9-11 on the 2 shared cores
(retail-store 7 min at load 2-4).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
FIXTURE = HERE / "golden" / "recommendations_quick.json"
ROOMS = HERE.parent / "rooms"

#: Each sample room's plan: the README's target (3 units) in the paper's 100 x 100 rooms, one
#: person's diameter (12 in) in the paper's lab; the facility rooms as commit f4e4232 had them
#: (no catalogue, requirements or zones: f4e4232 cannot read today's files; the fixture keeps
#: their text), with the targets of docs/planner.md's examples and at most 8 cameras, so that each
#: quick plan takes minutes.
ROOM_ARGS: dict[str, list[str]] = {
    "paper-sim": ["--target-rmse", "3", "--occluders", "40"],
    "paper-sim-open": ["--target-rmse", "3", "--occluders", "40"],
    "paper-lab": ["--target-rmse", "12"],
    "l-shaped": ["--target-rmse", "1", "--max-cameras", "8"],
    "airport-lounge": ["--target-rmse", "1.5", "--max-cameras", "8"],
    "retail-store": ["--target-rmse", "1.5", "--occluders", "20:40", "--max-cameras", "8"],
}
#: Rooms planned from the file as the fixture's commit had it (stored in the fixture).
OLD_FILE = {"l-shaped", "airport-lounge", "retail-store"}
#: The room of the check's own test (no plan is run).
SOME_ROOM = "l-shaped"


def recommendation_of(doc: dict) -> dict:
    """What a plan recommends, from `occplan plan --json`: feasible or not, and the recommended
    (else the best achievable) configuration's cameras (option ids name model, aim and height),
    prior mode and cost; its RMSE_tr bound for information."""
    chosen = doc.get("recommendation") or doc.get("best_achievable") or {}
    return {
        "feasible": bool(doc.get("feasible")),
        "mounts": list(chosen.get("mounts", [])),
        "prior_mode": chosen.get("prior_mode"),
        "cost": chosen.get("cost"),
        "rmse_tr_upper": chosen.get("rmse_tr_upper"),
    }


def room_file(room: str, folder: Path) -> Path:
    """The room file planned: today's, or the fixture's copy of the commit's (`OLD_FILE`)."""
    if room not in OLD_FILE:
        return ROOMS / f"{room}.toml"
    path = folder / f"{room}.toml"
    path.write_text(json.loads(FIXTURE.read_text())["rooms"][room]["room_toml"])
    return path


def plan_args(room: str, store: Path) -> list[str]:
    return [
        "plan",
        str(room_file(room, store.parent)),
        *ROOM_ARGS[room],
        "--fidelity",
        "quick",
        "--json",
        "--store",
        str(store),
    ]


def collect_in_process(room: str, store: Path) -> dict:
    """Today's plan of `room` (the CLI in this process)."""
    from typer.testing import CliRunner

    from occplan.cli import app

    res = CliRunner().invoke(app, plan_args(room, store))
    assert res.exit_code in (0, 3), f"plan {room} exited {res.exit_code}: {res.output[-2000:]}"
    return recommendation_of(json.loads(res.stdout))


def collect_with(pythonpath: str, room: str, store: Path) -> dict:
    """The plan of `room` by the occplan found on `pythonpath` (another commit's tree), run on
    today's room file."""
    env = dict(os.environ, PYTHONPATH=pythonpath)
    cmd = [sys.executable, "-m", "occplan", *plan_args(room, store)]
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=tempfile.gettempdir())
    assert res.returncode in (0, 3), f"{cmd} exited {res.returncode}: {res.stderr[-2000:]}"
    return recommendation_of(json.loads(res.stdout))


def _same(new: dict, old: dict) -> bool:
    keys = ("feasible", "mounts", "prior_mode", "cost")
    return all(new[k] == old[k] for k in keys)


def _check(room: str, new: dict) -> None:
    entry = json.loads(FIXTURE.read_text())["rooms"][room]
    old = entry["recommendation"]
    if _same(new, old):
        return
    assert entry.get("note"), f"{room}: {new} instead of {old} (and no note says why)"
    assert new["feasible"] and old["cost"] is not None and new["cost"] <= old["cost"], (
        f"{room}: {new} is not a cheaper configuration meeting the target than {old}"
    )


@pytest.mark.slow
@pytest.mark.parametrize("room", sorted(ROOM_ARGS))
def test_every_sample_room_recommends_what_it_did_before_the_speed_work(room, tmp_path):
    _check(room, collect_in_process(room, tmp_path / "r.sqlite"))


def test_the_check_fails_on_another_recommendation():
    """A dearer or different configuration without a note is caught."""
    entry = json.loads(FIXTURE.read_text())["rooms"][SOME_ROOM]
    old = dict(entry["recommendation"])
    other = dict(old, mounts=old["mounts"][:-1] + ["zz"])
    with pytest.raises(AssertionError):
        _check(SOME_ROOM, other)


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser()
    ap.add_argument("--write", action="store_true", required=True)
    ap.add_argument("--pythonpath", required=True, help="the tree of the commit recorded")
    ap.add_argument("--commit", required=True)
    ap.add_argument("--rooms", nargs="*", default=sorted(ROOM_ARGS))
    ap.add_argument(
        "--from-json", type=Path, help="a folder of ROOM.json: that tree's `plan_args` output"
    )
    a = ap.parse_args()
    doc = json.loads(FIXTURE.read_text()) if FIXTURE.exists() else {"rooms": {}}
    doc["commit"] = a.commit
    for name in a.rooms:
        entry = {"args": ROOM_ARGS[name]}
        if name in OLD_FILE:
            entry["room_toml"] = (Path(a.pythonpath) / "rooms" / f"{name}.toml").read_text()
        doc["rooms"][name] = entry
        FIXTURE.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
        if a.from_json is not None:
            done = json.loads((a.from_json / f"{name}.json").read_text())
            entry["recommendation"] = recommendation_of(done)
        else:
            with tempfile.TemporaryDirectory() as tmp:
                entry["recommendation"] = collect_with(a.pythonpath, name, Path(tmp) / "r.sqlite")
        print(name, entry["recommendation"], flush=True)
        FIXTURE.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
