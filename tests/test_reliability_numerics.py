"""Numerical reliability of the likelihood and the tracker: every probability in [0, 1], every
log-weight finite or -inf and never NaN, normalised weights sum to 1; scenes that force all-zero
likelihoods recover; degenerate priors (Σ singular, σ tiny or huge, an occluder on top of a camera
or of the object) give finite results."""

from __future__ import annotations

import math
import os
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from occplan.model.camera import Cameras, project
from occplan.model.room import Room, load_room, room_from_dict
from occplan.model.visibility import build_visibility
from occplan.seeding import stream
from occplan.tracking.filter import Tracker, TrackerSettings, track
from occplan.tracking.likelihood import (
    GaussianOccluders,
    GaussianPriors,
    KnownPositions,
    Likelihood,
    NoInformation,
    all_clear_probability,
    measurement_log_likelihood,
    occlusion_probability,
    pattern_probability,
)

MODELS = {"gaussian": GaussianOccluders, "perfect": KnownPositions, "none": NoInformation}

ROOMS = Path(__file__).resolve().parent.parent / "rooms"
FUZZ = int(os.environ.get("OCCPLAN_FUZZ_SCALE", "1"))
_HC = [HealthCheck.too_slow, HealthCheck.data_too_large]


@cache
def paper_room(name: str = "paper-sim") -> Room:
    return load_room(ROOMS / f"{name}.toml")


@cache
def paper_cameras(name: str = "paper-sim") -> Cameras:
    return Cameras.from_mounts(paper_room(name).mounts)


@cache
def paper_visibility(name: str = "paper-sim"):
    return build_visibility(paper_room(name), paper_cameras(name))


# ---------------------------------------------------------------------------------------------
# Strategies: points (on cameras, outside the room, far away), priors (singular, tiny, huge,
# elongated, on a camera, on a point), measurements (finite, huge, NaN)
# ---------------------------------------------------------------------------------------------

coord = st.one_of(
    st.floats(-20, 120, allow_nan=False),
    st.sampled_from([0.0, 50.0, 100.0, -1e6, 1e6, 1e-300]),
)


@st.composite
def points(draw, n_max: int = 12) -> np.ndarray:
    cams = paper_cameras()
    pts = draw(st.lists(st.tuples(coord, coord), min_size=1, max_size=n_max))
    pts = np.array(pts, dtype=float)
    k = draw(st.integers(0, min(2, len(pts))))  # some points exactly on a camera
    for j in range(k):
        pts[j] = cams.positions[draw(st.integers(0, len(cams) - 1))]
    return pts


@st.composite
def covariance(draw) -> np.ndarray:
    kind = draw(st.sampled_from(["spd", "singular", "zero", "tiny", "huge", "elongated"]))
    theta = draw(st.floats(0, math.pi))
    r = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    a, b = draw(st.floats(1e-3, 1e3)), draw(st.floats(1e-3, 1e3))
    lam = {
        "spd": (a, b),
        "singular": (a, 0.0),
        "zero": (0.0, 0.0),
        "tiny": (1e-30, 1e-30 * b),
        "huge": (1e12, 1e12 * draw(st.floats(1e-6, 1.0))),
        "elongated": (a, a * 1e-12),
    }[kind]
    return r @ np.diag(lam) @ r.T


@st.composite
def priors(draw, pts: np.ndarray, k_max: int = 6) -> tuple[np.ndarray, np.ndarray]:
    cams = paper_cameras()
    k = draw(st.integers(0, k_max))
    means, covs = [], []
    for _ in range(k):
        where = draw(st.sampled_from(["anywhere", "camera", "point", "between"]))
        if where == "camera":
            m = cams.positions[draw(st.integers(0, len(cams) - 1))]
        elif where == "point":
            m = pts[draw(st.integers(0, len(pts) - 1))]
        elif where == "between":
            c = cams.positions[draw(st.integers(0, len(cams) - 1))]
            p = pts[draw(st.integers(0, len(pts) - 1))]
            m = c + draw(st.floats(0, 1)) * (p - c)
        else:
            m = np.array([draw(coord), draw(coord)])
        means.append(m)
        covs.append(draw(covariance()))
    return np.array(means, dtype=float).reshape(-1, 2), np.array(covs, dtype=float).reshape(
        -1, 2, 2
    )


