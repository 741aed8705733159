"""Robust priors (issue 16): the all-miss steps' own weight (`miss_class`) and the weight that uses
the current step's Bayes factor (`instant`), docs/tracker.md "Robust priors"."""

import math

import numpy as np
import pytest

from occplan.errors import ParameterError
from occplan.model.room import load_room
from occplan.model.scene import Scene
from occplan.tracking.likelihood import KnownPositions, Likelihood, camera_table
from occplan.tracking.robust import PriorReliability, RobustOccluders


@pytest.fixture(scope="module")
def scene():
    return Scene(load_room("rooms/paper-sim-open.toml"), 4)


def test_all_miss_steps_use_their_own_weight(scene):
    """In a step where every camera misses the mixture weighs the priors by `miss_weight`, in a
    step with a detection by `weight` (each checked against the two components mixed by hand)."""
    cams = camera_table(scene.cameras)
    pts = scene.object_space.sample(200, np.random.default_rng(1))
    vis = scene.visibility.sees(pts)
    people = scene.object_space.sample(20, np.random.default_rng(2))
    prior = KnownPositions(people, 0.6)
    for seen, w in ((np.zeros(4, bool), 0.1), (np.array([True, False, True, False]), 0.7)):
        model = RobustOccluders(prior, 0.7, 0.4, miss_weight=0.1)
        got = np.exp(model.log_pattern(pts, vis, seen, cams))
        _, _, lp_prior, lp_none = model.last
        expect = w * np.exp(lp_prior) + (1 - w) * np.exp(lp_none)
        np.testing.assert_allclose(got, expect, rtol=1e-12, atol=1e-300)


def _step(rel, like, people, cloud, seen):
    logw = np.full(len(cloud), -math.log(len(cloud)))
    model = rel.model(KnownPositions(people, 0.6))
    ll = like.log_likelihood(cloud, np.where(seen, 0.0, np.nan), model)
    rel.update(logw, ll, model, like.cams)
    return model


def _setting(scene):
    """A point every camera sees; a blocker on each sight line (they explain an all-miss step)."""
    cams = scene.cameras
    pts = scene.object_space.sample(200, np.random.default_rng(5))
    truth = pts[np.argmax(scene.visibility.sees(pts).sum(axis=1))]
    vis = scene.visibility.sees(truth[None])[0]
    blockers = np.array([c + 0.5 * (truth - c) for c in cams.positions[vis]])
    cloud = truth + 0.3 * np.random.default_rng(3).standard_normal((300, 2))
    return Likelihood(cams, 0.6, scene.visibility), blockers, cloud, vis


def test_learned_miss_class_drops_only_where_the_priors_fail(scene):
    """Priors on every sight line are wrong when the cameras see the object and right when all
    miss: with the all-miss class learned apart, the detection steps' weight falls to its floor
    and the all-miss weight rises to its ceiling (the default shares one weight)."""
    like, blockers, cloud, vis = _setting(scene)
    rel = PriorReliability(forgetting=0.9, miss_class="learned")
    for _ in range(40):
        _step(rel, like, blockers, cloud, vis)
        _step(rel, like, blockers, cloud, np.zeros_like(vis))
    assert rel.weight < 0.01
    assert rel.model(KnownPositions(blockers, 0.6)).miss_weight > 0.99
    shared = PriorReliability(forgetting=0.9)
    for _ in range(40):
        _step(shared, like, blockers, cloud, vis)
        _step(shared, like, blockers, cloud, np.zeros_like(vis))
    assert shared.model(KnownPositions(blockers, 0.6)).miss_weight is None
    none = PriorReliability(forgetting=0.9, miss_class="none")
    assert none.model(KnownPositions(blockers, 0.6)).miss_weight == 0.0


def test_instant_weight_uses_the_current_step(scene):
    """With `instant` the step's mixture is re-weighted by the weight that includes this step's
    Bayes factor (the second stage sees it); without, it keeps the previous step's weight."""
    like, blockers, cloud, vis = _setting(scene)
    for instant in (False, True):
        rel = PriorReliability(forgetting=0.5, instant=instant, offset=0.0)
        model = _step(rel, like, blockers, cloud, vis)
        assert rel.weight < 0.5
        assert model.weight == (rel.weight if instant else 0.5)


def test_class_options_are_checked():
    with pytest.raises(ParameterError, match="miss_class"):
        PriorReliability(miss_class="all")
    with pytest.raises(ParameterError, match="miss_weight"):
        RobustOccluders(KnownPositions(np.zeros((1, 2)), 0.6), 0.5, 0.5, miss_weight=2.0)


def test_offset_is_the_priors_log_odds_in_every_step(scene):
    """`offset` b: w = σ(b + λ) starts at σ(b) (a sceptical start, so undecided steps run close to
    the no-prior filter), this step's Bayes factor lifts or drops it at once; w stays within the floor."""
    like, blockers, cloud, vis = _setting(scene)
    rel = PriorReliability(forgetting=0.01, instant=True, offset=-4.6)
    assert rel.weight == pytest.approx(1 / (1 + math.exp(4.6)))
    model = _step(rel, like, blockers, cloud, np.zeros_like(vis))  # all miss: blockers explain it
    assert model.weight == rel.weight > 10 / (1 + math.exp(4.6))
    _step(rel, like, blockers, cloud, vis)  # seen through the blockers: they are wrong
    assert rel.weight == pytest.approx(1e-3)
