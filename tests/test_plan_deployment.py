"""`occplan plan ... --report DIR` writes DIR/deployment.toml, a room file of exactly the recommended
cameras that the other commands take as a user would give it: `track DIR/deployment.toml --cameras
all` re-simulates the recommendation and `regions DIR/deployment.toml` gives its coverage. The
plan's simulations are the planner fakes' stand-in (the point is the files, not the numbers)."""

from __future__ import annotations

import json

import pytest
from planner_fakes import EngineStandIn

from occplan.cli import main
from occplan.model.room import load_room
from occplan.planning import evaluate


def run_cli(args: list[str]) -> int:
    try:
        main(args)
    except SystemExit as exc:
        return 0 if exc.code is None else int(exc.code)
    return 0


@pytest.fixture
def planned(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(evaluate, "EngineEvaluator", EngineStandIn)
    out = tmp_path / "rep"
    args = ["plan", "paper-sim", "--target-rmse", "7", "--occluders", "40", "--max-cameras", "5"]
    args += ["--max-blind", "0.9", "--store", str(tmp_path / "s.sqlite")]
    assert run_cli([*args, "--report", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    return out, doc


def test_the_deployment_file_holds_exactly_the_recommended_cameras(planned):
    out, doc = planned
    room = load_room(out / "deployment.toml")
    rec = doc["recommendation"]
    assert room.mount_ids == tuple(d["mount"] for d in doc["deployment"])
    assert len(room.mounts) == rec["cameras"]
    assert room.requirements.max_blind_fraction == 0.9  # the plan's requirements, overrides too
    assert room.requirements.target_rmse == 7


def test_track_and_regions_take_the_deployment_file(planned, capsys):
    out, doc = planned
    path = str(out / "deployment.toml")
    args = ["track", path, "--cameras", "all", "--occluders", "5", "--steps", "20"]
    assert run_cli([*args, "--particles", "50", "--json"]) == 0
    tr = json.loads(capsys.readouterr().out)
    # the recommended cameras, each renamed to its mount (no options here: the same ids)
    assert tr["cameras"] == [d["mount"] for d in doc["deployment"]]
    assert tr["cameras"] == doc["recommendation"]["mounts"]
    assert run_cli(["regions", path, "--json"]) == 0
    reg = json.loads(capsys.readouterr().out)
    blind = next(g for g in doc["guarantees"] if g["kind"] == "blind_fraction")
    assert reg["coverage"]["blind_fraction"] == pytest.approx(blind["value"], abs=1e-9)


def test_bad_requirement_flags_fail_before_any_work(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(evaluate, "EngineEvaluator", EngineStandIn)
    code = run_cli(["plan", "paper-sim", "--target-rmse", "7", "--max-blind", "2"])
    assert code == 2
    err = capsys.readouterr().err
    assert "--max-blind" in err and "max_blind_fraction" not in err


def test_the_report_folder_holds_the_cad_and_gis_exports_of_the_deployment(planned):
    """placement.dxf and placement.geojson beside the report: one camera point per recommended
    camera, at its mount's coordinates (the deployment's), on the OCCPLAN-CAMERA layer."""
    import ezdxf

    out, doc = planned
    room = load_room(out / "deployment.toml")
    want = {m.id: m.position for m in room.mounts}
    points = [e for e in ezdxf.readfile(out / "placement.dxf").modelspace().query("POINT")]
    assert {e.dxf.layer for e in points} == {"OCCPLAN-CAMERA"}
    got = sorted((round(e.dxf.location.x, 9), round(e.dxf.location.y, 9)) for e in points)
    assert got == sorted((round(x, 9), round(y, 9)) for x, y in want.values())
    gj = json.loads((out / "placement.geojson").read_text())
    cams = [f for f in gj["features"] if f["properties"]["kind"] == "camera"]
    assert {f["properties"]["id"] for f in cams} == set(want)
    for f in cams:
        assert tuple(f["geometry"]["coordinates"]) == pytest.approx(want[f["properties"]["id"]])