diameters = st.sampled_from([1e-9, 0.01, 3.33, 50.0, 1e4])
z_value = st.one_of(
    st.floats(-400, 400, allow_nan=False),
    st.sampled_from([float("nan"), 0.0, 1e300, -1e300, 5e-324]),
)


# ---------------------------------------------------------------------------------------------
# Property tests of the likelihood pieces
# ---------------------------------------------------------------------------------------------


@settings(max_examples=50 * FUZZ, deadline=None, suppress_health_check=_HC)
@given(st.data(), diameters, st.sampled_from(["exact", "fast"]))
def test_occlusion_and_clear_probabilities_lie_in_0_1(data, diameter: float, erf: str) -> None:
    pts = data.draw(points())
    means, covs = data.draw(priors(pts))
    cams = paper_cameras()
    q = occlusion_probability(pts, cams, means, covs, diameter, erf=erf)
    assert q.shape == (len(pts), len(cams), len(means))
    assert np.all(np.isfinite(q)) and np.all((q >= 0) & (q <= 1)), q
    subset = data.draw(st.lists(st.integers(0, len(cams) - 1), max_size=len(cams), unique=True))
    p = all_clear_probability(pts, cams, means, covs, diameter, subset or None, erf=erf)
    assert np.all(np.isfinite(p)) and np.all((p >= 0) & (p <= 1)), p


@settings(max_examples=50 * FUZZ, deadline=None, suppress_health_check=_HC)
@given(
    st.data(),
    diameters,
    st.sampled_from(["gaussian", "perfect", "none"]),
    st.sampled_from(["exact", "fast"]),
    st.booleans(),
)
def test_pattern_probability_lies_in_0_1(data, diameter, kind, erf, with_map) -> None:
    pts = data.draw(points())
    means, covs = data.draw(priors(pts))
    cams = paper_cameras()
    seen = np.array(data.draw(st.lists(st.booleans(), min_size=len(cams), max_size=len(cams))))
    vis = paper_visibility() if with_map else None
    p = pattern_probability(
        pts, seen, cams, means, covs, diameter, occlusion=MODELS[kind], visibility=vis, erf=erf
    )
    assert p.shape == (len(pts),)
    assert np.all(np.isfinite(p)) and np.all((p >= 0) & (p <= 1)), p


@settings(max_examples=50 * FUZZ, deadline=None, suppress_health_check=_HC)
@given(
    st.data(),
    diameters,
    st.sampled_from(["gaussian", "perfect", "none"]),
    st.sampled_from(["exact", "fast"]),
)
def test_log_likelihood_is_finite_or_minus_inf_never_nan(data, diameter, kind, erf) -> None:
    pts = data.draw(points())
    means, covs = data.draw(priors(pts))
    cams = paper_cameras()
    z = np.array(data.draw(st.lists(z_value, min_size=len(cams), max_size=len(cams))))
    like = Likelihood(cams, diameter, paper_visibility(), erf=erf)
    ll = like.log_likelihood(pts, z, like.occlusion(MODELS[kind], means, covs))
    assert ll.shape == (len(pts),)
    assert not np.any(np.isnan(ll)), ll
    assert not np.any(ll == np.inf), ll
    m = measurement_log_likelihood(pts, z, cams)
    assert not np.any(np.isnan(m)) and not np.any(m == np.inf), m


@settings(max_examples=25 * FUZZ, deadline=None, suppress_health_check=_HC)
@given(st.data(), st.sampled_from([0.01, 3.33, 20.0]))
def test_pattern_probabilities_sum_to_one_over_patterns(data, diameter: float) -> None:
    """p(η | x) is a distribution over the 2^N patterns (clear views detected for sure): eq. 6's
    inclusion-exclusion sums to exactly 1 over η for any set function p_S with p_∅ = 1, so the
    sum is 1, except that a pattern whose sum comes out negative (approximation (d) overshooting,
    documented in occplan.tracking.likelihood) is clamped to 0, which can only raise the total."""
    cams = paper_cameras().subset([0, 2, 4])
    pts = data.draw(points(4))
    means, covs = data.draw(priors(pts, 3))
    total = np.zeros(len(pts))
    for code in range(2 ** len(cams)):
        seen = np.array([(code >> i) & 1 for i in range(len(cams))], dtype=bool)
        total += pattern_probability(pts, seen, cams, means, covs, diameter, erf="exact")
    assert np.all(total >= 1 - 1e-9), total
    q = occlusion_probability(pts, cams, means, covs, diameter, erf="exact")
    small = q.sum(axis=1).max(axis=1, initial=0.0) < 0.05  # no overshoot possible
    np.testing.assert_allclose(total[small], 1.0, atol=1e-9)


