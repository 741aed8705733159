"""The ASIR tracker, one full run and the `track` command: sanity with perfect priors, determinism,
the importance density's regime statistics and κ, recovery from an impossible jump, the CLI."""

import json
import pickle

import numpy as np
import pytest
import shapely

from occplan.cli import main
from occplan.engine.run import RunResult, run_detailed, run_once
from occplan.errors import ParameterError
from occplan.model.camera import in_field_of_view, measurement_std, project
from occplan.model.motion import MotionParams
from occplan.model.room import load_room, room_from_dict
from occplan.model.scene import Scene
from occplan.model.sightline import people_block_span
from occplan.model.world import NaNCause, WorldTrace, resolve_cameras
from occplan.priors.produce import make_priors
from occplan.seeding import stream
from occplan.tracking import kernels
from occplan.tracking.filter import Tracker, TrackerSettings, track
from occplan.tracking.likelihood import NoInformation

ROOM = "rooms/paper-sim-open.toml"


@pytest.fixture(scope="module")
def room():
    return load_room(ROOM)


def test_perfect_priors_and_eight_cameras_track_closely(room):
    """Section 5's best case: every camera, people's positions known. The error stays near the
    measurement noise (σ_v/f · distance ≈ 1 unit at mid-room); far below RMSE_max."""
    rmses = []
    for seed in (1, 2):
        r = run_once(room, "n8", 40, "perfect", 250, seed, TrackerSettings(n_particles=400))
        rmses.append(r.rmse_tr)
        assert r.rmse_tr < 0.1 * r.rmse_max
        assert np.isfinite(r.rmse_tr)
    assert max(rmses) < 1.6


def test_more_information_helps(room):
    """Perfect priors beat no priors, and 8 cameras beat 2 (same worlds: common random numbers)."""
    s = TrackerSettings(n_particles=300)
    args = dict(n_occluders=40, steps=250, seed=3, settings=s)
    perfect8 = run_once(room, "n8", prior="perfect", **args).rmse_tr
    none8 = run_once(room, "n8", prior="none", **args).rmse_tr
    none2 = run_once(room, "n2", prior="none", **args).rmse_tr
    assert perfect8 < none8 < none2


def test_same_seed_same_result_and_tracker_stream_only_moves_the_filter(room):
    s = TrackerSettings(n_particles=200)
    a = run_detailed(room, "n4", 20, "sigma-v=8", 80, 5, s)
    b = run_detailed(room, "n4", 20, "sigma-v=8", 80, 5, s)
    assert np.array_equal(a.track.estimates, b.track.estimates)
    assert a.result.rmse_tr == b.result.rmse_tr
    # a different tracker stream changes the estimates, not the world
    c = track(room, a.cameras, a.trace, a.priors, s, stream(6, "tracker"))
    assert not np.array_equal(c.estimates, a.track.estimates)


@pytest.mark.parametrize("name", ["stratified", "residual", "multinomial"])
def test_every_resampler_tracks(room, name):
    r = run_once(
        room, "n4", 20, "perfect", 120, 7, TrackerSettings(n_particles=300, resampler=name)
    )
    assert r.rmse_tr < 3.0


def _tracker(room, cams, settings, seed=0):
    return Tracker(room, cams, settings, np.random.default_rng(seed))


