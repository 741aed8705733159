"""The metrics beside RMSE_tr (occplan.engine.metrics): P95, track loss, per-zone RMSE/P95/DORI
probability and ANEES, each against a plain per-step loop over a run's trace and estimates."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import shapely
from shapely.geometry import Point, box
from typer.testing import CliRunner

from occplan.engine.config import RunConfig
from occplan.engine.metrics import (
    anees_bounds,
    average_nees,
    nees,
    pixel_densities,
    run_metrics,
)
from occplan.engine.run import RunResult, run_detailed
from occplan.engine.summary import RunRecord, summarize
from occplan.model.requirements import Requirements, Zone, pixel_density
from occplan.model.scene import Scene
from occplan.model.world import NaNCause, simulate_world
from occplan.priors.produce import make_priors
from occplan.seeding import stream
from occplan.tracking.filter import TrackerSettings, track

SMALL = TrackerSettings(n_particles=200)


# -- oracles: one step, one camera at a time --------------------------------------------------


def _percentile_95(values: list[float]) -> float:
    """Linear interpolation between order statistics (rank (n - 1) p), by hand."""
    xs = sorted(values)
    rank = 0.95 * (len(xs) - 1)
    lo = math.floor(rank)
    hi = min(lo + 1, len(xs) - 1)
    return xs[lo] + (rank - lo) * (xs[hi] - xs[lo])


def _oracle(room, cams, trace, est):
    errs = [math.dist(est[t], trace.object_positions[t]) for t in range(len(est))]
    dist = room.requirements.track_loss_distance or 2.0 * room.crowd.diameter
    zones = {}
    for zone in room.zones:
        in_zone = [
            t for t in range(len(est)) if zone.polygon.contains(Point(*trace.object_positions[t]))
        ]
        e = [errs[t] for t in in_zone]
        dori_steps = 0
        for t in in_zone:
            for i in range(len(cams)):
                cause = trace.causes[t, i]
                clear = cause in (NaNCause.SEEN, NaNCause.MISSED)
                plan = math.dist(cams.positions[i], trace.object_positions[t])
                slant = math.hypot(plan, cams.heights[i] - room.target_height)
                px = pixel_density(float(cams.focal_px[i]), slant, room.units)
                if clear and px >= zone.px_per_m:
                    dori_steps += 1
                    break
        zones[zone.name] = {
            "rmse": math.sqrt(sum(x * x for x in e) / len(e)),
            "p95": _percentile_95(e),
            "dori_probability": dori_steps / len(in_zone),
            "steps": len(in_zone),
        }
    return {
        "p95_error": _percentile_95(errs),
        "track_loss": sum(x > dist for x in errs) / len(errs),
        "track_loss_distance": dist,
        "zones": zones,
    }


def _with_zones(room, *zones):
    return dataclasses.replace(room, zones=tuple(zones))


@pytest.fixture(scope="module")
def zoned_run(paper_sim):
    """A short run of the paper room with two zones (west half, a corner) asking 5 px/m."""
    room = _with_zones(
        paper_sim,
        Zone("west", box(0, 0, 50, 100), min_px_per_m=5.0),
        Zone("corner", box(0, 0, 30, 30), dori="detect"),
    )
    return room, run_detailed(room, 4, 20, "none", 300, 11, SMALL)


def test_p95_track_loss_and_zones_match_a_step_by_step_oracle(zoned_run):
    room, d = zoned_run
    want = _oracle(room, d.cameras, d.trace, d.track.estimates)
    got = d.result
    assert got.p95_error == pytest.approx(want["p95_error"], rel=1e-12)
    assert got.track_loss == pytest.approx(want["track_loss"], abs=0)
    assert got.track_loss_distance == want["track_loss_distance"]
    assert set(got.zones) == {"west", "corner"}
    for name, z in want["zones"].items():
        assert got.zones[name]["steps"] == z["steps"] > 0
        for k in ("rmse", "p95", "dori_probability"):
            assert got.zones[name][k] == pytest.approx(z[k], rel=1e-12), (name, k)


def test_the_room_s_track_loss_distance_is_used(paper_sim_open):
    room = dataclasses.replace(paper_sim_open, requirements=Requirements(track_loss_distance=0.5))
    d = run_detailed(room, 4, 0, "none", 80, 2, SMALL)
    want = _oracle(room, d.cameras, d.trace, d.track.estimates)
    assert d.result.track_loss_distance == 0.5
    assert d.result.track_loss == pytest.approx(want["track_loss"], abs=0)
    assert d.result.track_loss > 0  # with half a unit, some steps are lost


def test_zones_leave_rmse_and_the_other_numbers_unchanged(zoned_run, paper_sim):
    room, d = zoned_run
    plain = run_detailed(paper_sim, 4, 20, "none", 300, 11, SMALL).result
    assert plain.zones == {}
    assert plain.rmse_tr == d.result.rmse_tr
    assert plain.p95_error == d.result.p95_error
    assert plain.anees == d.result.anees


def test_dori_probability_is_zero_beyond_any_camera_and_the_clear_share_at_zero(zoned_run):
    room, d = zoned_run
    trace, floor = d.trace, box(0, 0, 100, 100)
    rooms = _with_zones(
        room, Zone("sharp", floor, min_px_per_m=1e9), Zone("any", floor, min_px_per_m=0.0)
    )
    z = run_metrics(rooms, d.cameras, trace, d.track.estimates, d.track.covariances).zones
    assert z["sharp"]["dori_probability"] == 0.0
    inside = shapely.contains_xy(floor, *trace.object_positions.T)
    clear = [
        any(c in (NaNCause.SEEN, NaNCause.MISSED) for c in trace.causes[t])
        for t in range(trace.steps)
        if inside[t]
    ]
    assert z["any"]["dori_probability"] == pytest.approx(sum(clear) / len(clear), abs=0)
    assert 0 < z["any"]["dori_probability"] < 1  # people and the pillar block some steps


def test_a_zone_without_a_density_has_no_dori_probability_and_an_unvisited_zone_no_numbers(
    zoned_run,
):
    room, d = zoned_run
    rooms = _with_zones(
        room,
        Zone("rmse only", box(0, 0, 100, 100), max_rmse=3.0),
        Zone("away", box(60, 60, 61, 61)),
    )
    z = run_metrics(rooms, d.cameras, d.trace, d.track.estimates, d.track.covariances).zones
    assert z["rmse only"]["steps"] == d.trace.steps
    assert z["rmse only"]["rmse"] == pytest.approx(d.result.rmse_tr, rel=1e-12)
    assert math.isnan(z["rmse only"]["dori_probability"])
    assert z["away"]["steps"] == 0
    assert all(math.isnan(z["away"][k]) for k in ("rmse", "p95", "dori_probability"))


def test_pixel_density_uses_the_slant_distance_in_metres(rooms_dir):
    from occplan.model.room import load_room

    room = load_room(rooms_dir / "retail-store.toml")
    cams = Scene(room, "all").cameras
    assert cams.has_height and room.target_height > 0
    pts = np.array([[3.0, 2.0], [15.0, 16.0], [27.0, 1.0]])
    got = pixel_densities(room, cams, pts)
    for t, p in enumerate(pts):
        for i in range(len(cams)):
            slant = math.hypot(
                math.dist(cams.positions[i], p), cams.heights[i] - room.target_height
            )
            assert got[t, i] == pytest.approx(
                pixel_density(float(cams.focal_px[i]), slant, room.units), rel=1e-12
            )


# -- ANEES --------------------------------------------------------------------------------------


def test_nees_matches_the_inverse_per_step_and_skips_degenerate_covariances():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(50, 2, 2))
    P = A @ A.transpose(0, 2, 1) + 0.1 * np.eye(2)
    e = rng.normal(size=(50, 2))
    P[7] = np.zeros((2, 2))  # one point
    P[9] = np.outer([1.0, 2.0], [1.0, 2.0])  # one line
    P[11, 0, 0] = np.nan
    n = nees(e, P)
    for t in range(50):
        if t in (7, 9, 11):
            assert math.isnan(n[t])
        else:
            assert n[t] == pytest.approx(e[t] @ np.linalg.inv(P[t]) @ e[t] / 2, rel=1e-9)
    value, skipped = average_nees(e, P)
    assert skipped == 3
    assert value == pytest.approx(np.nanmean(n))


def test_anees_bounds_hold_a_consistent_filter_95_percent_of_the_time():
    rng = np.random.default_rng(2)
    runs, steps, reps = 2, 25, 2000
    lo, hi = anees_bounds(runs, steps)
    assert lo < 1 < hi
    L = np.array([[2.0, 0.0], [0.7, 0.5]])
    P = np.broadcast_to(L @ L.T, (runs * steps, 2, 2))
    inside = 0
    for _ in range(reps):
        e = rng.normal(size=(runs * steps, 2)) @ L.T
        inside += lo <= average_nees(e, P)[0] <= hi
    assert inside / reps == pytest.approx(0.95, abs=0.015)
    # an overconfident covariance (a tenth of the true one) gives ten times the ANEES
    e = rng.normal(size=(5000, 2)) @ L.T
    assert average_nees(e, np.broadcast_to(L @ L.T / 10, (5000, 2, 2)))[0] == pytest.approx(
        10, rel=0.1
    )
    assert anees_bounds(10, 4000)[1] - anees_bounds(10, 4000)[0] < hi - lo


def test_anees_is_near_one_for_a_well_specified_filter(paper_sim_open):
    """Open room, no people, many particles: the posterior's spread matches its error."""
    d = run_detailed(paper_sim_open, 4, 0, "none", 200, 3, TrackerSettings(n_particles=2000))
    assert d.track.covariances.shape == (200, 2, 2)
    assert math.isfinite(d.result.anees)
    assert 0.5 < d.result.anees < 2.0
    assert d.result.anees_skipped <= 2


