"""Occluder priors (paper 4.4 and section 5): a Gaussian (μ_m(t), Σ_m(t)) per moving occluder and step.

`OccluderPriors` is what every prior mode produces (`occplan.priors.produce.make_priors` picks the
producer by the mode of its `occplan.prior_spec.PriorSpec`). This module holds the type, the two
extremes of section 5 and the accuracy measures:

- `perfect_priors` (RMSE_occ = 0): the true positions, zero covariance; the tracker treats the
  people as static discs (`occplan.tracking.likelihood.KnownPositions`: the means are the one data
  form of this mode, the zero covariances are only there to keep every mode's arrays alike).
- `no_priors` (RMSE_occ = RMSE_max): no information; the tracker uses the static occluders and the
  FOV only. The means are the free-floor centroid (the paper's "room centre"), the covariance that
  of the people's positions about it.

RMSE is the root mean square of the 2-D Euclidean error, sqrt(mean |x̂ - x|²) (docs/reproduction.md
compares with the paper's per-axis-looking numbers).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from occplan.model.room import Room
from occplan.model.world import WorldTrace
from occplan.prior_spec import PriorMode, PriorSpec

__all__ = ["OccluderPriors", "no_priors", "perfect_priors", "rmse", "rmse_max"]


@dataclass(frozen=True, eq=False)
class OccluderPriors:
    """Priors of mode `spec` for K occluders over T steps.

    means (T, K, 2), covs (T, K, 2, 2), valid (T, K) bool (the visual hull may have fewer priors at
    a step than K; the other modes have K = M, all valid). rmse_occ and rmse_max as in section 5."""

    spec: PriorSpec
    means: np.ndarray
    covs: np.ndarray
    valid: np.ndarray
    rmse_occ: float
    rmse_max: float

    @property
    def steps(self) -> int:
        return int(self.means.shape[0])

    @property
    def n_priors(self) -> int:
        return int(self.means.shape[1])

    def at(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        """The valid (means, covs) of step t: (K_t, 2) and (K_t, 2, 2)."""
        v = self.valid[t]
        return self.means[t][v], self.covs[t][v]


def rmse_max(trace: WorldTrace, room: Room) -> float:
    """RMSE of putting every occluder at the free-floor centroid (section 5's RMSE_max), 2-D."""
    occ = trace.occluder_positions
    if occ.size == 0:
        return 0.0
    return float(np.sqrt(np.mean(np.sum((occ - room.free_centroid) ** 2, axis=-1))))


def rmse(estimate: np.ndarray, truth: np.ndarray) -> float:
    """2-D RMS error of estimated occluder positions (T, M, 2) against the truth (RMSE_occ)."""
    if truth.size == 0:
        return 0.0
    return float(np.sqrt(np.mean(np.sum((estimate - truth) ** 2, axis=-1))))


def perfect_priors(trace: WorldTrace, room: Room) -> OccluderPriors:
    """Prior mode `perfect`: the true positions (RMSE_occ = 0)."""
    T, M = trace.occluder_positions.shape[:2]
    return OccluderPriors(
        spec=PriorSpec(PriorMode.PERFECT),
        means=trace.occluder_positions,
        covs=np.zeros((T, M, 2, 2)),
        valid=np.ones((T, M), dtype=bool),
        rmse_occ=0.0,
        rmse_max=rmse_max(trace, room),
    )


def no_priors(trace: WorldTrace, room: Room) -> OccluderPriors:
    """Prior mode `none`: every person at the free-floor centroid (RMSE_occ = RMSE_max)."""
    occ = trace.occluder_positions
    T, M = occ.shape[:2]
    c = room.free_centroid
    r = (occ - c).reshape(-1, 2)
    cov = r.T @ r / max(len(r), 1)
    rm = rmse_max(trace, room)
    return OccluderPriors(
        spec=PriorSpec(PriorMode.NONE),
        means=np.broadcast_to(c, (T, M, 2)),
        covs=np.broadcast_to(cov, (T, M, 2, 2)),
        valid=np.ones((T, M), dtype=bool),
        rmse_occ=rm,
        rmse_max=rm,
    )
