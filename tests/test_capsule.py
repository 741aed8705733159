"""The capsule occlusion region (issue 16): q over the region the world blocks (an occluder centre
within D/2 of the blockable part of the sight line) against an independent Monte Carlo oracle
(centres drawn from the prior, counted by their distance to the segment), and the correction of
assumption (d) for priors within D/2 of x (every camera's capsule contains that disc)."""

import itertools
import math

import numpy as np
import pytest
from scipy import integrate
from scipy.special import ndtr

from occplan.errors import ParameterError
from occplan.model.camera import Cameras
from occplan.model.room import Mount, load_room
from occplan.tracking.capsule_kernels import Z_SCREEN
from occplan.tracking.filter import TrackerSettings
from occplan.tracking.likelihood import (
    Likelihood,
    all_clear_probability,
    camera_table,
    occlusion_probability,
    pattern_probability,
)

D = 3.33
N_MC = 200_000  # standard error <= 0.0011: 0.01 is 9 standard errors


def _cameras(positions):
    model = load_room("rooms/paper-sim-open.toml").camera_model
    mounts = [Mount(f"c{i}", tuple(p), h, model) for i, (p, h) in enumerate(positions)]
    return Cameras.from_mounts(mounts)


def _cov(s_major, s_minor, theta):
    c, s = np.cos(theta), np.sin(theta)
    r = np.array([[c, -s], [s, c]])
    return r @ np.diag([s_major**2, s_minor**2]) @ r.T


def _dist_to_part(p, c, x, lo=0.0, hi=1.0):
    """Distance of points p (n, 2) to the part c + t (x - c), t in [lo, hi], of the segment."""
    v = x - c
    t = np.clip((p - c) @ v / (v @ v), lo, hi)
    d = p - c - t[:, None] * v
    return np.hypot(d[:, 0], d[:, 1])


def _mc_blocked(rng, mu, cov, c, x, lo=0.0, hi=1.0, n=N_MC):
    occ = rng.multivariate_normal(mu, cov, size=n)
    return float(np.mean(_dist_to_part(occ, c, x, lo, hi) < D / 2))


X = np.array([24.0, 7.0])
# priors at the camera (0, 0), at x, beyond x, behind the camera, on and off the sight line;
# isotropic (the Kalman filter's) from 0.02 D to 2 D, and elongated ones wider than D
PRIORS = [
    ((0.5, 0.3), 1.0, 1.0, 0.0),
    ((-1.0, 0.5), 1.0, 1.0, 0.0),
    ((0.0, 0.0), 3.3, 3.3, 0.0),
    ((-0.8, -1.0), 0.3, 0.3, 0.0),
    ((24.5, 7.5), 1.0, 1.0, 0.0),
    ((25.0, 6.0), 3.3, 3.3, 0.0),
    ((25.2, 7.0), 0.3, 0.3, 0.0),
    ((24.0, 7.0), 0.07, 0.07, 0.0),
    ((26.0, 8.0), 2.0, 2.0, 0.0),
    ((12.0, 4.5), 0.5, 0.5, 0.0),
    ((12.0, 2.0), 6.0, 6.0, 0.0),
    ((23.0, 8.0), 6.0, 4.0, 0.7),
    ((1.0, 1.0), 5.0, 3.5, 2.0),
    ((25.0, 6.5), 4.0, 3.4, 1.1),
    # r/σ_min at and about the half-disc's Taylor switch (RHO_TAYLOR = 0.6; 0.5: the Kalman's)
    ((25.5, 8.0), 3.33, 3.33, 0.0),
    ((-1.5, -0.5), 3.33, 3.33, 0.0),
    ((24.5, 5.0), 2.82, 2.82, 0.0),
    ((23.0, 9.0), 2.73, 2.73, 0.0),
    ((26.0, 7.5), 5.0, 2.8, 0.4),
    ((0.5, -1.5), 6.0, 2.75, 1.3),
]


@pytest.mark.parametrize("erf", ["fast", "tail", "exact"])
def test_capsule_q_matches_monte_carlo_near_the_camera_and_near_x(erf):
    rng = np.random.default_rng(5)
    cams = _cameras([((0.0, 0.0), 0.0)])
    worst_rect = 0.0
    for mu, a, b, th in PRIORS:
        cov = _cov(a, b, th)
        mu = np.array(mu)
        mc = _mc_blocked(rng, mu, cov, np.zeros(2), X)
        q = occlusion_probability(
            X[None], cams, mu[None], cov[None], D, erf=erf, occlusion_region="capsule"
        )[0, 0, 0]
        rect = occlusion_probability(X[None], cams, mu[None], cov[None], D, erf=erf)[0, 0, 0]
        assert abs(q - mc) <= 0.01, (mu, a, b, th, q, mc)
        worst_rect = max(worst_rect, abs(rect - mc))
    assert worst_rect > 0.2  # the paper's rectangle misses the ends (issue 16: up to 0.26)


