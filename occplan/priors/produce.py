"""Occluder priors (paper 4.4 and section 5): a Gaussian (μ_m(t), Σ_m(t)) per moving occluder and step.

Modes (spelled as `--prior` takes them, parsed by `parse_prior`):

- ``perfect`` (RMSE_occ = 0): the true positions, zero covariance; the tracker treats the people as
  static occluders.
- ``none`` (RMSE_occ = RMSE_max): no information; the tracker uses the static occluders and the FOV
  only. The means are the free-floor centroid (the paper's "room centre"), the covariance that of
  the people's positions about it.
- ``sigma-v=S``: a Kalman filter per occluder on virtual measurements y_m(t) = x_m(t) + v(t),
  v ~ N(0, S² I) (section 5). RMSE_occ is the KF's RMSE over all steps and occluders.
- ``visual-hull``: reserved for the visual-hull producer (issue 7), which registers itself with
  `register_prior_mode`; the number of priors K may then differ from M (see `OccluderPriors.valid`).

RMSE is the root mean square of the 2-D Euclidean error, sqrt(mean |x̂ - x|²) (docs/reproduction.md
compares with the paper's per-axis-looking numbers).

The KF's motion model (docs/world.md, "Occluder priors"): constant velocity per axis, with
process noise matched to the world's random waypoints: the per-step motion noise σ_ν on the position
(the walker re-aims at its target every step, so the jitter is not carried in the velocity) plus a
velocity random walk of variance s³/L̄ per axis and step, the mean squared velocity jump at a turn
(s² per axis for a new direction uniform on the circle) times the turn rate s/L̄, where L̄ is the mean
leg length between waypoints in this room.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np

from occplan.errors import InputError
from occplan.model.motion import free_space
from occplan.model.room import Room
from occplan.model.world import WorldTrace

__all__ = [
    "PRIOR_PRODUCERS",
    "OccluderPriors",
    "PriorSpec",
    "kalman_track",
    "make_priors",
    "matched_process_noise",
    "mean_leg_length",
    "parse_prior",
    "register_prior_mode",
    "rmse_max",
]

MODES = ("none", "perfect", "sigma-v", "visual-hull")


@dataclass(frozen=True)
class PriorSpec:
    """A prior mode and its parameter; `str(spec)` is the `--prior` spelling."""

    mode: str
    sigma_v: float | None = None

    def __str__(self) -> str:
        if self.mode == "sigma-v":
            return f"sigma-v={self.sigma_v:g}"
        return self.mode


def parse_prior(text: str) -> PriorSpec:
    """Parse "none", "perfect", "sigma-v=S" (S > 0) or "visual-hull"; InputError otherwise."""
    t = str(text).strip().lower()
    if t in ("none", "perfect", "visual-hull"):
        return PriorSpec(t)
    if t.startswith(("sigma-v=", "sigma_v=")):
        raw = t.split("=", 1)[1]
        try:
            s = float(raw)
        except ValueError:
            raise InputError(f"--prior: sigma-v needs a number, got {raw!r}") from None
        if not math.isfinite(s) or s <= 0:
            raise InputError(
                f"--prior: sigma-v must be positive and finite, got {raw!r} "
                "(use 'perfect' for 0 and 'none' for no information)"
            )
        return PriorSpec("sigma-v", s)
    raise InputError(
        f"--prior: unknown prior {text!r}; use none, perfect, sigma-v=S (e.g. sigma-v=8) or visual-hull"
    )


@dataclass(frozen=True, eq=False)
class OccluderPriors:
    """Priors for K occluders over T steps.

    kind: 'none', 'perfect' (handled specially by the tracker), 'gaussian', or a plug-in's kind.
    means (T, K, 2), covs (T, K, 2, 2), valid (T, K) bool (a plug-in may have fewer priors at a step
    than K; Gaussian modes have K = M, all valid). rmse_occ and rmse_max as in section 5."""

    kind: str
    means: np.ndarray
    covs: np.ndarray
    valid: np.ndarray
    rmse_occ: float
    rmse_max: float
    spec: str = ""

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


Producer = Callable[[WorldTrace, PriorSpec, Room, np.random.Generator], OccluderPriors]
PRIOR_PRODUCERS: dict[str, Producer] = {}
# Modes whose producer lives in a module that registers itself when imported.
_PLUGIN_MODULES = {"visual-hull": "occplan.priors.visual_hull"}


def register_prior_mode(mode: str) -> Callable[[Producer], Producer]:
    """Decorator: make `producer(trace, spec, room, rng) -> OccluderPriors` the producer of `mode`."""

    def deco(producer: Producer) -> Producer:
        PRIOR_PRODUCERS[mode] = producer
        return producer

    return deco


def make_priors(
    trace: WorldTrace, spec: PriorSpec | str, room: Room, rng: np.random.Generator
) -> OccluderPriors:
    """Priors for the people of `trace` by the mode of `spec` (rng: the "priors" stream)."""
    if isinstance(spec, str):
        spec = parse_prior(spec)
    if spec.mode not in PRIOR_PRODUCERS and spec.mode in _PLUGIN_MODULES:
        import importlib

        try:
            importlib.import_module(_PLUGIN_MODULES[spec.mode])
        except ModuleNotFoundError:
            pass
    producer = PRIOR_PRODUCERS.get(spec.mode)
    if producer is None:
        raise InputError(f"--prior: mode {str(spec)!r} is not available in this installation")
    return producer(trace, spec, room, rng)


def rmse_max(trace: WorldTrace, room: Room) -> float:
    """RMSE of putting every occluder at the free-floor centroid (section 5's RMSE_max), 2-D."""
    occ = trace.occluder_positions
    if occ.size == 0:
        return 0.0
    return float(np.sqrt(np.mean(np.sum((occ - room.free_centroid) ** 2, axis=-1))))


def _rmse(estimate: np.ndarray, truth: np.ndarray) -> float:
    if truth.size == 0:
        return 0.0
    return float(np.sqrt(np.mean(np.sum((estimate - truth) ** 2, axis=-1))))


@register_prior_mode("perfect")
def _perfect(trace: WorldTrace, spec: PriorSpec, room: Room, rng: np.random.Generator):
    T, M = trace.occluder_positions.shape[:2]
    return OccluderPriors(
        kind="perfect",
        means=trace.occluder_positions,
        covs=np.zeros((T, M, 2, 2)),
        valid=np.ones((T, M), dtype=bool),
        rmse_occ=0.0,
        rmse_max=rmse_max(trace, room),
        spec=str(spec),
    )


@register_prior_mode("none")
def _none(trace: WorldTrace, spec: PriorSpec, room: Room, rng: np.random.Generator):
    occ = trace.occluder_positions
    T, M = occ.shape[:2]
    c = room.free_centroid
    r = (occ - c).reshape(-1, 2)
    cov = r.T @ r / max(len(r), 1)
    rm = rmse_max(trace, room)
    return OccluderPriors(
        kind="none",
        means=np.broadcast_to(c, (T, M, 2)),
        covs=np.broadcast_to(cov, (T, M, 2, 2)),
        valid=np.ones((T, M), dtype=bool),
        rmse_occ=rm,
        rmse_max=rm,
        spec=str(spec),
    )


def mean_leg_length(room: Room, clearance: float, samples: int = 4000) -> float:
    """Mean distance from a free point to a new waypoint (line-of-sight rule), by Monte Carlo with a
    fixed internal seed (a property of the room, not a random outcome)."""
    space = free_space(room, clearance)
    g = np.random.Generator(np.random.PCG64(20070425))
    origins = space.sample(samples, g)
    targets = space.draw_targets(origins, g)
    return float(np.mean(np.linalg.norm(targets - origins, axis=1)))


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


def matched_process_noise(room: Room, clearance: float) -> tuple[float, float]:
    """(q_pos, q_vel) of the CV model matched to the world's random waypoints (per axis and step):
    q_pos = σ_ν² (motion noise), q_vel = s³ / L̄ (velocity jump s² per axis at a turn, s / L̄ turns
    per step, L̄ the room's mean leg length)."""
    crowd = room.crowd
    s = crowd.speed
    leg = max(mean_leg_length(room, clearance), s, 1e-9)
    return crowd.motion_noise**2, s**3 / leg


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


@register_prior_mode("sigma-v")
def _sigma_v(trace: WorldTrace, spec: PriorSpec, room: Room, rng: np.random.Generator):
    occ = trace.occluder_positions
    T, M = occ.shape[:2]
    q_pos, q_vel = matched_process_noise(room, trace.diameter / 2.0) if M else (1.0, 1.0)
    means, cov = kalman_track(
        occ, float(spec.sigma_v), rng, q_pos=q_pos, q_vel=q_vel, v0=room.crowd.speed**2 / 2.0
    )
    return OccluderPriors(
        kind="gaussian",
        means=means,
        covs=np.broadcast_to(cov[:, None], (T, M, 2, 2)),
        valid=np.ones((T, M), dtype=bool),
        rmse_occ=_rmse(means, occ),
        rmse_max=rmse_max(trace, room),
        spec=str(spec),
    )
