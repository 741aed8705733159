"""Robust priors (issue 16): the mixture p(η | x) = w p_prior + (1 - w) p_none,ρ, its online weight,
and a tracker that, given wrong priors, falls back to the no-prior model instead of losing the object.
"""

import dataclasses
import itertools
import math

import numpy as np
import pytest

from occplan.errors import ParameterError
from occplan.model.room import load_room
from occplan.model.scene import Scene
from occplan.model.world import simulate_world
from occplan.priors.occluder_priors import perfect_priors
from occplan.seeding import stream
from occplan.tracking.filter import TrackerSettings, track
from occplan.tracking.likelihood import (
    KnownPositions,
    Likelihood,
    NoInformation,
    camera_table,
    pattern_probability,
)
from occplan.tracking.robust import PriorReliability, RobustOccluders, log_pattern_blocked

ROOM = "rooms/paper-sim-open.toml"


@pytest.fixture(scope="module")
def scene():
    room = load_room(ROOM)
    return Scene(room, 4)


def _points(scene, n, seed=0):
    return scene.object_space.sample(n, np.random.default_rng(seed))


def test_no_prior_component_is_a_distribution_over_the_patterns(scene):
    """p_none,ρ(η | x) sums to 1 over all 2^N patterns η at every point (a Bayes factor against it
    is then meaningful), and is NoInformation's p(η | x) times the misses' factor."""
    cams = camera_table(scene.cameras)
    pts = _points(scene, 50)
    vis = scene.visibility.sees(pts)
    for rho in (0.1, 0.5, 0.9):
        total = np.zeros(len(pts))
        for bits in itertools.product((False, True), repeat=len(scene.cameras)):
            seen = np.array(bits)
            total += np.exp(log_pattern_blocked(pts, vis, seen, cams, rho))
        np.testing.assert_allclose(total, 1.0, rtol=1e-12)
    seen = np.array([True, False, False, True])
    p = scene.cameras.p_detect
    base = np.exp(NoInformation().log_pattern(pts, vis, seen, cams))
    expect = (
        base
        * (1 - 0.3) ** 2
        * np.prod(np.where(vis[:, ~seen], 1 - p[~seen] * (1 - 0.3), 1.0), axis=1)
    )
    np.testing.assert_allclose(np.exp(log_pattern_blocked(pts, vis, seen, cams, 0.3)), expect)


def test_mixture_is_the_weighted_sum_of_its_components(scene):
    """log p(η | x) of RobustOccluders equals log(w p_perfect + (1 - w) p_none,ρ), each computed
    independently (pattern_probability for the perfect model)."""
    cams = camera_table(scene.cameras)
    pts = _points(scene, 200, seed=1)
    vis = scene.visibility.sees(pts)
    people = _points(scene, 20, seed=2)
    seen = np.array([True, False, True, False])
    p_perfect = pattern_probability(
        pts,
        seen,
        scene.cameras,
        people,
        None,
        0.6,
        occlusion=KnownPositions,
        visibility=vis,
    )
    p_none = np.exp(log_pattern_blocked(pts, vis, seen, cams, 0.4))
    model = RobustOccluders(KnownPositions(people, 0.6), 0.7, 0.4, matched=False)
    got = np.exp(model.log_pattern(pts, vis, seen, cams))
    np.testing.assert_allclose(got, 0.7 * p_perfect + 0.3 * p_none, rtol=1e-12, atol=1e-300)


def test_no_prior_side_moves_the_cloud_as_the_no_prior_filter_does():
    """With the weight at 0 the mixture is the no-prior filter's likelihood up to one constant
    per step (so bad priors decay to exactly the 'none' filter, not to another model that favours
    the static occluders' shadows), and that constant is the visibility-aware p_none,ρ's mean over
    the points (its Bayes factor against the priors stays a fair one). In the room with the
    static occluder, where cameras see different parts of the floor."""
    scene = Scene(load_room("rooms/paper-sim.toml"), 4)
    cams = camera_table(scene.cameras)
    pts = _points(scene, 300, seed=4)
    vis = scene.visibility.sees(pts)
    people = _points(scene, 20, seed=5)
    for seen in (np.array([False] * 4), np.array([True, False, False, True])):
        none = NoInformation().log_pattern(pts, vis, seen, cams)
        ok = np.isfinite(none)
        assert ok.sum() > 10 and np.any(vis[ok][:, ~seen])
        model = RobustOccluders(KnownPositions(people, 0.6), 0.0, 0.4)
        got = model.log_pattern(pts, vis, seen, cams)
        assert np.array_equal(np.isfinite(got), ok)
        np.testing.assert_allclose(got[ok] - none[ok], got[ok][0] - none[ok][0], atol=1e-12)
        blocked = np.exp(log_pattern_blocked(pts, vis, seen, cams, 0.4))
        np.testing.assert_allclose(np.mean(np.exp(got[ok])), np.mean(blocked[ok]), rtol=1e-12)