def test_anees_is_far_above_one_when_the_filter_trusts_its_cameras_too_much(paper_sim_open):
    """The world's cameras have the room's noise; the filter is told a tenth of it."""
    room = paper_sim_open
    scene = Scene(room, 4)
    cams = scene.cameras
    trace = simulate_world(room, cams, 0, 200, 3, scene=scene)
    pri = make_priors(trace, "none", room, stream(3, "priors"), scene=scene)
    told = dataclasses.replace(
        cams,
        sigma_read=cams.sigma_read / 10,
        sigma_pos=cams.sigma_pos / 10,
        sigma_theta=cams.sigma_theta / 10,
    )
    res = track(room, told, trace, pri, TrackerSettings(n_particles=2000), stream(3, "tracker"))
    m = run_metrics(room, cams, trace, res.estimates, res.covariances)
    assert m.anees > 20


# -- results, summaries and the CLI -------------------------------------------------------------


def test_run_results_round_trip_and_old_records_read_as_missing(zoned_run):
    _, d = zoned_run
    r = d.result
    back = RunResult.from_dict(json.loads(json.dumps(r.to_dict())))
    assert back == r
    z = dict(r.zones)
    z["never"] = {"rmse": math.nan, "p95": math.nan, "dori_probability": math.nan, "steps": 0}
    stored = dataclasses.replace(r, zones=z).to_dict()
    stored["zones"]["never"] = {"rmse": None, "p95": None, "dori_probability": None, "steps": 0}
    back = RunResult.from_dict(stored)
    assert math.isnan(back.zones["never"]["rmse"]) and back.zones["never"]["steps"] == 0
    old = {
        k: v
        for k, v in r.to_dict().items()
        if k
        not in {"p95_error", "track_loss", "track_loss_distance", "anees", "anees_skipped", "zones"}
    }
    back = RunResult.from_dict(old)
    assert math.isnan(back.p95_error) and math.isnan(back.anees) and back.zones == {}


