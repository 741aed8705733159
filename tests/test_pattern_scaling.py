"""p(η | x) stays polynomial in the cameras that miss (issue 17).

At or below `kernels.NZ_EXACT` cameras that could see x but report a miss, eq. 6's subset sum is
the kernel of f4e4232 bit for bit; beyond, assumed-density filtering over those cameras
(`kernels._pattern_adf`), polynomial in N, exact when at most one occluder touches two or more of
them, and within the accuracy of docs/performance.md elsewhere (measured against the exact sum).
"""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np
import pytest

from occplan.model.camera import Cameras
from occplan.tracking import kernels
from occplan.tracking.likelihood import GaussianPriors, camera_table, occlusion_probability

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import reference_kernel_f4e4232 as today  # noqa: E402

D = 0.5
# the approximation's stated accuracy in log p beyond the threshold (docs/performance.md)
MEDIAN_LOG_ERROR = 0.1
P90_LOG_ERROR = 0.4


def ring(n: int, radius: float = 10.0, p_detect: float = 0.9) -> Cameras:
    """n cameras on a circle, each facing the centre (a hall where all see the floor)."""
    ang = np.linspace(0.0, 2 * np.pi, n, endpoint=False) + 0.1
    pos = radius * np.column_stack([np.cos(ang), np.sin(ang)])
    one = np.ones(n)
    return Cameras(
        ids=tuple(f"c{i}" for i in range(n)),
        positions=pos,
        headings=ang + np.pi,
        focal_px=500.0 * one,
        half_fov=np.deg2rad(60.0) * one,
        max_range=np.inf * one,
        sigma_pos=0.05 * one,
        sigma_theta=0.01 * one,
        sigma_read=1.0 * one,
        p_detect=p_detect * one,
        costs=one,
    )


def scene(rng, n_cams, k, n_points=40, spread=1.5):
    cams = ring(n_cams)
    pts = rng.normal(0.0, spread, (n_points, 2))
    means = rng.normal(0.0, 2.5, (k, 2))
    covs = np.array([np.eye(2) * rng.uniform(0.3, 1.5) ** 2 for _ in range(k)])
    return cams, np.ascontiguousarray(pts), means, covs


def new_kernel(cams, pts, seen, means, covs):
    pri = GaussianPriors.build(means, covs, D)
    tab = camera_table(cams)
    vis = np.ones((len(pts), len(cams)), dtype=np.bool_)
    tables, _ = pri.tables(tab)
    out = np.empty(len(pts))
    kernels.log_pattern_gaussian(pts, vis, seen, tab, tables, 0.5 * D, False, out)
    return out


def today_kernel(cams, pts, seen, means, covs):
    pri = GaussianPriors.build(means, covs, D)
    tab = camera_table(cams)
    vis = np.ones((len(pts), len(cams)), dtype=np.bool_)
    return today.log_likelihood_pattern(
        pts, vis, seen, tab, pri.means, pri.lam, pri.major, pri.iso,
        pri.sigma_major, pri.sqrt_alpha, 0.5 * D, None,
    )  # fmt: skip


def unclamped(q, seen):
    return np.all(q.sum(axis=1) <= 1.0, axis=1)


def oracle_by_occluder_outcomes(q, seen, p_detect):
    """Exact p(η | x) under eq. 5's disjoint rectangles by enumerating each occluder's outcome
    (blocks a camera of O, blocks camera j, blocks none): polynomial in N, exponential in K."""
    n_p, n, k = q.shape
    z = np.nonzero(~seen)[0]
    pd_o = np.prod(p_detect[seen])
    out = np.zeros(n_p)
    choices = [None] + list(z)  # None: blocks nothing; blocking O gives F = 0, no term
    for combo in itertools.product(choices, repeat=k):
        prob = np.ones(n_p)
        blocked = set()
        for m, c in enumerate(combo):
            if c is None:
                prob = prob * (1.0 - q[:, :, m].sum(axis=1))
            else:
                prob = prob * q[:, c, m]
                blocked.add(c)
        f = pd_o * np.prod([1.0 - p_detect[j] for j in z if j not in blocked])
        out += prob * f
    return out


@pytest.mark.parametrize("n_cams,n_seen", [(4, 1), (6, 0), (8, 0), (9, 1), (10, 3)])
def test_at_or_below_the_threshold_bit_for_bit_todays_kernel(n_cams, n_seen):
    rng = np.random.default_rng(n_cams * 10 + n_seen)
    for _ in range(3):
        cams, pts, means, covs = scene(rng, n_cams, k=12)
        seen = np.zeros(n_cams, dtype=np.bool_)
        seen[rng.choice(n_cams, n_seen, replace=False)] = True
        assert (~seen).sum() <= kernels.NZ_EXACT
        a = new_kernel(cams, pts, seen, means, covs)
        b = today_kernel(cams, pts, seen, means, covs)
        assert np.array_equal(a, b)


