"""The ASIR step's compiled pieces outside the likelihood give numpy's numbers and the same random
draws (issue 17): same seed, same estimates, bit for bit, as the plain numpy step."""

import math

import numpy as np
import pytest

from occplan.model.motion_kernels import GeneratorBox, propagate_boxed, propagate_particles
from occplan.model.room import load_room
from occplan.model.scene import Scene
from occplan.model.world import simulate_world
from occplan.priors.produce import make_priors
from occplan.seeding import stream
from occplan.tracking.filter import Tracker, TrackerSettings
from occplan.tracking.likelihood import occlusion_model_for
from occplan.tracking.proposal import TARGET_TRIES, first_stage_weights
from occplan.tracking.resampling import shift_by_max, systematic

ROOMS = __import__("pathlib").Path(__file__).resolve().parents[1] / "rooms"


def numpy_normalised(logw):
    w = np.exp(logw - np.max(logw))
    return w / w.sum()


def numpy_systematic(w, rng, n=None):
    c = np.cumsum(w)
    c /= c[-1]
    c[-1] = 1.0
    n = len(c) if n is None else n
    return np.searchsorted(c, (rng.random() + np.arange(n)) / n, side="right")


@pytest.fixture(scope="module")
def tracker_case():
    room = load_room(ROOMS / "paper-sim-open.toml")
    scene = Scene(room, "n4")
    trace = simulate_world(room, scene.cameras, 40, 40, 5, scene=scene)
    pri = make_priors(trace, "sigma-v=8", room, stream(5, "priors"), scene=scene)
    return room, scene, trace, pri


def _args(room, scene, n=300, seed=0):
    space = scene.object_space
    rng = np.random.default_rng(seed)
    x = space.sample(n, rng)
    tau = space.draw_targets(x, rng)
    s = np.full(n, room.target.speed)
    parents = np.sort(rng.integers(0, n, n)).astype(np.int64)
    p_at, p_away = np.array([0.05, 0.9, 0.05]), np.array([0.9, 0.05, 0.05])
    return x, tau, s, parents, p_at, p_away, room.target.motion_noise, 0.7, space.kernel_space


def test_generator_box_draws_the_generators_own_stream(tracker_case):
    """Propagating through a GeneratorBox moves the same particles as through the Generator and
    leaves the Generator where it would be, so draws made from Python afterwards agree too."""
    room, scene = tracker_case[:2]
    args = _args(room, scene)
    direct, boxed = np.random.default_rng(11), np.random.default_rng(11)
    box = GeneratorBox(boxed)
    for _ in range(3):
        a = propagate_particles(*args, direct, TARGET_TRIES)
        b = propagate_boxed(*args, box, TARGET_TRIES)
        for u, v in zip(a, b, strict=True):
            assert np.array_equal(u, v)
        assert direct.random() == boxed.random()  # Python draws in between keep the order
    assert np.array_equal(direct.standard_normal(5), boxed.standard_normal(5))


def test_systematic_is_searchsorted_of_the_cumulative_weights():
    rng = np.random.default_rng(3)
    for k in range(300):
        n = int(rng.integers(1, 60))
        w = rng.random(n) ** 4
        w[rng.random(n) < 0.3] = 0.0
        if not w.any():
            w[-1] = 1.0
        m = None if k % 3 else int(rng.integers(1, 3 * n))
        seed = int(rng.integers(1 << 30))
        got = systematic(w, np.random.default_rng(seed), m)
        want = numpy_systematic(w, np.random.default_rng(seed), m)
        assert np.array_equal(got, want)


def test_first_stage_weights_are_numpys_normalised_first_stage():
    rng = np.random.default_rng(4)
    for _ in range(100):
        logw = rng.normal(0, 30, 200)
        ll = rng.normal(-50, 200, 200)
        ll[rng.random(200) < 0.2] = -np.inf
        w, ll_k, fell = first_stage_weights(logw, ll)
        assert not fell and ll_k is ll
        assert np.array_equal(w, numpy_normalised(logw + ll))
        out = np.empty(200)
        assert shift_by_max(logw, out) == np.max(logw)
        assert np.array_equal(out, logw - np.max(logw))
    w, ll_k, fell = first_stage_weights(logw, np.full(200, -np.inf))  # plain SIR this step
    assert fell and np.array_equal(w, numpy_normalised(logw)) and not ll_k.any()


def numpy_step(tr, z, occ):
    """The ASIR step of Fig. 4 in plain numpy (the tracker has started, no recovery needed)."""
    kappa = tr.predicted()
    ll_kappa = tr.like.log_likelihood(kappa, z, occ)
    first = tr.logw + ll_kappa
    parents = numpy_systematic(numpy_normalised(first), tr.rng)
    tr.x, tr.tau, tr.s, tr.regime = propagate_particles(
        tr.x, tr.tau, tr.s, parents.astype(np.int64), tr.proposal.p_at, tr.proposal.p_away,
        float(tr.sigma_nu), 0.7, tr.space.kernel_space, tr.rng, TARGET_TRIES,
    )  # fmt: skip
    logw = tr.like.log_likelihood(tr.x, z, occ) - ll_kappa[parents]
    assert np.isfinite(np.max(logw))
    logw = logw - np.max(logw)
    tr.logw = logw - math.log(np.sum(np.exp(logw)))
    w = np.exp(tr.logw - np.max(tr.logw))
    return (w @ tr.x) / w.sum()


def test_tracker_step_gives_the_numpy_steps_estimates_bit_for_bit(tracker_case):
    room, scene, trace, pri = tracker_case
    model = occlusion_model_for(pri.spec)
    settings = TrackerSettings(n_particles=300)
    a, b = (Tracker(room, scene.cameras, settings, stream(5, "tracker"), scene=scene) for _ in "ab")
    for t in range(trace.steps):
        z = trace.measurements[t]
        ea = a.step(z, a.like.occlusion(model, *pri.at(t)))
        if t == 0:
            eb = b.step(z, b.like.occlusion(model, *pri.at(t)))
        else:
            eb = numpy_step(b, z, b.like.occlusion(model, *pri.at(t)))
        assert np.array_equal(ea, eb), t
    assert a.recoveries == 0