@pytest.mark.parametrize("erf", ["fast", "tail"])
def test_capsule_q_of_priors_narrow_along_the_ray_near_an_end(erf):
    """Elongated priors across the ray, narrow along it (σ 0.01-0.05), a little before x or
    after the camera: their half-discs are kept by the screen (σ_maj is large) although the
    along density at the disc is exp(-300) or less. q stays a probability within 0.01 of Monte
    Carlo (it was 1e179 or NaN: exp_neg far below its range)."""
    rng = np.random.default_rng(8)
    cams = _cameras([((0.0, 0.0), 0.0)])
    e = X / np.linalg.norm(X)
    th = math.atan2(e[1], e[0]) + math.pi / 2  # major axis across the ray
    for along, s_a, s_b in [(-0.5, 0.02, 1.0), (-0.9, 0.01, 2.0), (1.0, 0.05, 1.5)]:
        mu = X + along * e if along < 0 else along * e  # before x, or after the camera
        cov = _cov(s_b, s_a, th)
        mc = _mc_blocked(rng, mu, cov, np.zeros(2), X)
        q = occlusion_probability(
            X[None], cams, mu[None], cov[None], D, erf=erf, occlusion_region="capsule"
        )[0, 0, 0]
        assert 0.0 <= q <= 1.0 and abs(q - mc) <= 0.01, (along, s_a, s_b, q, mc)


def test_capsule_with_heights_is_the_capsule_of_the_blockable_part():
    """With mounting heights people block only [t_lo, 1] of the sight line: the capsule is the
    D/2-neighbourhood of that part (the world's rule), its half-disc at c + t_lo (x - c)."""
    rng = np.random.default_rng(6)
    cams = _cameras([((0.0, 0.0), 0.0)])
    span = (np.array([0.4]), np.array([1.0]))
    c0 = 0.4 * X
    for mu, s in [(c0 + (0.3, -0.6), 1.0), (c0 - (1.0, 0.2), 0.5), (X + (0.5, 0.5), 2.0)]:
        cov = np.eye(2) * s**2
        mc = _mc_blocked(rng, np.array(mu), cov, np.zeros(2), X, 0.4, 1.0)
        q = occlusion_probability(
            X[None],
            cams,
            np.array([mu]),
            cov[None],
            D,
            erf="tail",
            span=span,
            occlusion_region="capsule",
        )[0, 0, 0]
        assert abs(q - mc) <= 0.01, (mu, q, mc)


def test_capsule_refuses_spans_that_stop_short_of_the_object():
    cams = _cameras([((0.0, 0.0), 0.0), ((30.0, 0.0), np.pi / 2)])
    span = (np.array([0.0, 0.0]), np.array([1.0, 0.7]))
    with pytest.raises(ParameterError, match="occlusion_region"):
        Likelihood(cams, D, span=span, occlusion_region="capsule")
    with pytest.raises(ParameterError, match="occlusion_region"):
        occlusion_probability(X[None], cams, X[None], np.eye(2)[None], D, occlusion_region="oval")
    with pytest.raises(ParameterError, match="occlusion_region"):
        TrackerSettings(occlusion_region="stadium")
    assert camera_table(cams).shape[0] == 2
    Likelihood(cams, D, span=span)  # the rectangle takes any span


def _mc_patterns(rng, cams, x, mu, covs, n=N_MC):
    """η's distribution at x (every camera sees x statically, p_detect = 1): the world's rule."""
    occ = np.stack([rng.multivariate_normal(m, c, size=n) for m, c in zip(mu, covs, strict=True)])
    seen = np.stack(
        [
            ~np.any(np.stack([_dist_to_part(o, c, x) < D / 2 for o in occ]), axis=0)
            for c in cams.positions
        ],
        1,
    )
    return {eta: float(np.mean(np.all(seen == np.array(eta), axis=1))) for eta in _etas(cams)}


def _etas(cams):
    return list(itertools.product([False, True], repeat=len(cams)))