def log_errors(a, b, ok):
    m = ok & (b > 0.0)
    return np.abs(np.log(a[m]) - np.log(b[m]))


@pytest.mark.parametrize("n_cams,n_seen", [(10, 0), (12, 1), (12, 3)])
def test_beyond_the_threshold_close_to_the_exact_sum(n_cams, n_seen):
    """Where today's exact sum is still affordable (<= 12 cameras miss), the approximation is
    close to it in log p (the tracker's weights), over random crowded scenes."""
    rng = np.random.default_rng(100 + n_cams + n_seen)
    errs = []
    for _ in range(4):
        cams, pts, means, covs = scene(rng, n_cams, k=8)
        seen = np.zeros(n_cams, dtype=np.bool_)
        seen[rng.choice(n_cams, n_seen, replace=False)] = True
        assert (~seen).sum() > kernels.NZ_EXACT
        q = occlusion_probability(pts, cams, means, covs, D, erf="fast")
        a = np.exp(new_kernel(cams, pts, seen, means, covs))
        b = np.exp(today_kernel(cams, pts, seen, means, covs))
        errs.append(log_errors(a, b, unclamped(q, seen)))
    e = np.concatenate(errs)
    assert len(e) > 50
    assert np.median(e) < MEDIAN_LOG_ERROR and np.percentile(e, 90) < P90_LOG_ERROR


def test_beyond_the_threshold_exact_with_one_shared_occluder():
    """ADF is exact when at most one occluder touches two or more of the cameras that miss."""
    rng = np.random.default_rng(3)
    n_cams = 12
    cams, pts, _, _ = scene(rng, n_cams, k=1, n_points=40, spread=0.6)
    cams = ring(n_cams, p_detect=0.5)
    # one prior beside the cloud (touches several sight lines), others near single cameras' lines
    ang = np.linspace(0.0, 2 * np.pi, n_cams, endpoint=False) + 0.1
    near = 7.0 * np.column_stack([np.cos(ang[:4]), np.sin(ang[:4])])
    means = np.vstack([[2.5, 0.5], near])
    covs = np.array([np.eye(2) * 0.5**2] + [np.eye(2) * 0.3**2] * 4)
    seen = np.zeros(n_cams, dtype=np.bool_)
    q = occlusion_probability(pts, cams, means, covs, D, erf="fast")
    assert np.all(((q[:, :, 1:] > 0).sum(axis=1)) <= 1)  # the others touch one camera each
    assert np.all((q[:, :, 0] > 0).sum(axis=1) >= 2) and unclamped(q, seen).all()
    a = np.exp(new_kernel(cams, pts, seen, means, covs))
    b = np.exp(today_kernel(cams, pts, seen, means, covs))
    # eq. 6's alternating sum is only accurate to its round-off scale Σ_T |terms| = Π (1 + p_j)
    scale = np.prod(1.0 + cams.p_detect)
    assert np.all(np.abs(a - b) <= 1e-9 * b + 1e-15 * scale)


def test_forty_cameras_missing_stays_polynomial_and_close_to_exact():
    """40 cameras that all see x and report a miss: today's kernel would allocate 2^40 subsets;
    the approximation answers, close to an exact oracle over the occluders' outcomes."""
    rng = np.random.default_rng(5)
    n_cams = 40
    cams, pts, _, _ = scene(rng, n_cams, k=2, n_points=30, spread=0.8)
    means = np.array([[4.0, 0.0], [-3.0, 3.0]])  # beside the cloud: each touches ~10 sight lines
    covs = np.array([np.eye(2) * 0.4**2] * 2)
    seen = np.zeros(n_cams, dtype=np.bool_)
    a = np.exp(new_kernel(cams, pts, seen, means, covs))
    q = occlusion_probability(pts, cams, means, covs, D, erf="fast")
    ok = unclamped(q, seen)
    assert ok.sum() > len(pts) // 2
    exact = oracle_by_occluder_outcomes(q[ok], seen, cams.p_detect)
    e = log_errors(a[ok], exact, np.ones(ok.sum(), dtype=bool))
    assert np.all(a[ok] > 0.0)
    assert np.median(e) < MEDIAN_LOG_ERROR and np.percentile(e, 90) < P90_LOG_ERROR