def test_importance_density_regimes(room):
    """Away from the target: MTT w.p. β2, CT w.p. λ2, W (stays put, keeps its speed) otherwise; at
    the target β1, λ1. A move has length s on average plus noise, and s is smoothed with φ."""
    cams = resolve_cameras(room, "n4")
    mp = MotionParams()
    tr = _tracker(room, cams, TrackerSettings(n_particles=20_000))
    n = 20_000
    tr.x = np.tile([50.0, 50.0], (n, 1))
    tr.tau = np.tile([80.0, 50.0], (n, 1))  # far: not reached
    tr.s = np.full(n, 1.0)
    tr.propagate(np.arange(n))
    share = np.bincount(tr.regime, minlength=3) / n
    assert share == pytest.approx([mp.beta2, mp.lambda2, 1 - mp.beta2 - mp.lambda2], abs=0.01)
    wait = tr.regime == 2
    assert np.all(tr.x[wait] == [50.0, 50.0]) and np.all(tr.s[wait] == 1.0)
    mtt = tr.regime == 0
    assert np.all(tr.tau[mtt] == [80.0, 50.0])
    assert tr.x[mtt, 0].mean() == pytest.approx(51.0, abs=0.02)
    step = np.hypot(tr.x[mtt, 0] - 50, tr.x[mtt, 1] - 50)
    assert np.allclose(tr.s[mtt], (1 - mp.phi) + mp.phi * step)
    # at the target
    tr.x = np.tile([50.0, 50.0], (n, 1))
    tr.tau = np.tile([50.5, 50.0], (n, 1))
    tr.s = np.full(n, 1.0)
    tr.propagate(np.arange(n))
    share = np.bincount(tr.regime, minlength=3) / n
    assert share == pytest.approx([mp.beta1, mp.lambda1, 1 - mp.beta1 - mp.lambda1], abs=0.01)
    ct = tr.regime == 1
    assert room.outline.contains(shapely.MultiPoint(tr.tau[ct]))


def test_kappa_is_the_mean_of_the_importance_density(room):
    """κ = E[x(t) | u(t-1)]: the Monte Carlo mean of propagated copies, at the room centre (where
    the mean direction to a new target is 0 by symmetry)."""
    cams = resolve_cameras(room, "n4")
    tr = _tracker(room, cams, TrackerSettings(n_particles=1), seed=1)
    for tau in ([80.0, 62.0], [50.6, 50.3]):  # not reached / reached
        tr.x = np.array([[50.0, 50.0]])
        tr.tau = np.array([tau])
        tr.s = np.array([1.0])
        kappa = tr.predicted()[0]
        n = 40_000
        base = (tr.x.copy(), tr.tau.copy(), tr.s.copy())
        tr.x, tr.tau, tr.s = (np.repeat(v, n, axis=0) for v in base)
        tr.propagate(np.arange(n))
        mean = tr.x.mean(axis=0)
        se = tr.x.std(axis=0) / np.sqrt(n)
        assert np.all(np.abs(mean - kappa) < 5 * se + 0.01), (tau, mean, kappa)
        tr.x, tr.tau, tr.s = base


def _scripted_trace(room, cams, path, seed=0):
    """A world trace with no people, measured by eqs. 1-2, the object on `path`."""
    rng = np.random.default_rng(seed)
    T = len(path)
    fov = in_field_of_view(cams, path)
    z = project(cams, path) + measurement_std(cams, path) * rng.standard_normal((T, len(cams)))
    z[~fov] = np.nan
    causes = np.where(fov, NaNCause.SEEN, NaNCause.FOV).astype(np.int8)
    return WorldTrace(
        object_positions=path,
        occluder_positions=np.zeros((T, 0, 2)),
        measurements=z,
        causes=causes,
        camera_ids=tuple(cams.ids),
        diameter=room.crowd.diameter,
        seed=seed,
        steps=T,
    )


def test_recovers_when_no_particle_is_consistent(room):
    """The object jumps from (10, 10), seen by c4 and c6 only, to (90, 90), seen by c2 and c8 only:
    no particle can explain c2 seeing it, so the cloud is re-seeded (counted) instead of NaN."""
    cams = resolve_cameras(room, "n4-mid")
    rng = np.random.default_rng(3)
    a = np.array([10.0, 10.0]) + 0.1 * rng.standard_normal((15, 2))
    b = np.array([90.0, 90.0]) + 0.1 * rng.standard_normal((15, 2))
    trace = _scripted_trace(room, cams, np.vstack([a, b]))
    pri = make_priors(trace, "none", room, stream(0, "priors"))
    res = track(room, cams, trace, pri, TrackerSettings(n_particles=300), stream(0, "tracker"))
    assert res.recoveries >= 1
    assert np.all(np.isfinite(res.estimates))
    assert np.linalg.norm(res.estimates[-1] - [90.0, 90.0]) < 3.0
    assert np.linalg.norm(res.estimates[14] - [10.0, 10.0]) < 3.0


