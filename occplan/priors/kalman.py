"""The Kalman filter of prior mode `sigma-v=S` (paper section 5): occluder priors from sensors.

Virtual measurements y_m(t) = x_m(t) + v(t), v ~ N(0, S² I), of every person are filtered by a
constant-velocity Kalman filter per occluder and axis; the priors are its estimates (μ_m(t),
Σ_m(t)) and RMSE_occ is the KF's RMSE over all steps and occluders.

The KF's motion model (docs/world.md, "Occluder priors"): constant velocity per axis, with
process noise matched to the world's random waypoints: the per-step motion noise σ_ν on the position
(the walker re-aims at its target every step, so the jitter is not carried in the velocity) plus a
velocity random walk of variance s³/L̄ per axis and step, the mean squared velocity jump at a turn
(s² per axis for a new direction uniform on the circle) times the turn rate s/L̄, where L̄ is the mean
leg length between waypoints in this room (`mean_leg_length` of the people's free floor).
"""

from __future__ import annotations

import numpy as np

from occplan.compiled import numba
from occplan.errors import ParameterError
from occplan.model.motion import FreeSpace
from occplan.model.room import Crowd, Room
from occplan.model.world import WorldTrace
from occplan.prior_spec import PriorMode, PriorSpec
from occplan.priors.occluder_priors import OccluderPriors, rmse, rmse_max

__all__ = ["kalman_track", "matched_process_noise", "mean_leg_length", "sensor_priors"]


def mean_leg_length(space: FreeSpace, samples: int = 4000) -> float:
    """Mean distance from a free point to a new waypoint (line-of-sight rule) in `space`, by Monte
    Carlo with a fixed internal seed (a property of the room, not a random outcome)."""
    g = np.random.Generator(np.random.PCG64(20070425))
    origins = space.sample(samples, g)
    targets = space.draw_targets(origins, g)
    return float(np.mean(np.linalg.norm(targets - origins, axis=1)))


def matched_process_noise(crowd: Crowd, space: FreeSpace) -> tuple[float, float]:
    """(q_pos, q_vel) of the CV model matched to the world's random waypoints (per axis and step):
    q_pos = σ_ν² (motion noise), q_vel = s³ / L̄ (velocity jump s² per axis at a turn, s / L̄ turns
    per step, L̄ the mean leg length in the people's free floor `space`)."""
    s = crowd.speed
    leg = max(mean_leg_length(space), s, 1e-9)
    return crowd.motion_noise**2, s**3 / leg


@numba.njit(cache=True)
def _cv_kalman(y, q_pos, q_vel, r, v0):
    """Constant-velocity KF, identical per axis and per occluder: the covariance and gain are shared,
    so one 2x2 recursion serves every (occluder, axis). y (T, M, 2) -> means (T, M, 2), P_pos (T,)."""
    T, M = y.shape[0], y.shape[1]
    means = np.empty((T, M, 2))
    ppos = np.empty(T)
    p = np.empty(M * 2)
    v = np.zeros(M * 2)
    for m in range(M):
        for a in range(2):
            p[2 * m + a] = y[0, m, a]
            means[0, m, a] = y[0, m, a]
    P00, P01, P11 = r, 0.0, v0
    ppos[0] = P00
    for t in range(1, T):
        # predict: F = [[1, 1], [0, 1]], Q = [[q_pos + q_vel/3, q_vel/2], [q_vel/2, q_vel]]
        A00 = P00 + 2.0 * P01 + P11 + q_pos + q_vel / 3.0
        A01 = P01 + P11 + q_vel / 2.0
        A11 = P11 + q_vel
        S = A00 + r
        k0, k1 = A00 / S, A01 / S
        P00 = (1.0 - k0) * A00
        P01 = (1.0 - k0) * A01
        P11 = A11 - k1 * A01
        ppos[t] = P00
        for m in range(M):
            for a in range(2):
                j = 2 * m + a
                pp = p[j] + v[j]
                innov = y[t, m, a] - pp
                p[j] = pp + k0 * innov
                v[j] = v[j] + k1 * innov
                means[t, m, a] = p[j]
    return means, ppos


def kalman_track(
    truth: np.ndarray,
    sigma_v: float,
    rng: np.random.Generator,
    *,
    q_pos: float,
    q_vel: float,
    v0: float = 0.5,
) -> tuple[np.ndarray, np.ndarray]:
    """Constant-velocity KF estimates of (T, M, 2) true positions from y = x + v, v ~ N(0, σ_v² I).

    Process noise per axis and step: Q = [[q_pos + q_vel/3, q_vel/2], [q_vel/2, q_vel]] (white noise
    on the position plus a velocity random walk); start at y(0) with velocity 0 ± sqrt(v0).
    Returns means (T, M, 2) and the position covariance (T, 2, 2), shared by every occluder."""
    T, M = truth.shape[:2]
    y = truth + sigma_v * rng.standard_normal((T, M, 2))
    if T == 0 or M == 0:
        return y.copy(), np.zeros((T, 2, 2))
    means, ppos = _cv_kalman(np.ascontiguousarray(y), q_pos, q_vel, sigma_v**2, v0)
    cov = ppos[:, None, None] * np.eye(2)
    return means, cov


def sensor_priors(
    trace: WorldTrace,
    spec: PriorSpec,
    room: Room,
    rng: np.random.Generator,
    people_space: FreeSpace | None = None,
) -> OccluderPriors:
    """Prior mode `sigma-v=S`: KF estimates of every person from y = x + v, v ~ N(0, S² I) (rng:
    the "priors" stream). `people_space`: the free floor at clearance D/2 (built when not given)."""
    if spec.mode is not PriorMode.SIGMA_V:
        raise ParameterError("prior", f"sensor priors need sigma-v=S, not {spec}")
    occ = trace.occluder_positions
    T, M = occ.shape[:2]
    if M:
        space = FreeSpace(room, trace.diameter / 2.0) if people_space is None else people_space
        q_pos, q_vel = matched_process_noise(room.crowd, space)
    else:
        q_pos, q_vel = 1.0, 1.0
    means, cov = kalman_track(
        occ, float(spec.sigma_v), rng, q_pos=q_pos, q_vel=q_vel, v0=room.crowd.speed**2 / 2.0
    )
    return OccluderPriors(
        spec=spec,
        means=means,
        covs=np.broadcast_to(cov[:, None], (T, M, 2, 2)),
        valid=np.ones((T, M), dtype=bool),
        rmse_occ=rmse(means, occ),
        rmse_max=rmse_max(trace, room),
    )
