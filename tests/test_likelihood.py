"""The likelihood against independent oracles: Monte Carlo for q (eq. 4), brute-force occluder
sampling with exact line-of-sight tests for p(η | x) (eqs. 5-6, 4.3, p_detect), and the plain NumPy
reference (tests/reference_likelihood.py) for the compiled kernels (1e-9 relative)."""

import itertools
import os
import zlib
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from reference_likelihood import (
    erf_fast_np,
    log_likelihood,
    q_paper,
    scipy_erf,
    segment_distance,
)
from scipy.special import erf
from scipy.stats import norm, truncnorm

from occplan.errors import ParameterError
from occplan.model.camera import Cameras, in_field_of_view, measurement_std, project
from occplan.model.room import Mount, load_room, select_mounts
from occplan.model.visibility import build_visibility
from occplan.prior_spec import PriorMode, PriorSpec
from occplan.tracking import kernels
from occplan.tracking.erf import ERF_FAST_MAX_ERROR, erf_fast_array
from occplan.tracking.likelihood import (
    GaussianOccluders,
    GaussianPriors,
    KnownPositions,
    Likelihood,
    NoInformation,
    all_clear_probability,
    measurement_log_likelihood,
    occlusion_model_for,
    occlusion_probability,
    pattern_probability,
)

D = 3.33
# the reference's names for the three kinds of occlusion model
MODELS = {"gaussian": GaussianOccluders, "perfect": KnownPositions, "none": NoInformation}


@pytest.fixture(scope="module")
def open_room():
    return load_room("rooms/paper-sim-open.toml")


@pytest.fixture(scope="module")
def block_room():
    return load_room("rooms/paper-sim.toml")


def _cams(room, spec):
    return Cameras.from_mounts(select_mounts(room, spec))