def test_starts_from_the_first_measurements(room):
    cams = resolve_cameras(room, "n4")
    path = np.array([[37.0, 61.0]])
    trace = _scripted_trace(room, cams, path)
    tr = _tracker(room, cams, TrackerSettings(n_particles=500))
    est = tr.step(trace.measurements[0], NoInformation())
    assert np.linalg.norm(est - path[0]) < 2.5
    assert tr.recoveries == 0


def test_settings_and_inputs_are_checked(room):
    """Bad values name the API parameter (the CLI prints its own flag for it)."""
    with pytest.raises(ParameterError, match="^n_particles: must be at least 1") as exc:
        TrackerSettings(n_particles=0)
    assert exc.value.parameter == "n_particles"
    with pytest.raises(ParameterError, match="^resampler: unknown scheme 'nope'"):
        TrackerSettings(resampler="nope")
    s = TrackerSettings(n_particles=10)
    assert TrackerSettings.from_dict(json.loads(json.dumps(s.to_dict()))) == s
    d = run_detailed(room, "n4", 5, "none", 10, 1, s)
    with pytest.raises(ParameterError, match="other cameras"):
        track(room, resolve_cameras(room, "n4-mid"), d.trace, d.priors, s, stream(1, "tracker"))
    with pytest.raises(ParameterError, match="^rng: .*Generator"):
        track(room, d.cameras, d.trace, d.priors, s, None)
    with pytest.raises(ParameterError, match="^steps: must be at least 1"):
        run_once(room, "n4", 5, "none", 0, 1, s)


def test_one_scene_serves_the_whole_run_and_changes_no_number(room):
    """The room's geometry for a camera set is derived once (a `Scene`) and handed to the world,
    the priors and the tracker; a run given a scene gives the same numbers as one that builds its
    own, and its visibility map and free floor are the scene's. A scene of other cameras is refused."""
    s = TrackerSettings(n_particles=100)
    scene = Scene(room, "n4")
    a = run_detailed(room, "n4", 10, "sigma-v=8", 40, 4, s, scene=scene)
    b = run_detailed(room, "n4", 10, "sigma-v=8", 40, 4, s)
    np.testing.assert_array_equal(a.track.estimates, b.track.estimates)
    np.testing.assert_array_equal(a.priors.means, b.priors.means)
    assert a.result.rmse_tr == b.result.rmse_tr
    tracker = Tracker(room, scene.cameras, s, stream(4, "tracker"), scene=scene)
    assert tracker.visibility is scene.visibility and tracker.space is scene.object_space
    assert scene.free_space(room.crowd.diameter / 2.0) is scene.free_space(room.crowd.diameter / 2)
    with pytest.raises(ParameterError, match="^scene: "):
        run_once(room, "n2", 10, "none", 20, 4, s, scene=scene)


def _at_one_height(room, h: float):
    """The room with cameras, people and the target's visible point all at height h: the 2.5-D
    rule reduces to the paper's (people block the whole sight line, t0 = 0)."""
    d = room.to_dict()
    d["camera_model"]["height"] = h
    d["crowd"]["height"] = h
    d["target"]["height"] = h
    d["target"]["visible_height"] = h
    return room_from_dict(d)