def _learn(scene, people, truth, seen, steps=60):
    """The weight after `steps` identical steps of a cloud around `truth` with pattern `seen`."""
    like = Likelihood(scene.cameras, 0.6, scene.visibility)
    rel = PriorReliability(forgetting=0.98, floor=1e-3)
    cloud = truth + 0.3 * np.random.default_rng(3).standard_normal((300, 2))
    logw = np.full(len(cloud), -math.log(len(cloud)))
    z = np.where(seen, 0.0, np.nan)  # the measurement's value does not enter the weight's ratio
    for _ in range(steps):
        model = rel.model(KnownPositions(people, 0.6))
        ll = like.log_likelihood(cloud, z, model)
        rel.update(logw, ll, model, like.cams)
    return rel


def test_weight_learns_good_priors_and_drops_bad_ones(scene):
    """Priors that put a person on camera 0's sight line to the object explain its miss: w rises to
    its ceiling. Priors that put people on every sight line while every camera sees the object are
    wrong: w falls to its floor. ρ stays a probability."""
    cams = scene.cameras
    truth = np.array(scene.object_space.sample(1, np.random.default_rng(5))[0])
    vis = scene.visibility.sees(truth[None])[0]
    assert vis.sum() >= 2
    i = int(np.nonzero(vis)[0][0])
    blocker = cams.positions[i] + 0.5 * (truth - cams.positions[i])
    seen = vis.copy()
    seen[i] = False
    good = _learn(scene, blocker[None], truth, seen)
    assert good.weight > 0.99
    blockers = np.array([c + 0.5 * (truth - c) for c in cams.positions[vis]])
    bad = _learn(scene, blockers, truth, vis)
    assert bad.weight < 0.01
    assert 0.0 < good.rho < 1.0 and 0.0 < bad.rho < 1.0


def test_settings_are_checked_and_default_to_the_paper():
    assert TrackerSettings().robust_priors is False
    with pytest.raises(ParameterError, match="robust_forgetting"):
        TrackerSettings(robust_forgetting=0.0)
    with pytest.raises(ParameterError, match="robust_floor"):
        TrackerSettings(robust_floor=0.5)
    assert TrackerSettings().shadow_share == 0.0
    with pytest.raises(ParameterError, match="shadow_share"):
        TrackerSettings(shadow_share=1.0)
    with pytest.raises(ParameterError, match="shadow_reach"):
        TrackerSettings(shadow_reach=0.0)


def test_wrong_priors_cost_little_with_robust_priors(scene):
    """'Perfect' priors taken from another world (every person elsewhere) wreck the plain filter
    (it trusts them: hard 0/1 consistency); with robust priors the weight drops and the track is
    about as good as with no priors at all."""
    room = scene.room
    steps, m = 300, 30
    trace = simulate_world(room, scene.cameras, m, steps, 21, scene=scene)
    other = simulate_world(room, scene.cameras, m, steps, 22, scene=scene)
    wrong = perfect_priors(other, room)
    none = dataclasses.replace(
        wrong, spec=dataclasses.replace(wrong.spec, mode=type(wrong.spec.mode).NONE)
    )
    base = TrackerSettings(n_particles=300)
    rob = dataclasses.replace(base, robust_priors=True)

    def run(pri, settings):
        return track(room, scene.cameras, trace, pri, settings, stream(1, "tracker"), scene=scene)

    r_none, r_plain, r_rob = run(none, base), run(wrong, base), run(wrong, rob)
    assert r_rob.prior_weights[-1] < 0.05
    assert r_rob.rmse_tr < r_plain.rmse_tr
    assert r_rob.rmse_tr <= 1.25 * r_none.rmse_tr
    assert r_rob.recoveries < r_plain.recoveries