def _rot(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def _cov(s_major, s_minor, theta):
    R = _rot(theta)
    return R @ np.diag([s_major**2, s_minor**2]) @ R.T


def _mc_rectangle(rng, cam, x, mu, cov, diameter, n=400_000):
    """Share of occluder centres ~ N(mu, cov) inside A_s(x): 0 <= along <= |x - c|, |across| <= D/2."""
    y = rng.multivariate_normal(mu, cov, size=n) - cam
    e = (x - cam) / np.linalg.norm(x - cam)
    a = y @ e
    b = y @ np.array([-e[1], e[0]])
    inside = (a >= 0) & (a <= np.linalg.norm(x - cam)) & (np.abs(b) <= diameter / 2)
    return inside.mean(), n


# --- erf ----------------------------------------------------------------------------------------


def test_fast_erf_error_bound_odd_and_monotone():
    x = np.linspace(-8, 8, 400_001)
    f = erf_fast_array(x)
    assert np.max(np.abs(f - erf(x))) <= ERF_FAST_MAX_ERROR
    assert np.array_equal(f, -erf_fast_array(-x))
    assert np.all(np.diff(f) >= 0)
    assert np.allclose(f, erf_fast_np(x), rtol=0, atol=1e-14)  # the reference has the same function


# --- q_s^m(x), eq. 4 ------------------------------------------------------------------------------


def _one_camera():
    m = Mount("c", (0.0, 0.0), 0.0, load_room("rooms/paper-sim-open.toml").camera_model)
    return Cameras.from_mounts([m])


@pytest.mark.parametrize(
    "mu, smaj, smin, theta",
    [
        ((25.0, 1.0), 6.0, 6.0, 0.0),  # isotropic, D small against σ
        ((25.0, 0.5), 1.0, 1.0, 0.0),  # isotropic, σ below D: eq. 4 is exact for the rectangle
        ((30.0, -2.0), 8.0, 4.0, 0.7),  # tilted and elongated, D small against σ
        ((10.0, 3.0), 12.0, 5.0, 2.0),
    ],
)
def test_q_matches_monte_carlo(mu, smaj, smin, theta):
    rng = np.random.default_rng(11)
    cams = _one_camera()
    x = np.array([[50.0, 0.0], [40.0, 12.0]])
    cov = _cov(smaj, smin, theta)
    q = occlusion_probability(x, cams, np.array([mu]), cov[None], D)[:, 0, 0]
    qf = occlusion_probability(x, cams, np.array([mu]), cov[None], D, erf="fast")[:, 0, 0]
    for k in range(len(x)):
        p_mc, n = _mc_rectangle(rng, np.zeros(2), x[k], np.array(mu), cov, D)
        se = np.sqrt(max(p_mc * (1 - p_mc), 1e-6) / n)
        # small-D approximation: conditioning the along factor at the centre line errs by
        # O((D/2)² / σ_min²) relative for a tilted prior
        approx = 0.0 if smaj == smin else 0.5 * (D / 2 / smin) ** 2 * p_mc
        assert abs(q[k] - p_mc) <= 5 * se + approx + 1e-5, (k, q[k], p_mc)
        assert abs(qf[k] - q[k]) <= 1e-6


def test_q_where_the_small_d_approximation_breaks():
    """A tilted prior much narrower than D across the ray: eq. 4 conditions the along factor on the
    ray's centre line, which this prior's mass misses; q stays a probability but errs visibly."""
    rng = np.random.default_rng(12)
    cams = _one_camera()
    x = np.array([[40.0, 0.0]])
    cov = _cov(6.0, 0.2, 0.15)  # 0.2 across vs D/2 = 1.67, tilted 0.15 rad from the ray
    mu = np.array([[44.0, 1.2]])  # near the end of the segment, off the centre line
    q = occlusion_probability(x, cams, mu, cov[None], D)[0, 0, 0]
    p_mc, n = _mc_rectangle(rng, np.zeros(2), x[0], mu[0], cov, D)
    assert 0.0 <= q <= 1.0
    assert abs(q - p_mc) > 0.05  # documented breakdown (docs/tracker.md)
    # while an isotropic prior of the same width is still exact
    iso = np.eye(2) * 0.2**2
    q_iso = occlusion_probability(x, cams, mu, iso[None], D)[0, 0, 0]
    p_iso, n = _mc_rectangle(rng, np.zeros(2), x[0], mu[0], iso, D)
    assert abs(q_iso - p_iso) <= 5 * np.sqrt(p_iso * (1 - p_iso) / n) + 1e-5


def test_q_segment_limits():
    """Only occluders between the camera and the object occlude: not beyond x, not behind the camera."""
    cams = _one_camera()
    x = np.array([[40.0, 0.0]])
    cov = (np.eye(2) * 1.0)[None]
    mid = occlusion_probability(x, cams, np.array([[20.0, 0.0]]), cov, D)[0, 0, 0]
    beyond = occlusion_probability(x, cams, np.array([[48.0, 0.0]]), cov, D)[0, 0, 0]
    behind = occlusion_probability(x, cams, np.array([[-8.0, 0.0]]), cov, D)[0, 0, 0]
    at_end = occlusion_probability(x, cams, np.array([[40.0, 0.0]]), cov, D)[0, 0, 0]
    across = erf(D / 2 / np.sqrt(2))  # P(|b| <= D/2) for σ = 1
    assert mid == pytest.approx(across, rel=1e-9)
    assert beyond < 1e-12 and behind < 1e-12
    assert at_end == pytest.approx(across / 2, rel=1e-9)  # half the prior lies beyond x


def test_degenerate_covariance_is_the_rectangle_indicator():
    cams = _one_camera()
    x = np.array([[40.0, 0.0]])
    zero = np.zeros((2, 2, 2))
    q = occlusion_probability(x, cams, np.array([[20.0, 1.0], [20.0, 2.0]]), zero, D)[0, 0]
    assert q[0] == pytest.approx(1.0) and q[1] == pytest.approx(0.0, abs=1e-12)


# --- nearly rank-1 priors with a large σ (issue 12, section 3) -----------------------------------


def _line_prior(s_major, s_minor, axis):
    """Σ = σ_maj² u uᵀ + σ_min² u⊥ u⊥ᵀ, u = (cos axis, sin axis): rank 1 when σ_min = 0."""
    u = np.array([np.cos(axis), np.sin(axis)])
    w = np.array([-u[1], u[0]])
    return s_major**2 * np.outer(u, u) + s_minor**2 * np.outer(w, w)


def test_rank_one_prior_along_the_line_of_sight_gives_eq_4():
    """The issue's case: camera at (0, 0), x = (60, 40), a rank-1 prior of σ = 1000 along the line
    of sight centred half-way. The across factor is 1, the along factor Φ((R - a)/σ) - Φ(-a/σ)."""
    cams = _cams(load_room("rooms/paper-sim-open.toml"), "c1")
    x = np.array([[60.0, 40.0]])
    u = x[0] / np.linalg.norm(x[0])
    mu = np.array([[30.0, 20.0]])
    cov = (1000.0**2 * np.outer(u, u))[None]
    r, a = np.linalg.norm(x[0]), np.linalg.norm(mu[0])
    want = norm.cdf((r - a) / 1000.0) - norm.cdf(-a / 1000.0)
    assert round(want, 5) == 0.02876
    q = occlusion_probability(x, cams, mu, cov, D)[0, 0, 0]
    qf = occlusion_probability(x, cams, mu, cov, D, erf="fast")[0, 0, 0]
    assert q == pytest.approx(want, rel=1e-9)
    assert qf == pytest.approx(want, abs=ERF_FAST_MAX_ERROR)
    for mode in ("exact", "fast"):
        p = pattern_probability(x, [True], cams, mu, cov, D, erf=mode)[0]
        assert round(p, 3) == 0.971
        assert p == pytest.approx(1.0 - want, abs=ERF_FAST_MAX_ERROR)


def _mc_rectangle_line_prior(rng, cam, x, mu, s_major, s_minor, axis, diameter, n=200_000):
    """P(occluder centre in A_s(x)) for Σ = `_line_prior`, by Monte Carlo that samples the major
    coordinate from its normal truncated to the rectangle's shadow on the major axis (the share
    outside is exact, Φ), the minor one from its normal: (estimate, standard error)."""
    u = np.array([np.cos(axis), np.sin(axis)])
    w = np.array([-u[1], u[0]])
    r = np.linalg.norm(x - cam)
    e = (x - cam) / r
    ep = np.array([-e[1], e[0]])
    h = diameter / 2
    corners = np.array([cam + a * e + s * h * ep for a in (0.0, r) for s in (-1.0, 1.0)])
    shadow = (corners - mu) @ u / s_major
    lo, hi = shadow.min(), shadow.max()
    mass = norm.cdf(hi) - norm.cdf(lo) if lo < 0 else norm.sf(lo) - norm.sf(hi)
    z = truncnorm.rvs(lo, hi, size=n, random_state=rng) * s_major
    occ = mu + z[:, None] * u + rng.normal(0.0, 1.0, n)[:, None] * s_minor * w
    a = (occ - cam) @ e
    b = (occ - cam) @ ep
    f = np.mean((a >= 0) & (a <= r) & (np.abs(b) <= h))
    return mass * f, mass * np.sqrt(max(f * (1 - f), 1.0 / n) / n)


LINE_PRIOR_CASES = [
    # (σ_maj, σ_min, axis - bearing of the ray, mean: along share t of the ray, offset across it)
    *[(s, 0.0, 0.0, t, 0.0) for s in (300.0, 1e3, 1e4, 1e6) for t in (0.5, 1.2, -0.3)],
    *[(s, 0.5, 0.0, 0.5, 1.0) for s in (1e3, 1e6)],  # along the ray, off its centre line
    # across it at an angle: the prior's line crosses the ray half-way (approximation (b) exact)
    *[(s, m, tilt, 0.5, 0.0) for s in (1e3, 1e6) for m in (0.0, 0.1) for tilt in (0.3, 1.0, 1.57)],
]


@pytest.mark.parametrize("s_major, s_minor, tilt, t, off", LINE_PRIOR_CASES)
def test_reference_and_kernels_match_monte_carlo_for_line_priors(s_major, s_minor, tilt, t, off):
    """The reference (and the kernels, both erfs) against Monte Carlo for rank-1 and near-rank-1
    priors up to σ = 1e6, the ray in 8 orientations, where eq. 4's approximation (b) is exact: the
    prior's axis along the ray, or crossing it far from both ends."""
    rng = np.random.default_rng(zlib.crc32(repr((s_major, s_minor, tilt, t, off)).encode()))
    model = load_room("rooms/paper-sim-open.toml").camera_model
    for k in range(8):
        bearing = k * np.pi / 4 + 0.1
        cam = rng.uniform(0, 100, 2)
        e = np.array([np.cos(bearing), np.sin(bearing)])
        x = cam + 80.0 * e
        cams = Cameras.from_mounts([Mount("c", tuple(cam), bearing, model)])
        axis = bearing + tilt
        u = np.array([np.cos(axis), np.sin(axis)])
        mu = cam + t * 80.0 * e + off * np.array([-e[1], e[0]]) + (0.3 * s_major * u if tilt else 0)
        cov = _line_prior(s_major, s_minor, axis)[None]
        p_mc, se = _mc_rectangle_line_prior(rng, cam, x, mu, s_major, s_minor, axis, D, n=50_000)
        want = q_paper(x[None], cams, mu[None], cov, D)[0, 0, 0]
        assert abs(want - p_mc) <= 5 * se + 1e-6 * p_mc + 1e-15, (k, want, p_mc, se)
        for mode, tol in (("exact", 1e-9 * want), ("fast", 2 * ERF_FAST_MAX_ERROR)):
            q = occlusion_probability(x[None], cams, mu[None], cov, D, erf=mode)[0, 0, 0]
            assert abs(q - want) <= tol + 1e-15, (k, mode, q, want)


_signs = st.sampled_from([-1.0, 1.0])
_log = st.floats


@st.composite
def _line_prior_scene(draw):
    """A ray in any orientation and length, a rank-1 or near-rank-1 prior (σ_maj 1 to 1e6, σ_min
    0 or 1e-12 to 1e-2 of it) whose axis is along the ray, turned from it by 1e-12 to 0.1 rad, or
    in any direction; its mean along the ray or beside it."""
    cam = np.array([draw(st.floats(-50, 150)), draw(st.floats(-50, 150))])
    bearing = draw(st.floats(-np.pi, np.pi))
    r = 10 ** draw(_log(-0.3, 2.3))
    e = np.array([np.cos(bearing), np.sin(bearing)])
    s_major = 10 ** draw(_log(0, 6))
    s_minor = draw(st.sampled_from([0.0, 1.0])) * s_major * 10 ** draw(_log(-12, -2))
    tilt = draw(
        st.one_of(
            st.just(0.0),
            st.builds(lambda s, p: s * 10**p, _signs, _log(-12, -1)),
            st.floats(0, np.pi),
        )
    )
    off = draw(st.one_of(st.just(0.0), st.builds(lambda s, p: s * 10**p, _signs, _log(-9, 0.5))))
    mu = cam + draw(st.floats(-0.5, 1.5)) * r * e + off * np.array([-e[1], e[0]])
    return cam, cam + r * e, mu, s_major, s_minor, bearing + tilt


def _turn_sensitivity(cam, x, mu, s_major, s_minor, axis):
    """How far step (b)'s along-ray erf arguments, (a_end - E[a | b = 0]) / sd(a | b = 0), move
    when the angle ε between the ray and the prior's axis changes by its rounding error δ (~1e-16
    relative in the coordinates, so δ ~ 1e-16 |coordinates| / |x - c|): an upper bound from
    dE/dε and d Var b/dε in the prior's eigenframe. q moves by at most about that much."""
    r = np.linalg.norm(x - cam)
    u = np.array([np.cos(axis), np.sin(axis)])
    w = mu - cam
    w_maj, w_min = abs(w @ u), abs(u[0] * w[1] - u[1] * w[0])
    v = x - cam
    eps = abs(np.arctan2(u[0] * v[1] - u[1] * v[0], u @ v))  # angle ray - axis
    sn, cs = np.sin(eps), abs(np.cos(eps))
    l1, l0 = s_major**2, s_minor**2
    den = l1 * sn * sn + l0 * cs * cs
    num = l1 * sn * w_min + l0 * cs * w_maj
    dnum = l1 * cs * w_min + l0 * sn * w_maj
    dden = 2 * abs(l1 - l0) * sn * cs
    d_e = (dnum * den + num * dden) / den**2
    delta = 1e-15 * (1.0 + (np.abs(cam).max() + np.abs(x).max()) / r)
    sd = np.sqrt(l0 * l1 / den)
    # the mean's shift, plus the along arguments' relative change through sd (Var b moves)
    return (d_e + 0.5 * dden / den * (abs(num / den) + r)) * delta / sd


@settings(max_examples=300 * int(os.environ.get("OCCPLAN_FUZZ_SCALE", "1")), deadline=None)
@given(_line_prior_scene(), st.sampled_from([0.3, D]), st.sampled_from(["exact", "fast"]))
def test_line_priors_up_to_sigma_1e6_match_the_reference(scene, diameter, mode):
    """q (eq. 4) and p(η | x) (eq. 6) for rank-1 and near-rank-1 priors are probabilities, never
    NaN, and equal the reference's eq. 4 to 1e-9 relative plus what the inputs' rounding moves it
    by (`_turn_sensitivity`: below 1e-9 in half the drawn cases). Where it exceeds 1e-3 (15%) (a thin line prior nearly along the ray and beside its centre line: step (b)'s
    conditioning on the centre line then hangs on the last bits of the directions) only the range
    is checked."""
    cam, x, mu, s_major, s_minor, axis = scene
    model = load_room("rooms/paper-sim-open.toml").camera_model
    cams = Cameras.from_mounts([Mount("c", tuple(cam), 0.0, model)])
    ref_erf = scipy_erf if mode == "exact" else erf_fast_np
    cov = _line_prior(s_major, s_minor, axis)[None]
    q = occlusion_probability(x[None], cams, mu[None], cov, diameter, erf=mode)[0, 0, 0]
    assert 0.0 <= q <= 1.0
    want = q_paper(x[None], cams, mu[None], cov, diameter, ref_erf)[0, 0, 0]
    sens = _turn_sensitivity(cam, x, mu, s_major, max(s_minor, 1e-6 * diameter), axis)
    # The analytic bound misses how ill-conditioned a prior along the ray through the camera is:
    # also measure it, turning the reference's axis by the rounding error δ.
    r = np.linalg.norm(x - cam)
    delta = 1e-15 * (1.0 + (np.abs(cam).max() + np.abs(x).max()) / r)
    for turn in (-delta, delta):
        moved = _line_prior(s_major, s_minor, axis + turn)[None]
        sens = max(
            sens, abs(q_paper(x[None], cams, mu[None], moved, diameter, ref_erf)[0, 0, 0] - want)
        )
    if sens <= 1e-3:
        assert abs(q - want) <= 1e-12 + 1e-9 * want + 2 * sens, (q, want, sens)
    vis = np.ones((1, 1), bool)
    for seen, p_want in (([True], 1.0 - q), ([False], q)):
        p = pattern_probability(
            x[None], seen, cams, mu[None], cov, diameter, visibility=vis, erf=mode
        )
        assert p[0] == pytest.approx(p_want, rel=1e-12, abs=1e-15)


def test_all_clear_is_clamped_where_rectangles_overlap(open_room):
    """Every camera's rectangle ends at x: a prior sitting on x makes Σ_s q_s > 1 (approximation
    (d) overshoots); eq. 5's factors are clamped at 0 and p(η | x) stays a probability."""
    cams = _cams(open_room, "n8")
    x = np.array([[50.0, 50.0]])
    mu = np.array([[50.0, 50.0]])
    cov = (np.eye(2) * 0.5)[None]
    q = occlusion_probability(x, cams, mu, cov, D)
    assert q.sum() > 1.0
    assert all_clear_probability(x, cams, mu, cov, D)[0] == 0.0
    for seen in itertools.product([False, True], repeat=4):
        sub = _cams(open_room, "n4")
        p = pattern_probability(x, np.array(seen), sub, mu, cov, D)
        assert 0.0 <= p[0] <= 1.0


# --- the full likelihood: compiled kernels against the NumPy reference, 1e-9 relative ----------


def _random_scene(rng, room, camset, n_points=250, k=30):
    cams = _cams(room, camset)
    vis = build_visibility(room, cams)
    pts = rng.uniform(2, 98, (n_points, 2))
    mu = rng.uniform(0, 100, (k, 2))
    A = rng.normal(size=(k, 2, 2)) * rng.uniform(0.3, 6, (k, 1, 1))
    covs = A @ np.swapaxes(A, 1, 2)
    n_iso = k // 2
    covs[:n_iso] = np.eye(2) * rng.uniform(0.5, 40, (n_iso, 1, 1))
    covs[0] = 0.0  # a degenerate one
    truth = pts[rng.integers(len(pts))]
    z = project(cams, truth[None])[0] + rng.normal(0, 2, len(cams))
    return cams, vis, pts, mu, covs, z


def _assert_agree(a, b, log_scale=None, rtol=1e-9, floor=1e-14):
    """Likelihoods agree to `rtol` relative, or to `floor` times the round-off scale of eq. 6's
    inclusion-exclusion (the sum of its terms' absolute values: the sum cancels, so no
    implementation gets a value far below that scale to 1e-9 relative). Scaled by the cloud's
    largest likelihood to stay in floating-point range."""
    top = max(np.max(a), np.max(b))
    if not np.isfinite(top):
        assert np.all(np.isneginf(a)) and np.all(np.isneginf(b))
        return
    fa, fb = np.exp(a - top), np.exp(b - top)
    scale = fb if log_scale is None else np.exp(np.minimum(log_scale - top, 700.0))
    assert np.all(np.abs(fa - fb) <= rtol * fb + floor * scale)


@pytest.mark.parametrize("room_name", ["open_room", "block_room"])
@pytest.mark.parametrize("camset", ["n2", "n4", "n8"])
def test_kernels_match_reference(request, room_name, camset, seed=0):
    room = request.getfixturevalue(room_name)
    rng = np.random.default_rng(zlib.crc32(f"{room_name}/{camset}/{seed}".encode()))
    cams, vis, pts, mu, covs, z = _random_scene(rng, room, camset)
    visible = vis.sees(pts)
    pd_cams = replace(cams, p_detect=rng.uniform(0.6, 1.0, len(cams)))
    for trial in range(4):
        zz = z.copy()
        zz[rng.random(len(cams)) < 0.5] = np.nan
        c = pd_cams if trial % 2 else cams
        for kind in ("gaussian", "perfect", "none"):
            for erf_mode, ref_erf in (("fast", erf_fast_np), ("exact", scipy_erf)):
                like = Likelihood(c, D, visibility=vis, erf=erf_mode)
                got = like.log_likelihood(pts, zz, like.occlusion(MODELS[kind], mu, covs))
                want, scale = log_likelihood(
                    pts, zz, c, kind, mu, covs, D, visible, erf=ref_erf, return_scale=True
                )
                _assert_agree(got, want, scale)


# --- mounting heights (issue 13): A_s(x) shortened to the part below the people's heads ---------


def _random_span(rng, n):
    """(t_lo, t_hi) per camera: high cameras ([t0, 1]), one whose sight line passes over every
    head (empty), one below the people looking up at a higher point ([0, t_hi])."""
    lo, hi = rng.uniform(0.0, 0.9, n), np.ones(n)
    lo[0], hi[0] = 0.6, 0.4
    if n > 2:
        lo[1], hi[1] = 0.0, rng.uniform(0.2, 0.9)
    return lo, hi


@pytest.mark.parametrize("camset", ["n4", "n8"])
def test_kernels_match_reference_with_heights(open_room, camset):
    rng = np.random.default_rng(zlib.crc32(f"heights/{camset}".encode()))
    cams, vis, pts, mu, covs, z = _random_scene(rng, open_room, camset)
    visible = vis.sees(pts)
    span = _random_span(rng, len(cams))
    for _ in range(3):
        zz = z.copy()
        zz[rng.random(len(cams)) < 0.5] = np.nan
        for kind in ("gaussian", "perfect"):
            for erf_mode, ref_erf in (("fast", erf_fast_np), ("exact", scipy_erf)):
                like = Likelihood(cams, D, visibility=vis, erf=erf_mode, span=span)
                got = like.log_likelihood(pts, zz, like.occlusion(MODELS[kind], mu, covs))
                want, scale = log_likelihood(
                    pts, zz, cams, kind, mu, covs, D, visible, ref_erf, True, span=span
                )
                _assert_agree(got, want, scale)
    q = occlusion_probability(pts, cams, mu, covs, D, span=span)
    assert np.all(q[:, 0, :] == 0.0)  # the camera whose sight line passes over every head
    assert np.allclose(q, q_paper(pts, cams, mu, covs, D, span=span), rtol=1e-9, atol=1e-15)


def test_the_2d_span_gives_the_2d_numbers_bit_for_bit(open_room):
    """t_lo = 0, t_hi = 1 for every camera (a camera no higher than the people) is the paper's
    model: every number equal to the last bit, for each occlusion model and erf."""
    rng = np.random.default_rng(31)
    cams, vis, pts, mu, covs, z = _random_scene(rng, open_room, "n8")
    z[rng.random(len(cams)) < 0.5] = np.nan
    flat = (np.zeros(len(cams)), np.ones(len(cams)))
    for erf_mode in ("fast", "exact"):
        a = Likelihood(cams, D, visibility=vis, erf=erf_mode)
        b = Likelihood(cams, D, visibility=vis, erf=erf_mode, span=flat)
        for model in MODELS.values():
            got = b.log_likelihood(pts, z, b.occlusion(model, mu, covs))
            assert np.array_equal(a.log_likelihood(pts, z, a.occlusion(model, mu, covs)), got)
        q = occlusion_probability(pts, cams, mu, covs, D, erf=erf_mode)
        assert np.array_equal(
            q, occlusion_probability(pts, cams, mu, covs, D, erf=erf_mode, span=flat)
        )


HEIGHT_CASES = [  # (share t of the sight line where the prior sits, σ_maj, σ_min, tilt from the ray)
    (0.85, 0.4, 0.4, 0.0),
    (0.9, 0.6, 0.3, 1.0),
    (0.8, 0.5, 0.5, 0.0),
    (0.75, 0.8, 0.3, 0.6),  # 0.6 m past where people start to block: the round end matters
    (0.4, 1.0, 1.0, 0.0),  # over the part where the camera sees over every head
]


def test_q_with_heights_matches_monte_carlo_in_3d():
    """retail-store (cameras at 3 m, people 1.75 m, visible point at 1.17 m): q of eq. 4 over the
    shortened A_s(x) against Monte Carlo over the Gaussian prior with the 3-D test (the sight line
    from the camera to the target's visible point through a person's cylinder,
    tests/sightline_oracle.py): within 0.01 plus the mass in the round ends of the blocking
    stadium that the rectangle leaves out (measured on the same samples; it is below 0.005 except
    for a prior centred 0.6 m past the start of the blocking part). The 2-D q is far off."""
    from sightline_oracle import people_block_3d

    from occplan.model.sightline import people_block_span

    room = load_room("rooms/retail-store.toml")
    mounts = list(room.mounts[:4])
    cams = Cameras.from_mounts(mounts)
    span = people_block_span(cams, room.crowd_height, room.visible_height)
    assert np.all(span[0] > 0.5) and np.all(span[1] == 1.0)  # they see over people near them
    d = room.crowd.diameter
    rng = np.random.default_rng(41)
    flat_wrong = 0
    for i, m in enumerate(mounts):
        c = np.asarray(m.position)
        e = np.array([np.cos(m.heading), np.sin(m.heading)])
        x = c + 9.0 * e
        for t, smaj, smin, tilt in HEIGHT_CASES:
            mu = c + t * (x - c)
            cov = _cov(smaj, smin, m.heading + tilt)
            q = occlusion_probability(x[None], cams, mu[None], cov[None], d, span=span)[0, i, 0]
            people = rng.multivariate_normal(mu, cov, size=60_000)
            hit = people_block_3d(room, mounts, np.repeat(x[None], len(people), 0), people[:, None])
            rel = people - c
            a, b = rel @ e, rel @ np.array([-e[1], e[0]])
            rect = (a >= span[0][i] * 9.0) & (a <= 9.0) & (np.abs(b) <= d / 2)
            ends = np.mean(hit[:, i] & ~rect)
            assert abs(q - hit[:, i].mean()) <= 0.01 + ends, (m.id, t, q, hit[:, i].mean(), ends)
            assert ends < 0.005 or t == 0.75
            q2d = occlusion_probability(x[None], cams, mu[None], cov[None], d)[0, i, 0]
            flat_wrong += abs(q2d - hit[:, i].mean()) > 0.05
    assert flat_wrong >= 4  # the flat model would be wrong here


def test_cloud_skipping_changes_nothing(open_room):
    """Dropping occluders that cannot reach the cloud's lines of sight (zcut) leaves the result."""
    rng = np.random.default_rng(5)
    cams = _cams(open_room, "n4")
    pts = np.array([50.0, 40.0]) + rng.normal(0, 1.5, (400, 2))
    mu = rng.uniform(0, 100, (40, 2))
    covs = np.eye(2)[None] * rng.uniform(0.5, 4, (40, 1, 1))
    z = project(cams, np.array([[50.0, 40.0]]))[0]
    z[[1, 3]] = np.nan
    skip, keep = Likelihood(cams, D), Likelihood(cams, D, zcut=None)
    a = skip.log_likelihood(pts, z, skip.occlusion(GaussianOccluders, mu, covs))
    b = keep.log_likelihood(pts, z, keep.occlusion(GaussianOccluders, mu, covs))
    assert skip.zcut == kernels.ZCUT
    _assert_agree(a, b, rtol=1e-12, floor=0.0)


# --- p(η | x) against brute force: sampled occluders, exact lines of sight ----------------------


def _in_rectangle(occ, cam, x, diameter):
    """(n, K) bool: occluder centres inside A_s(x), the rectangle of eq. 4."""
    e = (x - cam) / np.linalg.norm(x - cam)
    rel = occ - cam
    a = rel @ e
    b = rel @ np.array([-e[1], e[0]])
    return (a >= 0) & (a <= np.linalg.norm(x - cam)) & (np.abs(b) <= diameter / 2)


def _brute_force_patterns(rng, cams, vis, x, mu, covs, diameter, n=60_000):
    """Empirical distribution of η at x: occluders drawn from their priors, a camera sees x when
    its static view is clear, no occluder centre is within D/2 of the sight line (the world's rule)
    and it detects (p_detect). Also returns the bound on what eqs. 4-5 neglect, measured on the same
    samples: the mass where two cameras' rectangles overlap (step (d)) and the mass in the stadium's
    round ends that the rectangle leaves out (step (b) of eq. 4 uses the rectangle)."""
    N = len(cams)
    static = vis.sees(x[None])[0] if vis is not None else in_field_of_view(cams, x[None])[0]
    occ = np.stack(
        [rng.multivariate_normal(m, c, size=n) for m, c in zip(mu, covs, strict=True)], 1
    )
    seen = np.empty((n, N), bool)
    rect = []
    neglected = 0.0
    for i in range(N):
        d = segment_distance(occ, cams.positions[i], x)  # (n, K)
        block = d < diameter / 2
        seen[:, i] = static[i] & ~np.any(block, axis=1)
        r = _in_rectangle(occ, cams.positions[i], x, diameter)
        if static[i]:
            neglected += np.sum(np.mean(block & ~r, axis=0))
            rect.append(r)
    for r1, r2 in itertools.combinations(rect, 2):
        neglected += np.sum(np.mean(r1 & r2, axis=0))
    seen &= rng.random((n, N)) < cams.p_detect
    keys, counts = np.unique(seen, axis=0, return_counts=True)
    freq = {tuple(bool(v) for v in k): c / n for k, c in zip(keys, counts, strict=True)}
    return freq, n, neglected


def _check_patterns(rng, cams, vis, points, mu, covs, tol=0.0):
    """Every pattern's p(η | x) against brute force, within 5 standard errors plus what the
    approximation neglects (each of the 2^|Z| inclusion-exclusion terms can be off by it)."""
    worst = 0.0
    for x in points:
        freq, n, neglected = _brute_force_patterns(rng, cams, vis, x, mu, covs, D)
        allowed = 2 ** len(cams) * neglected + tol
        total = 0.0
        for eta in itertools.product([False, True], repeat=len(cams)):
            p = pattern_probability(x[None], np.array(eta), cams, mu, covs, D, visibility=vis)[0]
            total += p
            f = freq.get(eta, 0.0)
            se = np.sqrt(max(f * (1 - f), 1.0 / n) / n)
            assert abs(p - f) <= 5 * se + allowed, (x, eta, p, f, allowed)
            worst = max(worst, abs(p - f))
        assert total == pytest.approx(1.0, abs=2 ** len(cams) * allowed + 1e-9)
    return worst


def _priors_on_sight_lines(rng, cams, x, k=8, sigma=(2.0, 4.0), t=(0.15, 0.6), iso=True):
    """Priors centred along the lines of sight to x (where they matter), away from x itself."""
    mu, covs = [], []
    for _ in range(k):
        i = rng.integers(len(cams))
        mu.append(
            cams.positions[i] + rng.uniform(*t) * (x - cams.positions[i]) + rng.normal(0, 1, 2)
        )
        a, b = rng.uniform(*sigma), rng.uniform(*sigma)
        covs.append(np.eye(2) * a**2 if iso else _cov(max(a, b), min(a, b), rng.uniform(0, np.pi)))
    return np.array(mu), np.stack(covs)


def test_pattern_probability_cameras_far_apart(open_room):
    rng = np.random.default_rng(21)
    cams = _cams(open_room, "n4")
    vis = build_visibility(open_room, cams)
    x = np.array([[50.0, 50.0], [35.0, 60.0]])
    for iso in (True, False):
        mu, covs = _priors_on_sight_lines(rng, cams, x[0], iso=iso)
        # anisotropic priors add eq. 4's along-factor approximation (D small against σ here)
        _check_patterns(rng, cams, vis, x, mu, covs, tol=0.0 if iso else 0.004)


def test_pattern_probability_with_static_occluder_and_detection(block_room):
    """Partitioning of 4.3: cameras blocked by the static occluder drop out (and a 'seen' from one is
    impossible); p_detect < 1 enters as in the world."""
    rng = np.random.default_rng(22)
    cams = _cams(block_room, "n4")
    cams = replace(cams, p_detect=np.array([0.9, 0.7, 1.0, 0.8]))
    vis = build_visibility(block_room, cams)
    cand = rng.uniform(5, 95, (400, 2))
    sees = vis.sees(cand)
    pick = cand[(sees.sum(1) >= 2) & (sees.sum(1) < len(cams))][:2]  # some cameras blocked
    assert len(pick) == 2
    mu, covs = _priors_on_sight_lines(rng, cams, pick[0])
    _check_patterns(rng, cams, vis, pick, mu, covs)
    blocked = ~vis.sees(pick[:1])[0]
    assert blocked.any()
    eta = np.ones(len(cams), bool)
    assert pattern_probability(pick[:1], eta, cams, mu, covs, D, visibility=vis)[0] == 0.0


def test_pattern_probability_cameras_close_together(open_room):
    """Two cameras 4 units apart looking at a point 45 units away: their rectangles overlap over most
    of the sight line, which eq. 5's sum double-counts (the paper's step (d) assumes they do not).
    The brute force agrees within the overlap mass, and the error is real (not a loose test)."""
    rng = np.random.default_rng(23)
    model = open_room.camera_model
    mounts = [
        Mount("a", (0.0, 48.0), 0.0, model),
        Mount("b", (0.0, 52.0), 0.0, model),
        Mount("c", (50.0, 0.0), np.pi / 2, model),
    ]
    cams = Cameras.from_mounts(mounts)
    x = np.array([[45.0, 50.0]])
    mu, covs = _priors_on_sight_lines(rng, cams, x[0], k=6, sigma=(3.0, 5.0))
    worst = _check_patterns(rng, cams, None, x, mu, covs)
    assert worst > 0.01


def test_perfect_and_none_extremes(open_room):
    rng = np.random.default_rng(24)
    cams = _cams(open_room, "n4")
    occ = rng.uniform(0, 100, (40, 2))
    pts = rng.uniform(0, 100, (300, 2))
    for _ in range(5):
        eta = rng.random(4) < 0.6
        p = pattern_probability(pts, eta, cams, occ, None, D, occlusion=KnownPositions)
        fov = in_field_of_view(cams, pts)
        d = segment_distance(occ[None, None], cams.positions[None, :, None], pts[:, None, None])
        clear = fov & ~np.any(d < D / 2, axis=2)
        assert np.array_equal(p, np.all(clear == eta, axis=1).astype(float))
        pn = pattern_probability(pts, eta, cams, occlusion=NoInformation)
        assert np.array_equal(pn, np.all(fov[:, eta], axis=1).astype(float))


def test_measurement_log_likelihood(open_room):
    rng = np.random.default_rng(25)
    cams = _cams(open_room, "n4")
    pts = rng.uniform(10, 90, (50, 2))
    z = project(cams, pts[:1])[0] + rng.normal(0, 2, 4)
    z[2] = np.nan
    want = np.nansum(
        np.where(
            np.isnan(z), np.nan, norm.logpdf(z, project(cams, pts), measurement_std(cams, pts))
        ),
        axis=1,
    )
    assert np.allclose(measurement_log_likelihood(pts, z, cams), want, rtol=1e-12)


def test_bad_inputs(open_room):
    cams = _cams(open_room, "n4")
    pts = np.zeros((3, 2)) + 50
    with pytest.raises(ParameterError, match="^seen: "):
        pattern_probability(pts, np.array([True, False]), cams, occlusion=NoInformation)
    with pytest.raises(ParameterError, match="^prior_covs: "):
        occlusion_probability(pts, cams, np.zeros((2, 2)), np.zeros((3, 2, 2)), D)
    with pytest.raises(ParameterError, match="^prior_means: .*finite"):
        occlusion_probability(pts, cams, np.full((1, 2), np.nan), np.zeros((1, 2, 2)), D)
    with pytest.raises(ParameterError, match="^erf: "):
        Likelihood(cams, D, erf="bogus")
    with pytest.raises(ParameterError, match="^occlusion: "):
        pattern_probability(pts, np.ones(4, bool), cams, occlusion="bogus")


def test_each_prior_mode_has_its_occlusion_model():
    """The prior mode picks the occlusion model once: sensors and the visual hull are Gaussian."""
    assert occlusion_model_for(PriorSpec(PriorMode.NONE)) is NoInformation
    assert occlusion_model_for(PriorSpec(PriorMode.PERFECT)) is KnownPositions
    assert occlusion_model_for(PriorSpec.sensors(8.0)) is GaussianOccluders
    assert occlusion_model_for(PriorSpec(PriorMode.VISUAL_HULL)) is GaussianOccluders


def test_isotropic_priors_are_decomposed_as_the_eigen_decomposition_would_bit_for_bit():
    """`GaussianPriors.build`'s path for priors that are all exactly σ² I (the sensors' Kalman
    priors) gives every field the general path (numpy's eigh) gives the same priors, bit for bit:
    compared against a batch forced onto the general path by one tilted prior appended."""
    rng = np.random.default_rng(5)
    D = 3.33
    var = np.concatenate(
        [
            10.0 ** rng.uniform(-14, 6, 200),  # far below the floor to far above it
            [0.0, -1.0, (1e-6 * D) ** 2, 1.0, 11.642810770001],
        ]
    )
    means = rng.uniform(-50, 150, (len(var), 2))
    covs = var[:, None, None] * np.eye(2)
    fast = GaussianPriors.build(means, covs, D)
    tilted = np.array([[[2.0, 0.7], [0.7, 1.0]]])
    general = GaussianPriors.build(np.vstack([means, [[1.0, 2.0]]]), np.vstack([covs, tilted]), D)
    assert not general.iso[-1] and fast.iso.all()
    for name in ("means", "covs", "lam", "major", "det", "sigma_major", "sqrt_alpha", "iso"):
        a, b = getattr(fast, name), getattr(general, name)[: len(var)]
        assert a.dtype == b.dtype and a.shape == b.shape, name
        assert np.array_equal(a, b), name