def test_priors_are_regularised_not_rejected() -> None:
    """Σ = 0, rank 1, 1e-30 and 1e12 all build finite priors; NaN or inf is a clear error."""
    from occplan.errors import InputError

    covs = np.array(
        [
            np.zeros((2, 2)),
            np.diag([4.0, 0.0]),
            np.eye(2) * 1e-30,
            np.eye(2) * 1e12,
            [[1, 2], [2, 1]],
        ]
    )
    pri = GaussianPriors.build(np.zeros((5, 2)), covs, 3.33)
    for a in (pri.covs, pri.det, pri.sigma_major, pri.sqrt_alpha):
        assert np.all(np.isfinite(a)) and np.all(np.asarray(a) >= 0)
    assert np.all(np.linalg.eigvalsh(pri.covs) > 0)
    for bad in (np.nan, np.inf):
        with pytest.raises(InputError, match="finite"):
            GaussianPriors.build(np.array([[bad, 0.0]]), np.eye(2)[None], 3.33)
        with pytest.raises(InputError, match="finite"):
            GaussianPriors.build(np.zeros((1, 2)), np.full((1, 2, 2), bad), 3.33)


def test_occluder_on_top_of_the_camera_and_of_the_object() -> None:
    """A prior centred on a camera or on the point hides the point from that camera with
    probability in [0, 1] (about 1/2 for the point: half of the disc is beyond it), finite."""
    cams = paper_cameras()
    pts = np.array([[50.0, 50.0], [30.0, 20.0]])
    for cov in (np.zeros((2, 2)), np.eye(2) * 1e-12, np.eye(2)):
        means = np.vstack([cams.positions[:2], pts[:1]])
        q = occlusion_probability(pts, cams, means, np.repeat(cov[None], 3, axis=0), 3.33)
        assert np.all(np.isfinite(q)) and np.all((q >= 0) & (q <= 1))
        assert q[0, 0, 0] > 0.4  # centred on camera 0: its line of sight starts inside
        assert 0.3 < q[0, 5, 2] <= 0.6  # centred on the point itself
    ll = Likelihood(cams, 3.33, paper_visibility()).log_likelihood(
        pts,
        project(cams, pts[:1])[0],
        GaussianOccluders(GaussianPriors.build(means, np.zeros((3, 2, 2)), 3.33), 3.33),
    )
    assert not np.any(np.isnan(ll))


# ---------------------------------------------------------------------------------------------
# The tracker: weights, all-zero likelihoods, recovery, degenerate priors
# ---------------------------------------------------------------------------------------------


def _check_weights(tr: Tracker) -> None:
    assert not np.any(np.isnan(tr.logw)) and not np.any(tr.logw == np.inf)
    w = np.exp(tr.logw)
    assert math.isclose(float(w.sum()), 1.0, rel_tol=1e-9, abs_tol=1e-9)
    assert np.all(np.isfinite(tr.x))
    assert np.all(np.isfinite(tr.estimate()))


def _tracker(name: str = "paper-sim", n: int = 300, seed: int = 1) -> Tracker:
    room = paper_room(name)
    return Tracker(
        room,
        paper_cameras(name),
        TrackerSettings(n_particles=n),
        stream(seed, "tracker"),
        paper_visibility(name),
    )


def _z_of(tr: Tracker, x: np.ndarray) -> np.ndarray:
    """Noise-free measurements of an object at x by every camera that has it in view."""
    z = project(tr.cameras, x[None])[0]
    return np.where(tr.visibility.sees(x[None])[0], z, np.nan)


@settings(max_examples=8 * FUZZ, deadline=None, suppress_health_check=_HC)
@given(
    st.lists(
        st.tuples(
            st.lists(z_value, min_size=8, max_size=8),
            st.sampled_from(["none", "gaussian", "perfect"]),
        ),
        min_size=1,
        max_size=6,
    ),
    st.integers(0, 2**16),
)
def test_tracker_weights_stay_normalised_under_any_measurements(steps, seed) -> None:
    """Whatever the measurements (junk pixels, impossible patterns, NaN), the log-weights are never
    NaN, the weights sum to 1 and the estimate is finite."""
    tr = _tracker(n=100, seed=seed)
    rng = np.random.default_rng(seed)
    for z, kind in steps:
        means = rng.uniform(0, 100, (5, 2))
        covs = np.repeat(np.eye(2)[None] * rng.uniform(0, 50), 5, axis=0)
        tr.step(np.array(z), tr.like.occlusion(MODELS[kind], means, covs))
        _check_weights(tr)


