"""Plain NumPy reference of the tracker's likelihood, written straight from the paper (oracle).

Independent of occplan.tracking.kernels and .erf: eq. 4 in the paper's own eigen-decomposition
form (σ_m², α, θ_ms, v1, v1', v2, φ), eq. 5 as a product over occluders, eq. 6 as the explicit
inclusion-exclusion sum over every subset T of the cameras that do not see the object (masked by
the partitioning of 4.3), the measurement density from occplan.model.camera (eqs. 1-2).
Broadcasting over (L, N, K); exponential in the number of unseen cameras, as the paper's recursion
is. Slow by design.

Mounting heights (issue 13): `span` = (t_lo, t_hi) per camera, the part c + t (x - c) of each sight
line the people can block; A_s(x) is the rectangle over that part (None: all of it, the 2-D model).

`erf` is either scipy.special.erf (compare with the kernels' exact mode) or `erf_fast_np`, the same
polynomial as occplan.tracking.erf.erf_fast written in NumPy (compare with the fast mode): with a consistent erf
the two implementations must agree to 1e-9 relative.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy.special import erf as scipy_erf

from occplan.model.camera import Cameras, measurement_std, project
from occplan.tracking.likelihood import SIGMA_FLOOR

_A = (0.0705230784, 0.0422820123, 0.0092705272, 0.0001520143, 0.0002765672, 0.0000430638)


def erf_fast_np(x: np.ndarray) -> np.ndarray:
    """Abramowitz & Stegun 7.1.28 with |x| clipped at 4 (as occplan.tracking.erf.erf_fast)."""
    ax = np.minimum(np.abs(x), 4.0)
    p = 1.0 + ax * (_A[0] + ax * (_A[1] + ax * (_A[2] + ax * (_A[3] + ax * (_A[4] + ax * _A[5])))))
    return np.where(x >= 0, 1.0, -1.0) * (1.0 - 1.0 / p**16)


def _span(cameras: Cameras, span):
    n = len(cameras)
    if span is None:
        return np.zeros(n), np.ones(n)
    return np.asarray(span[0], float).reshape(n), np.asarray(span[1], float).reshape(n)


def q_paper(points, cameras: Cameras, means, covs, diameter, erf=scipy_erf, span=None):
    """q_s^m(x), eq. 4, in the paper's notation: (L, N, K). With `span`, the along integral runs
    over [t_lo |x|, t_hi |x|] instead of [0, |x|] (0 where t_lo >= t_hi)."""
    x = np.asarray(points, float).reshape(-1, 2)
    mu = np.asarray(means, float).reshape(-1, 2)
    cv = np.asarray(covs, float).reshape(-1, 2, 2)
    lam, vec = np.linalg.eigh(0.5 * (cv + np.swapaxes(cv, 1, 2)))
    lam = np.maximum(lam, (SIGMA_FLOOR * diameter) ** 2)
    sigma2 = lam[:, 1]  # σ_m²; the other eigenvalue is σ_m²/α
    alpha = lam[:, 1] / lam[:, 0]
    major, minor = vec[:, :, 1], vec[:, :, 0]
    c = cameras.positions
    xr = x[:, None, :] - c[None, :, :]  # (L, N, 2): camera s at the origin
    mr = mu[None, :, :] - c[:, None, :]  # (N, K, 2)
    # coordinates in occluder m's eigenframe (x axis = major axis)
    X = np.einsum("lnd,kd->lnk", xr, major)
    Y = np.einsum("lnd,kd->lnk", xr, minor)
    mux = np.einsum("nkd,kd->nk", mr, major)[None]
    muy = np.einsum("nkd,kd->nk", mr, minor)[None]
    norm_x = np.hypot(X, Y)
    theta = np.arctan2(Y, X)  # θ_ms
    ct, st = np.cos(theta), np.sin(theta)
    v1_norm = np.sqrt(ct**2 + alpha * st**2)  # v1 = [cos θ, sqrt(α) sin θ]
    v1p_norm = np.sqrt(2.0 * sigma2) * v1_norm  # v1' = sqrt(2) σ_m v1
    mu_v2 = mux * ct + alpha * muy * st  # μ_mᵀ v2, v2 = [cos θ, α sin θ]
    phi = muy * ct - mux * st
    h = diameter / 2.0
    g = np.sqrt(alpha) / v1p_norm
    across = erf(g * (h - phi)) + erf(g * (h + phi))
    t_lo, t_hi = _span(cameras, span)
    r_lo, r_hi = t_lo[None, :, None] * norm_x, t_hi[None, :, None] * norm_x
    along = erf((r_hi * v1_norm**2 - mu_v2) / v1p_norm) + erf(
        (mu_v2 - r_lo * v1_norm**2) / v1p_norm
    )
    along = np.where(r_lo < r_hi, along, 0.0)
    return 0.25 * across * along


def all_clear_paper(q: np.ndarray, subset, return_sensitivity=False):
    """p_S^mv(x), eq. 5, clamped at 0: (L,).

    With return_sensitivity, also Σ_m (Σ_{s∈S} q_s^m) Π_{m'≠m} f_{m'} (f the clamped factors): the
    product's absolute round-off is ~1e-16 of this, since each factor 1 - Σ q is computed with an
    absolute error ~1e-16 Σ q (large relative to the factor when it is near 0)."""
    sel = list(subset)
    if not sel:
        one = np.ones(q.shape[0])
        return (one, np.zeros(q.shape[0])) if return_sensitivity else one
    sums = q[:, sel, :].sum(axis=1)
    f = np.clip(1.0 - sums, 0.0, None)
    p = np.prod(f, axis=1)
    if not return_sensitivity:
        return p
    k = f.shape[1]
    others = np.empty_like(f)
    for m in range(k):  # leave-one-out products
        others[:, m] = np.prod(np.delete(f, m, axis=1), axis=1)
    return p, np.sum(sums * others, axis=1)


def pattern_gaussian(q, visible, seen, p_detect, return_scale=False):
    """p(η | x) by explicit inclusion-exclusion over subsets T of the unseen cameras (eq. 6 with
    detection probabilities), restricted to cameras whose visibility region contains x (4.3).

    With return_scale, also the round-off scale: the sum of the terms' absolute values and of their
    sensitivities to the factors' round-off (all_clear_paper). The sum cancels, so its round-off in
    any implementation is ~1e-16 of this scale, not of p."""
    seen = np.asarray(seen, bool)
    O = list(np.nonzero(seen)[0])  # noqa: E741  (the paper-like name of the seen set)
    Z = list(np.nonzero(~seen)[0])
    total = np.zeros(q.shape[0])
    scale = np.zeros(q.shape[0])
    for size in range(len(Z) + 1):
        for T in itertools.combinations(Z, size):
            mask = np.all(visible[:, list(T)], axis=1) if T else np.ones(q.shape[0], bool)
            coef = (-1.0) ** size * np.prod([p_detect[j] for j in T])
            pt, sens = all_clear_paper(q, O + list(T), return_sensitivity=True)
            term = np.where(mask, coef * pt, 0.0)
            total += term
            scale += np.where(mask, abs(coef) * (pt + sens), 0.0)
    consistent = np.all(visible[:, O], axis=1) if O else np.ones(q.shape[0], bool)
    pdo = np.prod([p_detect[i] for i in O])
    p = np.where(consistent, pdo * np.clip(total, 0.0, None), 0.0)
    if return_scale:
        return p, np.where(consistent, pdo * scale, 0.0)
    return p


def segment_distance(p, a, b) -> np.ndarray:
    """Distance from points p (..., 2) to segments a-b (..., 2), broadcasting."""
    v = b - a
    w = p - a
    vv = np.sum(v * v, axis=-1)
    t = np.clip(np.sum(w * v, axis=-1) / np.where(vv > 0, vv, 1.0), 0.0, 1.0)
    d = w - t[..., None] * v
    return np.sqrt(np.sum(d * d, axis=-1))


def pattern_perfect(
    points, cameras, occ, diameter, visible, seen, p_detect, span=None
) -> np.ndarray:
    """Moving occluders at known positions treated as static: (L,). With `span`, a person blocks
    only the part [t_lo, t_hi] of the sight line (none when t_lo >= t_hi)."""
    x = np.asarray(points, float).reshape(-1, 2)
    occ = np.asarray(occ, float).reshape(-1, 2)
    c = cameras.positions
    t_lo, t_hi = _span(cameras, span)
    a = c[None, :, :] + t_lo[None, :, None] * (x[:, None, :] - c[None, :, :])  # (L, N, 2)
    b = c[None, :, :] + t_hi[None, :, None] * (x[:, None, :] - c[None, :, :])
    d = segment_distance(occ[None, None, :, :], a[:, :, None, :], b[:, :, None, :])
    block = np.any(d < diameter / 2.0, axis=2) & (t_lo < t_hi)[None, :]
    clear = visible & ~block  # (L, N)
    seen = np.asarray(seen, bool)
    pd = np.asarray(p_detect, float)
    p_seen = np.where(clear, pd, 0.0)
    p_miss = np.where(clear, 1.0 - pd, 1.0)
    return np.prod(np.where(seen, p_seen, p_miss), axis=1)


def pattern_none(visible, seen, p_detect) -> np.ndarray:
    seen = np.asarray(seen, bool)
    ok = np.all(visible[:, seen], axis=1)
    return np.where(ok, np.prod(np.asarray(p_detect)[seen]), 0.0)


def measurement_loglik(points, z, cameras) -> np.ndarray:
    """Σ_{i seen} log N(z_i; f h/d, σ_v²) with occplan.model.camera's eq. 1 and eq. 2."""
    z = np.asarray(z, float)
    seen = np.isfinite(z)
    mean = project(cameras, points)
    std = measurement_std(cameras, points)
    with np.errstate(invalid="ignore"):
        ll = -0.5 * ((z - mean) / std) ** 2 - np.log(std) - 0.5 * np.log(2 * np.pi)
    ll = np.where(seen[None, :], ll, 0.0)
    return np.sum(np.where(np.isnan(ll), -np.inf, ll), axis=1)


def log_likelihood(
    points,
    z,
    cameras,
    kind,
    means,
    covs,
    diameter,
    visible,
    erf=scipy_erf,
    return_scale=False,
    span=None,
):
    """log f(Z, η | x) = log p(η | x) + log f(Z | η, x), (L,); with return_scale also the log of
    the round-off scale (see pattern_gaussian; equal to the likelihood for the extremes)."""
    z = np.asarray(z, float)
    seen = np.isfinite(z)
    pd = cameras.p_detect
    if kind == "none":
        p = pattern_none(visible, seen, pd)
    elif kind == "perfect":
        p = pattern_perfect(points, cameras, means, diameter, visible, seen, pd, span)
    else:
        q = q_paper(points, cameras, means, covs, diameter, erf, span)
        p, scale = pattern_gaussian(q, visible, seen, pd, return_scale=True)
    if kind != "gaussian":
        scale = p
    with np.errstate(divide="ignore"):
        logp = np.log(p)
        log_scale = np.log(scale)
    meas = measurement_loglik(points, z, cameras) if seen.any() else 0.0
    ll = np.where(p > 0, logp + meas, -np.inf)
    if return_scale:
        return ll, np.where(scale > 0, log_scale + meas, -np.inf)
    return ll
