"""The ASIR filter's importance density (paper 4.1) and its first stage (Fig. 4, steps 1-3).

The importance density is the random-waypoint regime model. A particle whose target is closer than
its speed has "reached" it and picks MTT / CT / W with β1 / λ1 / 1-β1-λ1, otherwise with β2 / λ2 /
1-β2-λ2. CT draws a new target by the world's rule (uniform over the free floor in straight line of
sight, `FreeSpace.draw_targets`) and then moves like MTT: x += s (τ - x)/|τ - x| + ν,
ν ~ N(0, σ_ν² I) with σ_ν the target's `motion_noise`, and s = (1 - φ) s + φ |Δx|. W does nothing.
A step that would leave the free floor (or cross a wall) is not taken: the particle stays and gets a
new target (the world's rule: a walker heading into a wall changes target).

κ: the expectation over the regime and the noise of the next position,
E[x(t) | u(t-1)] = x + s (P_MTT d_τ + P_CT E[d_new]), with d_τ the unit vector to the target. The
mean direction to a freshly drawn target, E[d_new], is taken as 0 (exact at the centre of a
symmetric room; it only matters for particles that reached their target, which then pick CT
w.p. λ1). The first-stage log-weights are log w_ℓ(t-1) + log f(Z, η | κ_ℓ).

The compiled loops are in `occplan.model.motion_kernels`, beside the world's motion.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from occplan.compiled import njit
from occplan.errors import ParameterError
from occplan.model.motion import FreeSpace, MotionParams
from occplan.model.motion_kernels import (
    GeneratorBox,
    predict_positions,
    propagate_boxed,
    propagate_particles,
)
from occplan.tracking.resampling import normalised

__all__ = [
    "TARGET_TRIES",
    "RandomWaypointProposal",
    "first_stage",
    "first_stage_weights",
    "shadow_propagate",
    "shadow_targets",
]

TARGET_TRIES = 2000  # rejection tries for a line-of-sight target (the world's value)


class RandomWaypointProposal:
    """f(u(t) | u(t-1)) of 4.1 over the free floor `space`, with the regime probabilities of
    `motion` and the target's motion noise σ_ν."""

    def __init__(self, motion: MotionParams, space: FreeSpace, sigma_nu: float) -> None:
        self.motion = motion
        self.space = space
        self.sigma_nu = sigma_nu
        self.p_at = np.array([motion.beta1, motion.lambda1, 1.0 - motion.beta1 - motion.lambda1])
        self.p_away = np.array([motion.beta2, motion.lambda2, 1.0 - motion.beta2 - motion.lambda2])
        if np.any(self.p_at < -1e-12) or np.any(self.p_away < -1e-12):
            raise ParameterError("motion", "β + λ must not exceed 1")
        self._sigma_nu = float(sigma_nu)
        self._phi = float(motion.phi)
        self._space = space.kernel_space

    def predicted(self, x: np.ndarray, tau: np.ndarray, s: np.ndarray) -> np.ndarray:
        """κ_ℓ = E[x(t) | u_ℓ(t-1)] (position part; the likelihood depends on x only)."""
        return predict_positions(x, tau, s, self.p_at, self.p_away)

    def propagate(
        self,
        x: np.ndarray,
        tau: np.ndarray,
        s: np.ndarray,
        parents: np.ndarray,
        rng: np.random.Generator | GeneratorBox,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Draw u_ℓ(t) ~ f(u(t) | u_{parent ℓ}(t-1)) for every particle: new x, τ, s and regime.
        `rng`: the Generator, or a `GeneratorBox` of it (the same draws, less call overhead)."""
        kernel = propagate_boxed if isinstance(rng, GeneratorBox) else propagate_particles
        if parents.dtype != np.int64 or not parents.flags.c_contiguous:
            parents = np.ascontiguousarray(parents, dtype=np.int64)
        return kernel(
            x,
            tau,
            s,
            parents,
            self.p_at,
            self.p_away,
            self._sigma_nu,
            self._phi,
            self._space,
            rng,
            TARGET_TRIES,
        )


def first_stage(logw: np.ndarray, ll_kappa: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """First-stage log-weights log w_ℓ(t-1) + log f(Z, η | κ_ℓ) and the κ log-likelihoods the
    second stage divides by. When every first-stage weight is 0, plain SIR for this step (the old
    weights, κ log-likelihoods 0); the flag says so."""
    first = logw + ll_kappa
    if not np.isfinite(np.max(first)):
        return logw, np.zeros_like(ll_kappa), True
    return first, ll_kappa, False


def first_stage_weights(
    logw: np.ndarray, ll_kappa: np.ndarray
) -> tuple[np.ndarray, np.ndarray, bool]:
    """`first_stage` with its log-weights turned into weights (`resampling.normalised`): the
    sum and the shift by the max in one compiled pass (exact, so the same numbers), then numpy's
    exp and sum. Returns (weights, κ log-likelihoods, fell back)."""
    w = np.empty(len(ll_kappa))
    top = _sum_shifted(logw, ll_kappa, w)
    if not np.isfinite(top):
        return normalised(logw), np.zeros_like(ll_kappa), True
    np.exp(w, out=w)
    w /= w.sum()
    return w, ll_kappa, False


@njit(cache=True)
def _sum_shifted(a, b, out):
    """out = (a + b) - max(a + b) when that max is finite; returns the max (NaN if any is NaN)."""
    top = -np.inf
    for k in range(a.shape[0]):
        v = a[k] + b[k]
        out[k] = v
        if v > top:
            top = v
        elif v != v and top == top:
            top = v
    if np.isfinite(top):
        for k in range(a.shape[0]):
            out[k] -= top
    return top


def shadow_targets(
    means: np.ndarray,
    cameras: np.ndarray,
    missing: np.ndarray,
    visible: np.ndarray,
    occluders: np.ndarray,
    half_d: float,
    reach: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The nearest shadow point that would explain a miss, for each of L predicted means m.

    `cameras` (N, 2) positions, `missing` (N,) bool: cameras with no detection, `visible` (L, N):
    camera sees m through static occluders and FOV, `occluders` (K, 2) the priors' means. Camera
    j's shadow behind occluder k is the wedge from c_j of half-angle β = asin(D/2 / |o_k - c_j|)
    beyond o_k. For every camera j that misses, sees m and has m in none of its shadows, the target
    is c_j + max(|m - c_j|, |o_k - c_j| + D/2) (cos φ, sin φ) with φ = θ_k + clip(θ_m - θ_k, ±β/2)
    (half-way into the wedge); the nearest over (j, k). Returns (offsets t - m (L, 2), ok (L,)):
    ok where a target lies within `reach`."""
    pts = np.ascontiguousarray(np.asarray(means, dtype=np.float64).reshape(-1, 2))
    delta = np.zeros((len(pts), 2))
    ok = np.zeros(len(pts), dtype=np.bool_)
    occ = np.ascontiguousarray(np.asarray(occluders, dtype=np.float64).reshape(-1, 2))
    if len(occ):
        _shadow_targets(
            pts,
            np.ascontiguousarray(cameras, dtype=np.float64),
            np.ascontiguousarray(missing, dtype=np.bool_),
            np.ascontiguousarray(visible, dtype=np.bool_),
            occ,
            float(half_d),
            float(reach),
            delta,
            ok,
        )
    return delta, ok


@njit(cache=True)
def _shadow_targets(pts, cams, missing, visible, occ, half_d, reach, delta, ok):
    n_p, n, k_n = pts.shape[0], cams.shape[0], occ.shape[0]
    r_o = np.empty((n, k_n))
    th_o = np.empty((n, k_n))
    beta = np.empty((n, k_n))
    for j in range(n):
        for k in range(k_n):
            dx, dy = occ[k, 0] - cams[j, 0], occ[k, 1] - cams[j, 1]
            r = math.sqrt(dx * dx + dy * dy)
            r_o[j, k] = r
            th_o[j, k] = math.atan2(dy, dx)
            beta[j, k] = math.asin(half_d / r) if r > half_d else -1.0
    two_pi = 2.0 * math.pi
    for l in range(n_p):  # noqa: E741
        best = reach * reach
        bj, bphi, brng = -1, 0.0, 0.0
        for j in range(n):
            if not missing[j] or not visible[l, j]:
                continue
            mx, my = pts[l, 0] - cams[j, 0], pts[l, 1] - cams[j, 1]
            r_m = math.sqrt(mx * mx + my * my)
            th_m = math.atan2(my, mx)
            shadowed = False
            cj, cphi, crng = best, 0.0, 0.0
            found = False
            for k in range(k_n):
                b = beta[j, k]
                if b < 0.0 or r_o[j, k] > r_m + reach:
                    continue
                d = (th_m - th_o[j, k] + math.pi) % two_pi - math.pi
                if abs(d) < b and r_m > r_o[j, k]:
                    shadowed = True
                    break
                c = min(max(d, -0.5 * b), 0.5 * b)
                rng_t = max(r_m, r_o[j, k] + half_d)
                d2 = r_m * r_m + rng_t * rng_t - 2.0 * r_m * rng_t * math.cos(d - c)
                if d2 < cj:
                    cj, cphi, crng, found = d2, th_o[j, k] + c, rng_t, True
            if shadowed or not found:
                continue
            best, bj, bphi, brng = cj, j, cphi, crng
        if bj >= 0:
            delta[l, 0] = cams[bj, 0] + brng * math.cos(bphi) - pts[l, 0]
            delta[l, 1] = cams[bj, 1] + brng * math.sin(bphi) - pts[l, 1]
            ok[l] = True


ShadowFn = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


def shadow_propagate(
    proposal: RandomWaypointProposal,
    x: np.ndarray,
    tau: np.ndarray,
    s: np.ndarray,
    parents: np.ndarray,
    rng: np.random.Generator,
    shadow: ShadowFn,
    share: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The random-waypoint draw with the shadow-aware density for the motion noise (issue 16).

    The regimes are drawn as in `RandomWaypointProposal.propagate`. A moving particle's noise ν
    is drawn from the mixture q(ν) = (1 - a) N(0, σ_ν² I) + a N(δ, σ_ν² I), a = `share`, where
    δ = t - m is the offset from its noiseless next position m = x + s (τ - x)/|τ - x| to the
    nearest shadow point t that explains a miss (`shadow(m)` -> (δ, ok); particles without one
    keep N(0, σ_ν² I)). The outcome (moved, or blocked by a wall: stays, new target) is the
    model's function of ν, so the importance weight is p(ν)/q(ν), returned as log-corrections
    (L,) to add to the second-stage log-weights: -log(1 - a + a exp((2 ν·δ - |δ|²) / (2 σ_ν²))).
    Returns x, τ, s, regime, log-correction."""
    xn, tn, sn, reg = proposal.propagate(x, tau, s, parents, rng)
    corr = np.zeros(len(parents))
    sig = float(proposal.sigma_nu)
    if share <= 0.0 or sig <= 0.0:
        return xn, tn, sn, reg, corr
    px, pt, ps = x[parents], tau[parents], s[parents]
    ct = np.nonzero(reg == 1)[0]
    if len(ct):  # CT: the new target is drawn here, so that m is known before the noise
        pt = pt.copy()
        pt[ct] = proposal.space.draw_targets(px[ct], rng, TARGET_TRIES)
    d = pt - px
    dist = np.hypot(d[:, 0], d[:, 1])
    step = np.where(dist > 0.0, ps / np.where(dist > 0.0, dist, 1.0), 0.0)
    m = px + step[:, None] * d
    delta, ok = shadow(m)
    ok &= reg != 2
    redo = np.nonzero(ok | (reg == 1))[0]
    if not len(redo):
        return xn, tn, sn, reg, corr
    dl = np.where(ok[redo, None], delta[redo], 0.0)
    pick = rng.random(len(redo)) < share
    nu = sig * rng.standard_normal((len(redo), 2)) + np.where(pick[:, None], dl, 0.0)
    new = m[redo] + nu
    free = proposal.space.segment_is_free(px[redo], new)
    xs, ts, ss = new.copy(), pt[redo].copy(), ps[redo].copy()
    moved = np.linalg.norm(new - px[redo], axis=1)
    ss[free] = (1.0 - proposal.motion.phi) * ss[free] + proposal.motion.phi * moved[free]
    if (~free).any():
        blocked = np.nonzero(~free)[0]
        xs[blocked] = px[redo][blocked]
        ts[blocked] = proposal.space.draw_targets(xs[blocked], rng, TARGET_TRIES)
    xn, tn, sn = xn.copy(), tn.copy(), sn.copy()
    xn[redo], tn[redo], sn[redo] = xs, ts, ss
    a = np.einsum("ij,ij->i", nu, dl)
    b = np.einsum("ij,ij->i", dl, dl)
    expo = (2.0 * a - b) / (2.0 * sig * sig)
    corr[redo] = np.where(ok[redo], -np.logaddexp(np.log1p(-share), np.log(share) + expo), 0.0)
    return xn, tn, sn, reg, corr