def test_assumption_d_priors_within_d_over_2_of_x():
    """A prior within D/2 of x blocks every camera at once; the capsule's correction counts that
    disc once, so p(all cameras miss) and every other pattern match Monte Carlo within 0.01,
    where the rectangle's p(all miss) is off by more (issue 16)."""
    rng = np.random.default_rng(8)
    x = np.array([20.0, 15.0])
    cams = _cameras([((0.0, 15.0), 0.0), ((20.0, 0.0), np.pi / 2), ((40.0, 30.0), -2.5)])
    mu = np.array([[20.3, 15.2], [10.0, 15.5], [20.0, 24.0]])
    covs = np.stack([np.eye(2) * 0.8**2, np.eye(2) * 1.5**2, np.eye(2) * 2.0**2])
    vis = np.ones((1, 3), bool)
    mc = _mc_patterns(rng, cams, x, mu, covs)
    worst = {"rectangle": 0.0, "capsule": 0.0}
    for region in worst:
        for erf in ("fast", "tail"):
            total = 0.0
            for eta in _etas(cams):
                p = pattern_probability(
                    x[None],
                    np.array(eta),
                    cams,
                    mu,
                    covs,
                    D,
                    visibility=vis,
                    erf=erf,
                    occlusion_region=region,
                )[0]
                total += p
                worst[region] = max(worst[region], abs(p - mc[eta]))
                if region == "capsule":
                    assert abs(p - mc[eta]) <= 0.01, (erf, eta, p, mc[eta])
            if region == "capsule":
                assert total == pytest.approx(1.0, abs=0.01)
    assert worst["rectangle"] > 0.05
    clear = all_clear_probability(
        x[None], cams, mu, covs, D, erf="tail", occlusion_region="capsule"
    )[0]
    assert abs(clear - mc[(True, True, True)]) <= 0.01


def _half_disc_oracle(mu, cov):
    """Mass of the half-disc {a >= 0, a² + b² <= (D/2)²} under N(mu, cov), (a, b) coordinates:
    b outside by adaptive quadrature, a inside in closed form (the kernel integrates the other
    way round, a outside by a fixed rule)."""
    r = D / 2
    saa, sab, sbb = cov[0, 0], cov[0, 1], cov[1, 1]
    sa = math.sqrt(saa - sab * sab / sbb)

    def f(b):
        ma = mu[0] + sab / sbb * (b - mu[1])
        w = math.sqrt(max(r * r - b * b, 0.0))
        pb = math.exp(-0.5 * (b - mu[1]) ** 2 / sbb) / math.sqrt(2 * math.pi * sbb)
        return pb * (ndtr((w - ma) / sa) - ndtr(-ma / sa))

    pts = [mu[1]] if abs(mu[1]) < r else None
    return integrate.quad(f, -r, r, points=pts, limit=400, epsabs=1e-13, epsrel=1e-10)[0]


def _half_disc_cases():
    """Priors near x from 0.03 D/2 to 4 D/2 (narrow: the across factor a steep step in a; wide:
    the fast erf's 5-node rule), elongated and tilted, plus isotropic ones just inside and just
    outside the fast screen (mean at D/2 + Z_SCREEN σ from x)."""
    r = D / 2
    rng = np.random.default_rng(3)
    out = []
    for _ in range(80):
        smaj = r * np.exp(rng.uniform(np.log(0.03), np.log(4.0)))
        smin = smaj * (rng.uniform(0.3, 1.0) if rng.random() < 0.5 else 1.0)
        th = rng.uniform(0.0, np.pi)
        off = rng.uniform(-1.0, 1.0, 2) * (r + 2.5 * smaj)
        off[0] = abs(off[0])
        out.append((off, _cov(smaj, smin, th)))
    for s in (0.5, 3.35, 6.0):
        for f in (0.97, 1.03):
            for ang in (0.0, 1.0):
                d = (r + f * Z_SCREEN * s) * np.array([np.cos(ang), np.sin(ang)])
                out.append((d, np.eye(2) * s * s))
    return out


@pytest.mark.parametrize("erf", ["fast", "tail"])
def test_half_disc_at_x_matches_an_independent_quadrature(erf):
    """The capsule's half-disc beyond x (q_capsule - q_rectangle with the camera far away) within
    1e-3 of the oracle, narrow priors included (the old ±8.5 σ window with 12 nodes was up to 0.2
    off), and within 3e-5 where the fast screen drops it (its bound: 1e-5 per half-disc)."""
    cams = _cameras([((0.0, 0.0), 0.0)])
    x = np.array([40.0, 0.0])  # the sight line along +x: the half-disc at x faces +x
    worst = 0.0
    for off, cov in _half_disc_cases():
        mu = (x + off)[None]
        caps = occlusion_probability(
            x[None], cams, mu, cov[None], D, erf=erf, occlusion_region="capsule"
        )[0, 0, 0]
        rect = occlusion_probability(x[None], cams, mu, cov[None], D, erf=erf)[0, 0, 0]
        want = _half_disc_oracle(off, cov)
        worst = max(worst, abs(caps - rect - want))
        if want < 1e-4:
            assert abs(caps - rect - want) <= 3e-5, (off, cov, caps - rect, want)
    assert worst <= 1e-3, worst


