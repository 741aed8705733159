"""Perfect priors with soft edges (issue 16): the people's known positions, with the edge of each
one's occlusion region blurred by a small length σ_e (`TrackerSettings.perfect_softness`).

The paper's perfect priors (section 5, `likelihood.KnownPositions`) make p(η | x) a 0/1
consistency: a camera that sees the object rules out every particle in any person's shadow, and a
camera that misses it rules out every particle outside all shadows. A cloud that misses a thin
shadow (or lies wholly inside one when the object steps out) then has no consistent particle and
is re-seeded. Here perfect priors are the limit of noisy ones: occluder m blocks camera i's view of
x with probability

    q_im(x) = Φ((D/2 - r_im(x)) / σ_e),

r_im(x) the distance of m's known centre from the part of the segment camera-x people can block
(the world's rule, the exact region: the capsule), so that

    p(η | x) = Π_{i∈O} p_i Π_m (1 - q_im)  ·  Π_{j∉O, j sees x} (1 - p_j Π_m (1 - q_jm)),

the cameras independent given x. As σ_e → 0 this is `KnownPositions` (the paper's model) exactly
away from the edges (tests/test_perfect_priors.py). log Φ is taken from erfc, with its asymptotic
series beyond erfc's range, so a particle deep inside a shadow keeps a finite log-likelihood that
falls with its depth (the filter prefers the particles nearest the edge instead of re-seeding).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from occplan.compiled import njit
from occplan.tracking.columns import CX, CY, PDET, THI, TLO
from occplan.tracking.kernels import _point_segment_distance, log_detect_seen
from occplan.tracking.likelihood import KnownPositions

__all__ = ["SoftKnownPositions", "log_pattern_soft_perfect", "log_phi", "soften"]

_SQRT1_2 = 1.0 / math.sqrt(2.0)
_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)
_CLEAR = 40.0  # 1 - Φ(u) < 1e-320 beyond: log Φ = 0 in double precision
_ERFC_RANGE = -37.0  # below, 0.5 erfc(-u/√2) underflows: the asymptotic series


@njit(cache=True)
def log_phi(u):
    """log Φ(u), the standard normal CDF, accurate to double precision for every finite u."""
    if u > 0.0:
        return math.log1p(-0.5 * math.erfc(u * _SQRT1_2))
    if u > _ERFC_RANGE:
        return math.log(0.5 * math.erfc(-u * _SQRT1_2))
    v = 1.0 / (u * u)
    return -0.5 * u * u - math.log(-u) - _HALF_LOG_2PI + math.log1p(-v + 3.0 * v * v)


@njit(cache=True)
def log_pattern_soft_perfect(points, visible, seen, cams, occ, half_d, softness, out):
    """(L,) log p(η | x) of the module docstring for known occluder centres `occ` (K, 2)."""
    n_p = points.shape[0]
    n = cams.shape[0]
    k = occ.shape[0]
    log_pdet_o = log_detect_seen(seen, cams)
    for l in range(n_p):  # noqa: E741
        x = points[l, 0]
        y = points[l, 1]
        logp = log_pdet_o
        for i in range(n):
            if not visible[l, i]:
                if seen[i]:
                    logp = -np.inf
                    break
                continue
            cx, cy, lo, hi = cams[i, CX], cams[i, CY], cams[i, TLO], cams[i, THI]
            log_clear = 0.0  # log Π_m (1 - q_im)
            for m in range(k if lo < hi else 0):
                r = _point_segment_distance(occ[m, 0], occ[m, 1], cx, cy, x, y, lo, hi)
                u = (r - half_d) / softness
                if u < _CLEAR:
                    log_clear += log_phi(u)
            if seen[i]:
                logp += log_clear
            else:
                pdet = cams[i, PDET]
                miss = -math.expm1(log_clear) if pdet >= 1.0 else 1.0 - pdet * math.exp(log_clear)
                if miss <= 0.0:
                    logp = -np.inf
                    break
                logp += math.log(miss)
        out[l] = logp


@dataclass(frozen=True, eq=False)
class SoftKnownPositions(KnownPositions):
    """Prior mode `perfect` with soft edges σ_e = `softness` (> 0): see the module docstring."""

    softness: float = 0.0

    def log_pattern(self, points, visible, seen, cams) -> np.ndarray:
        out = np.empty(len(points))
        log_pattern_soft_perfect(
            points, visible, seen, cams, self.positions, 0.5 * self.diameter, self.softness, out
        )
        return out


def soften(occlusion: KnownPositions, softness: float) -> SoftKnownPositions:
    """One step's perfect priors with soft edges of width `softness` (> 0)."""
    return SoftKnownPositions(occlusion.positions, occlusion.diameter, float(softness))