def test_a_sweep_summary_averages_the_new_metrics_and_the_zones(zoned_run):
    _, d = zoned_run
    cfg = RunConfig("ab" * 32, ("c1",), "none", 1, 1, 1, "systematic", 0, 0)
    a = d.result
    b = dataclasses.replace(
        a,
        p95_error=a.p95_error + 2,
        anees=a.anees + 1,
        zones={n: {**z, "rmse": z["rmse"] + 2} for n, z in a.zones.items()},
    )
    (s,) = summarize(
        [RunRecord(cfg, a, False), RunRecord(dataclasses.replace(cfg, seed=1), b, False)]
    )
    assert s.extra["p95_error"] == pytest.approx(a.p95_error + 1)
    assert s.extra["anees"] == pytest.approx(a.anees + 0.5)
    assert s.zones["west"]["rmse"] == pytest.approx(a.zones["west"]["rmse"] + 1)
    doc = s.to_dict()
    assert {"p95_error", "track_loss", "anees", "zones"} <= set(doc)


def test_track_json_reports_the_new_metrics(rooms_dir):
    from occplan.cli import app

    args = ["track", str(rooms_dir / "paper-sim-open.toml"), "--cameras", "4", "--occluders", "5"]
    res = CliRunner().invoke(
        app, [*args, "--steps", "60", "--particles", "100", "--runs", "2", "--json"]
    )
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    for key in ("p95_error", "track_loss", "track_loss_distance", "anees", "anees_bounds"):
        assert key in doc, key
    assert doc["zones"] == {}
    lo, hi = doc["anees_bounds"]
    assert lo < 1 < hi
    assert isinstance(doc["p95_error"], float) and isinstance(doc["anees"], float)
    text = CliRunner().invoke(app, [*args, "--steps", "60", "--particles", "100"])
    assert text.exit_code == 0, text.output
    assert "P95" in text.stdout and "ANEES" in text.stdout and "track loss" in text.stdout