@pytest.mark.parametrize("erf", ["fast", "tail"])
def test_disc_probability_of_isotropic_priors_is_the_noncentral_chi_square(erf):
    """P_B = P(|c - x| <= D/2) of assumption (d): |c - x|²/σ² is noncentral χ² with 2 degrees
    of freedom for an isotropic prior. Wide priors (σ >= 1.5 D/2) take a closed series: within
    1e-9 relative of scipy's ncx2 down to P_B = 1e-15 (the tail erf keeps them out to 8.5 σ);
    narrower ones the two half-discs' quadrature, within 1e-3 absolute."""
    from scipy.stats import ncx2

    from occplan.tracking.capsule_kernels import disc_probability_all
    from occplan.tracking.likelihood import GaussianPriors

    rng = np.random.default_rng(9)
    cams = camera_table(_cameras([((0.0, 0.0), 0.0)]))
    r = D / 2
    sig = np.concatenate([rng.uniform(1.5 * r, 4 * r, 30), rng.uniform(0.05, 1.4 * r, 10)])
    dist = sig * rng.uniform(0.0, 8.0, len(sig))
    ang = rng.uniform(0, 2 * np.pi, len(sig))
    means = X + dist[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    covs = sig[:, None, None] ** 2 * np.eye(2)
    pri = GaussianPriors.build(means, covs, D)
    tables, order = pri.tables(cams, tail=erf == "tail", capsule=True)
    pb = disc_probability_all(X[None], cams, tables, order, len(sig), r)[0]
    want = ncx2.cdf((r / sig) ** 2, 2, (dist / sig) ** 2)
    wide = sig >= 1.5 * r
    kept = want > (1e-15 if erf == "tail" else 1e-4)  # the fast screen drops below ~1e-5
    assert kept[wide].sum() >= 12
    np.testing.assert_allclose(pb[wide & kept], want[wide & kept], rtol=1e-9)
    assert np.abs(pb - want).max() <= 1e-3


def _taylor_cases():
    """Priors near x at r/σ_min = 0.3, 0.5 (the Kalman priors: σ = 3.35), 0.59 (inside the
    Taylor switch RHO_TAYLOR = 0.6) and 0.61 (just outside: the 4-node rule), isotropic and
    elongated (σ_maj up to 3 σ_min) and tilted, with means from the disc out to 3 σ_maj."""
    r = D / 2
    rng = np.random.default_rng(11)
    out = []
    for rho in (0.3, 0.5, 0.59, 0.61):
        for k in range(16):
            smin = r / rho
            smaj = smin * (1.0 if k % 2 else rng.uniform(1.0, 3.0))
            off = rng.uniform(-1.0, 1.0, 2) * (r + 3.0 * smaj) * (k / 16.0)
            off[0] = abs(off[0])
            out.append((rho, off, _cov(smaj, smin, rng.uniform(0.0, np.pi))))
    return out


def test_half_disc_of_wide_priors_by_the_taylor_series_within_1e_5():
    """erf="fast": wide priors (r/σ_min <= RHO_TAYLOR) take the half-disc's Taylor series about
    its centre: within 1e-5 of the oracle (the 4-node rule it replaced: 5.4e-5 at most); just
    beyond the switch the 4-node rule, within 1e-4."""
    from occplan.tracking.capsule_kernels import RHO_TAYLOR

    cams = _cameras([((0.0, 0.0), 0.0)])
    x = np.array([40.0, 0.0])
    worst = {}
    for rho, off, cov in _taylor_cases():
        mu = (x + off)[None]
        caps = occlusion_probability(
            x[None], cams, mu, cov[None], D, erf="fast", occlusion_region="capsule"
        )[0, 0, 0]
        rect = occlusion_probability(x[None], cams, mu, cov[None], D, erf="fast")[0, 0, 0]
        want = _half_disc_oracle(off, cov)
        if want > 1e-4:  # kept by the screen
            worst[rho] = max(worst.get(rho, 0.0), abs(caps - rect - want))
    assert RHO_TAYLOR == 0.6 and len(worst) == 4
    assert max(worst[0.3], worst[0.5], worst[0.59]) <= 1e-5, worst
    assert worst[0.61] <= 1e-4, worst