def test_object_seen_where_no_particle_is_recovers() -> None:
    """The cloud sits in one corner; then every camera sees the object in the opposite corner.
    Every particle has likelihood 0: the filter re-seeds from the measurements, counts a recovery,
    and its estimate jumps to the object."""
    tr = _tracker()
    here = np.array([15.0, 15.0])
    for _ in range(5):
        tr.step(_z_of(tr, here), NoInformation())
        _check_weights(tr)
    assert np.hypot(*(tr.estimate() - here)) < 5
    there = np.array([85.0, 85.0])
    before = tr.recoveries
    z = _z_of(tr, there)
    ll = tr.log_likelihood(tr.predicted(), z, NoInformation())
    assert np.all(ll == -np.inf)  # the scene really forces all-zero likelihoods
    tr.step(z, NoInformation())
    _check_weights(tr)
    assert tr.recoveries == before + 1 or tr.sir_fallbacks > 0
    for _ in range(3):
        tr.step(z, NoInformation())
        _check_weights(tr)
    assert np.hypot(*(tr.estimate() - there)) < 5


def test_impossible_pattern_everywhere_keeps_a_finite_cloud() -> None:
    """Two cameras with no common view both report the object: no point of the floor is
    consistent, the re-seed finds nothing; the filter keeps its prediction with uniform weights
    (finite estimate), and tracks again once the measurements make sense."""
    room = room_from_dict(
        {
            "format": "occplan-room/1",
            "name": "back to back",
            "floor": {"outline": [[0, 0], [100, 0], [100, 40], [0, 40]]},
            "mounts": [
                {"id": "w", "position": [50, 20], "heading_deg": 180, "fov_deg": 60},
                {"id": "e", "position": [50, 20.001], "heading_deg": 0, "fov_deg": 60},
            ],
        }
    )
    cams = Cameras.from_mounts(room.mounts)
    tr = Tracker(room, cams, TrackerSettings(n_particles=200), stream(3, "tracker"))
    west = np.array([20.0, 20.0])
    tr.step(np.array([0.0, np.nan]), NoInformation())
    tr.step(np.array([0.0, np.nan]), NoInformation())
    _check_weights(tr)
    both = np.array([0.0, 0.0])  # seen on both optical axes at once: impossible anywhere
    assert np.all(tr.log_likelihood(tr.x, both, NoInformation()) == -np.inf)
    for _ in range(3):
        tr.step(both, NoInformation())
        _check_weights(tr)
    z = project(cams, west[None])[0]
    for _ in range(4):
        tr.step(np.array([z[0], np.nan]), NoInformation())
        _check_weights(tr)
    assert abs(tr.estimate()[1] - west[1]) < 5  # back on the west camera's axis


@pytest.mark.parametrize(
    "cov",
    [np.zeros((2, 2)), np.diag([25.0, 0.0]), np.eye(2) * 1e-30, np.eye(2) * 1e12],
    ids=["zero", "singular", "tiny", "huge"],
)
def test_tracking_with_degenerate_priors_is_finite(cov: np.ndarray) -> None:
    """A short run with occluder priors that are singular, tiny or huge, one of them on a camera,
    gives finite estimates and RMSE."""
    from occplan.model.world import simulate_world
    from occplan.prior_spec import PriorSpec
    from occplan.priors.occluder_priors import OccluderPriors

    room = paper_room()
    cams = paper_cameras().subset([0, 2, 4, 6])
    trace = simulate_world(room, cams, 6, 25, seed=5)
    T, M = trace.steps, trace.n_occluders
    means = trace.occluder_positions.copy()
    means[:, 0] = cams.positions[0]  # one prior sits on a camera
    pri = OccluderPriors(
        spec=PriorSpec.sensors(1.0),
        means=means,
        covs=np.broadcast_to(cov, (T, M, 2, 2)).copy(),
        valid=np.ones((T, M), dtype=bool),
        rmse_occ=0.0,
        rmse_max=0.0,
    )
    res = track(room, cams, trace, pri, TrackerSettings(n_particles=150), stream(5, "tracker"))
    assert np.all(np.isfinite(res.estimates)) and math.isfinite(res.rmse_tr)