def test_track_and_sweep_report_the_zones_of_a_room_file(rooms_dir, tmp_path):
    """retail-store.toml's [[zones]]: per-zone numbers in track --json and the sweep's CSV."""
    import csv

    from occplan.cli import app
    from occplan.model.room import load_room

    path = str(rooms_dir / "retail-store.toml")
    names = [z.name for z in load_room(path).zones]
    assert names
    small = ["--cameras", "4", "--occluders", "5", "--steps", "40", "--particles", "100"]
    res = CliRunner().invoke(app, ["track", path, *small, "--json"])
    assert res.exit_code == 0, res.output
    zones = json.loads(res.stdout)["zones"]
    assert list(zones) == names
    for z in zones.values():
        assert set(z) == {"rmse", "p95", "dori_probability", "steps"}
    assert sum(z["steps"] for z in zones.values()) > 0
    text = CliRunner().invoke(app, ["track", path, *small])
    assert "DORI probability" in text.stdout and names[0] in text.stdout
    out = tmp_path / "sweep"
    args = ["sweep", path, *small, "--runs", "1", "--workers", "1"]
    res = CliRunner().invoke(app, [*args, "--store", str(tmp_path / "s.sqlite"), "--out", str(out)])
    assert res.exit_code == 0, res.output
    (row,) = list(csv.DictReader((out / "sweep.csv").open()))
    for key in ("p95_error", "track_loss", "anees", *(f"zone:{n}:rmse" for n in names)):
        assert key in row, key
    assert float(row["p95_error"]) > 0
    doc = json.loads((out / "sweep.json").read_text())
    assert list(doc["configurations"][0]["zones"]) == names
