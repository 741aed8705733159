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

import numpy as np

from occplan.errors import ParameterError
from occplan.model.motion import FreeSpace, MotionParams
from occplan.model.motion_kernels import predict_positions, propagate_particles

__all__ = ["TARGET_TRIES", "RandomWaypointProposal", "first_stage"]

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

    def predicted(self, x: np.ndarray, tau: np.ndarray, s: np.ndarray) -> np.ndarray:
        """κ_ℓ = E[x(t) | u_ℓ(t-1)] (position part; the likelihood depends on x only)."""
        return predict_positions(x, tau, s, self.p_at, self.p_away)

    def propagate(
        self,
        x: np.ndarray,
        tau: np.ndarray,
        s: np.ndarray,
        parents: np.ndarray,
        rng: np.random.Generator,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Draw u_ℓ(t) ~ f(u(t) | u_{parent ℓ}(t-1)) for every particle: new x, τ, s and regime."""
        return propagate_particles(
            x,
            tau,
            s,
            np.ascontiguousarray(parents, dtype=np.int64),
            self.p_at,
            self.p_away,
            float(self.sigma_nu),
            float(self.motion.phi),
            self.space.kernel_space,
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