@pytest.mark.parametrize("prior", ["sigma-v=8", "perfect"])
def test_heights_that_reduce_to_2d_track_the_same_numbers(room, prior):
    """Mounting heights with t0 = 0 for every camera give the 2-D run's numbers, bit for bit."""
    high = _at_one_height(room, 1.7)
    assert room.is_2d and not high.is_2d
    s = TrackerSettings(n_particles=100)
    a = run_detailed(room, "n4", 10, prior, 40, 5, s)
    b = run_detailed(high, "n4", 10, prior, 40, 5, s)
    np.testing.assert_array_equal(a.track.estimates, b.track.estimates)
    assert a.result.rmse_tr == b.result.rmse_tr


def test_a_high_camera_tracker_lets_people_block_only_near_the_object():
    """retail-store's cameras hang above the people: the tracker's likelihood uses the part of each
    sight line below their heads (issue 13), the same span as the world's PEOPLE cause."""
    room = load_room("rooms/retail-store.toml")
    scene = Scene(room, 4)
    tracker = Tracker(
        room, scene.cameras, TrackerSettings(n_particles=50), stream(1, "tracker"), scene=scene
    )
    lo, hi = people_block_span(scene.cameras, room.crowd_height, room.visible_height)
    assert np.all(lo > 0.5) and np.all(hi == 1.0)
    np.testing.assert_array_equal(tracker.like.cams[:, kernels.TLO], lo)
    np.testing.assert_array_equal(tracker.like.cams[:, kernels.THI], hi)


def test_run_result_round_trips_and_run_once_is_picklable(room):
    r = run_once(room, "n2", 10, "sigma-v=8", 30, 2, TrackerSettings(n_particles=100))
    d = json.loads(json.dumps(r.to_dict()))
    assert RunResult.from_dict(d) == r
    assert set(r.visibility) == {"c1", "c3"}
    assert set(r.visibility["c1"]) == {"seen", "fov", "static", "people", "missed"}
    assert pickle.loads(pickle.dumps(run_once)) is run_once
    with pytest.raises(ParameterError, match="unknown world option"):
        run_once(room, "n2", 10, "none", 30, 2, bogus=1)


def _run_cli(argv):
    try:
        main(argv)
    except SystemExit as e:  # typer's standalone mode exits 0 after a command
        assert e.code in (0, None)


def test_track_command_json(capsys, tmp_path):
    png = tmp_path / "track.png"
    _run_cli(
        [
            "track", ROOM, "--cameras", "n4", "--occluders", "10", "--prior", "perfect",
            "--particles", "100", "--steps", "40", "--runs", "2", "--seed", "3", "--json",
            "--plot", str(png),
        ]
    )  # fmt: skip
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {
        "rmse_tr", "rmse_tr_runs", "rmse_tr_ci95", "rmse_occ", "rmse_max", "prior", "cameras",
        "occluders", "particles", "steps", "runs", "seed", "derived_seeds", "recoveries", "seconds",
        "ms_per_step", "p95_error", "track_loss", "track_loss_distance", "anees", "anees_bounds",
        "zones", "occlusion_region", "robust_priors", "erf", "perfect_softness",
    }  # fmt: skip
    assert (
        out["occlusion_region"],
        out["robust_priors"],
        out["erf"],
        out["perfect_softness"],
    ) == ("rectangle", False, "fast", 0.0)
    assert len(out["rmse_tr_runs"]) == 2
    assert out["rmse_tr"] == pytest.approx(np.mean(out["rmse_tr_runs"]))
    lo, hi = out["rmse_tr_ci95"]
    assert lo <= out["rmse_tr"] <= hi
    assert out["cameras"] == ["c1", "c3", "c5", "c7"] and out["rmse_occ"] == 0.0
    assert png.stat().st_size > 10_000


def test_track_command_bad_input(capsys):
    with pytest.raises(SystemExit) as e:
        main(["track", ROOM, "--prior", "sigma-v=-1", "--steps", "5"])
    assert e.value.code == 2
    assert "sigma-v" in capsys.readouterr().err
