"""Occluder priors (occplan.priors: produce, occluder_priors, kalman): spellings, the extremes, the KF
against a textbook oracle, NEES consistency, one spec per mode from every edge, the `priors` command."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from occplan.errors import ParameterError
from occplan.model.motion import FreeSpace
from occplan.model.room import load_room
from occplan.model.scene import Scene
from occplan.model.world import WorldTrace, simulate_motion
from occplan.prior_spec import PriorMode, PriorSpec, parse_prior
from occplan.priors.kalman import kalman_track, matched_process_noise
from occplan.priors.occluder_priors import rmse_max
from occplan.priors.produce import make_priors

ROOMS = Path(__file__).resolve().parents[1] / "rooms"


@pytest.fixture(scope="module")
def room():
    return load_room(ROOMS / "paper-sim-open.toml")


@pytest.fixture(scope="module")
def trace(room):
    m = simulate_motion(room, 40, 1500, seed=21)
    T = len(m.object_positions)
    return WorldTrace(
        m.object_positions,
        m.occluder_positions,
        np.zeros((T, 0)),
        np.zeros((T, 0), dtype=np.int8),
        (),
        m.diameter,
        21,
        T,
    )


@pytest.mark.parametrize("text", ["none", "perfect", "sigma-v=8", "sigma-v=2.5", "visual-hull"])
def test_prior_spelling_round_trips(text):
    assert str(parse_prior(text)) == text
    assert parse_prior(str(parse_prior(text))) == parse_prior(text)


@pytest.mark.parametrize("text", ["sigma-v=0", "sigma-v=-1", "sigma-v=x", "sigma-v=inf", "gauss"])
def test_bad_prior_spellings_fail_in_one_line(text):
    with pytest.raises(ParameterError, match="^prior: ") as exc:
        parse_prior(text)
    assert exc.value.parameter == "prior" and "\n" not in str(exc.value)


def test_perfect_and_none_extremes(trace, room):
    rng = np.random.default_rng(0)
    perfect = make_priors(trace, "perfect", room, rng)
    assert perfect.spec == PriorSpec(PriorMode.PERFECT) and perfect.rmse_occ == 0.0
    np.testing.assert_array_equal(perfect.means, trace.occluder_positions)
    assert not perfect.covs.any() and perfect.valid.all()
    none = make_priors(trace, "none", room, rng)
    assert none.spec.mode is PriorMode.NONE
    assert none.rmse_occ == none.rmse_max == perfect.rmse_max
    np.testing.assert_allclose(none.means[5, 3], room.free_centroid)


def test_rmse_max_is_the_2d_rms_distance_to_the_free_centroid(room):
    # people on a circle of radius 7 around the centroid, and one at the centroid: RMS = 7 sqrt(3/4)
    c = room.free_centroid
    ang = np.linspace(0, 2 * np.pi, 3, endpoint=False)
    occ = np.concatenate([c + 7 * np.c_[np.cos(ang), np.sin(ang)], c[None]])[None].repeat(4, 0)
    tr = WorldTrace(np.zeros((4, 2)), occ, np.zeros((4, 0)), np.zeros((4, 0), np.int8), (), 1, 0, 4)
    assert rmse_max(tr, room) == pytest.approx(7 * np.sqrt(3 / 4))


def _textbook_kf(y, q_pos, q_vel, r, v0):
    """One occluder, both axes jointly: plain matrix KF (x = [px, py, vx, vy])."""
    F = np.block([[np.eye(2), np.eye(2)], [np.zeros((2, 2)), np.eye(2)]])
    q = np.array([[q_pos + q_vel / 3, q_vel / 2], [q_vel / 2, q_vel]])
    Q = np.kron(q, np.eye(2))
    H = np.hstack([np.eye(2), np.zeros((2, 2))])
    x = np.r_[y[0], 0, 0]
    P = np.diag([r, r, v0, v0])
    out, covs = [x[:2].copy()], [P[:2, :2].copy()]
    for t in range(1, len(y)):
        x, P = F @ x, F @ P @ F.T + Q
        S = H @ P @ H.T + r * np.eye(2)
        K = P @ H.T @ np.linalg.inv(S)
        x = x + K @ (y[t] - H @ x)
        P = (np.eye(4) - K @ H) @ P
        out.append(x[:2].copy())
        covs.append(P[:2, :2].copy())
    return np.array(out), np.array(covs)


def test_vectorised_kf_matches_a_textbook_kf(trace):
    truth = trace.occluder_positions[:300, :5]
    means, cov = kalman_track(truth, 6.0, np.random.default_rng(3), q_pos=0.1, q_vel=0.02, v0=0.5)
    y = truth + 6.0 * np.random.default_rng(3).standard_normal(truth.shape)
    for m in range(5):
        ref, ref_cov = _textbook_kf(y[:, m], 0.1, 0.02, 36.0, 0.5)
        np.testing.assert_allclose(means[:, m], ref, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(cov, ref_cov, rtol=1e-9, atol=1e-12)


def test_kf_priors_are_consistent_nees_near_two(trace, room):
    """Normalised estimation error squared of the 2-D position, averaged over steps and people."""
    for s in (2.0, 8.0):
        p = make_priors(trace, PriorSpec.sensors(s), room, np.random.default_rng(4))
        e = p.means - trace.occluder_positions
        nees = np.einsum("tki,tkij,tkj->tk", e, np.linalg.inv(p.covs), e)
        assert 1.7 < nees.mean() < 2.4, (s, nees.mean())


def test_kf_filters_the_virtual_measurements(trace, room):
    rmse = {}
    for s in (1.0, 4.0, 8.0, 16.0):
        p = make_priors(trace, f"sigma-v={s:g}", room, np.random.default_rng(5))
        assert p.spec == PriorSpec.sensors(s) and p.valid.all() and p.means.shape == (1500, 40, 2)
        rmse[s] = p.rmse_occ
        assert p.rmse_occ < s * np.sqrt(2)  # better than the raw measurements (2-D RMS = s √2)
    assert rmse[1.0] < rmse[4.0] < rmse[8.0] < rmse[16.0] < rmse_max(trace, room)


def test_matched_process_noise_follows_the_motion(room):
    q_pos, q_vel = matched_process_noise(room.crowd, FreeSpace(room, 3.33 / 2))
    assert q_pos == pytest.approx(room.crowd.motion_noise**2)
    # q_vel = s³ / L̄: a mean leg in a 100 x 100 room is about half its side
    assert 1 / 70 < q_vel < 1 / 35


def test_priors_are_deterministic_per_rng(trace, room):
    a = make_priors(trace, "sigma-v=8", room, np.random.default_rng(9))
    b = make_priors(trace, "sigma-v=8", room, np.random.default_rng(9))
    np.testing.assert_array_equal(a.means, b.means)


def test_every_spelling_of_a_mode_gives_the_same_priors(trace, room):
    """The command line's `sigma-v=8`, the room file's `sensors` mode and a spec in code are one
    value, and give the same priors for the same stream; with or without a shared scene."""
    by_text = make_priors(trace, "sigma-v=8", room, np.random.default_rng(2))
    by_spec = make_priors(trace, PriorSpec.sensors(8.0), room, np.random.default_rng(2))
    scene = Scene(room, [])
    by_scene = make_priors(trace, "Sigma_V = 8", room, np.random.default_rng(2), scene=scene)
    assert by_text.spec == by_spec.spec == by_scene.spec
    assert by_text.spec in [c.spec for c in room.costs.prior_modes]  # `sensors`, sigma_v = 8
    np.testing.assert_array_equal(by_text.means, by_spec.means)
    np.testing.assert_array_equal(by_text.means, by_scene.means)
    assert by_text.rmse_occ == by_scene.rmse_occ
    other = load_room(ROOMS / "paper-sim.toml")
    with pytest.raises(ParameterError, match="scene"):
        make_priors(trace, "none", other, np.random.default_rng(2), scene=scene)


def test_priors_command_json(capsys):
    from occplan.cli import main

    main(["priors", str(ROOMS / "paper-sim-open.toml"), "--sigma-v", "8", "--steps", "300",
          "--occluders", "10", "--seed", "3", "--json"])  # fmt: skip
    doc = json.loads(capsys.readouterr().out)
    assert {"rmse_occ", "rmse_max", "occluders", "steps", "sigma_v", "seed"} <= set(doc)
    assert doc["sigma_v"] == 8 and doc["occluders"] == 10 and doc["seed"] == 3
    assert 0 < doc["rmse_occ"] < doc["rmse_max"]
    main(["priors", str(ROOMS / "paper-sim-open.toml"), "--mode", "none", "--steps", "300",
          "--occluders", "10", "--seed", "3", "--json"])  # fmt: skip
    none = json.loads(capsys.readouterr().out)
    assert none["rmse_occ"] == none["rmse_max"] == doc["rmse_max"] and none["sigma_v"] is None


def test_priors_command_needs_exactly_one_mode(capsys):
    from occplan.cli import main

    for argv in ([], ["--sigma-v", "8", "--mode", "none"]):
        with pytest.raises(SystemExit) as exc:
            main(["priors", str(ROOMS / "paper-sim-open.toml"), *argv])
        assert exc.value.code == 2
    assert "exactly one" in capsys.readouterr().err
