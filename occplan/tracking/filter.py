"""The ASIR particle filter of the paper's Fig. 4 with the random-waypoint importance density of 4.1.

Particle state u = [x, τ, s, r]: position, target (waypoint), speed, regime. One step, given the
weighted particles of t-1, the measurements Z(t) (η derived from them) and the occluder priors of t:

1. κ_ℓ = E[x(t) | u_ℓ(t-1)] (below); first-stage log-weights log w_ℓ(t-1) + log f(Z, η | κ_ℓ).
2. Resample (systematic by default); parents i^ℓ.
3. Draw u_ℓ(t) ~ f(u(t) | u_{i^ℓ}(t-1)) by the regime model.
4. Second-stage log-weights log f(Z, η | u_ℓ) - log f(Z, η | κ_{i^ℓ}); normalise (logsumexp).
5. Estimate: the posterior mean Σ_ℓ w_ℓ x_ℓ.

The importance density (4.1). A particle whose target is closer than its speed has "reached" it and
picks MTT / CT / W with β1 / λ1 / 1-β1-λ1, otherwise with β2 / λ2 / 1-β2-λ2. CT draws a new target
by the world's rule (uniform over the free floor in straight line of sight, `FreeSpace.draw_targets`)
and then moves like MTT: x += s (τ - x)/|τ - x| + ν, ν ~ N(0, σ_ν² I) with σ_ν the target's
`motion_noise`, and s = (1 - φ) s + φ |Δx|. W does nothing. A step that would leave the free floor
(or cross a wall) is not taken: the particle stays and gets a new target (the world's rule: a walker
heading into a wall changes target).

κ: the expectation over the regime and the noise of the next position,
E[x(t) | u(t-1)] = x + s (P_MTT d_τ + P_CT E[d_new]), with d_τ the unit vector to the target. The mean
direction to a freshly drawn target, E[d_new], is taken as 0 (exact at the centre of a symmetric
room; it only matters for particles that reached their target, which then pick CT w.p. λ1).

Start: the posterior of the first step under a uniform prior on the free floor, by importance
sampling `init_factor` x L candidates (the proposal `_reseed` describes) and resampling L of them.
Recovery: when every particle has zero likelihood (the second-stage weights are all -inf, e.g. the
object is seen where no particle is consistent), the event is counted and the cloud is rebuilt:
first locally, by roughening (Gordon et al. 1993): `roughen_copies` jittered copies of every
particle (half with std 3 b, half 10 b, b = max(σ_ν, speed / 4)), weighted by the likelihood and
resampled, keeping their parents' targets and speeds; when no copy is consistent either, globally,
by re-seeding from the current step alone as at the start (counted in `global_reseeds`). When only
the first stage is all -inf, that step falls back to plain SIR (first-stage weights = the old
weights), counted in `sir_fallbacks`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from occplan.errors import InputError
from occplan.model.camera import Cameras
from occplan.model.motion import MotionParams, free_space
from occplan.model.room import Room
from occplan.model.visibility import VisibilityMap, build_visibility
from occplan.tracking import kernels
from occplan.tracking.likelihood import GaussianPriors, Likelihood
from occplan.tracking.resampling import get_resampler

__all__ = ["Tracker", "TrackerSettings", "TrackResult", "track"]

_PROGRESS_EVERY = 50  # steps between progress callbacks
_TARGET_TRIES = 2000  # rejection tries for a line-of-sight target (the world's value)


@dataclass(frozen=True)
class TrackerSettings:
    """Everything that shapes the filter (hashable, picklable, plain values)."""

    n_particles: int = 1000
    resampler: str = "systematic"
    motion: MotionParams = field(default_factory=MotionParams)
    erf: str = "fast"  # "exact": math.erf in q_s^m (slower, for checks)
    init_factor: int = 20  # candidates per particle at the start and at a global re-seed
    reseed_angle_std: float = 0.03  # rad: spread of the bearing-line proposal of a re-seed
    roughen_copies: int = 10  # jittered copies per particle in a local recovery (0: none)

    def __post_init__(self) -> None:
        if self.n_particles < 1:
            raise InputError(f"--particles: must be at least 1, got {self.n_particles}")
        get_resampler(self.resampler)
        if self.erf not in ("fast", "exact"):
            raise InputError(f"erf must be 'fast' or 'exact', got {self.erf!r}")
        if self.init_factor < 1:
            raise InputError(f"init_factor must be at least 1, got {self.init_factor}")
        if self.roughen_copies < 0:
            raise InputError(f"roughen_copies must not be negative, got {self.roughen_copies}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> TrackerSettings:
        d = dict(d)
        if isinstance(d.get("motion"), dict):
            d["motion"] = MotionParams(**d["motion"])
        return cls(**d)


@dataclass(frozen=True, eq=False)
class TrackResult:
    """One tracked run: estimates (T, 2), RMSE_tr (RMS of the 2-D Euclidean error over all steps)."""

    estimates: np.ndarray
    rmse_tr: float
    recoveries: int
    seconds: float
    ms_per_step: float
    sir_fallbacks: int = 0
    global_reseeds: int = 0
    likelihood_ms_per_step: float = 0.0  # the likelihood evaluations alone (paper's Fig. 13)


def _kind(prior_kind: str) -> str:
    return prior_kind if prior_kind in ("none", "perfect") else "gaussian"


class Tracker:
    """The filter's state and one ASIR step (`step`); `track` runs it over a world trace."""

    def __init__(
        self,
        room: Room,
        cameras: Cameras,
        settings: TrackerSettings,
        rng: np.random.Generator,
        visibility: VisibilityMap | None = None,
        diameter: float | None = None,
    ) -> None:
        self.room = room
        self.cameras = cameras
        self.settings = settings
        self.rng = rng
        self.visibility = build_visibility(room, cameras) if visibility is None else visibility
        self.diameter = room.crowd.diameter if diameter is None else float(diameter)
        self.like = Likelihood(cameras, self.diameter, self.visibility, erf=settings.erf)
        self.space = free_space(room, 0.0)
        self.resample = get_resampler(settings.resampler)
        mp = settings.motion
        self._p_at = np.array([mp.beta1, mp.lambda1, 1.0 - mp.beta1 - mp.lambda1])
        self._p_away = np.array([mp.beta2, mp.lambda2, 1.0 - mp.beta2 - mp.lambda2])
        if np.any(self._p_at < -1e-12) or np.any(self._p_away < -1e-12):
            raise InputError("motion: β + λ must not exceed 1")
        self.sigma_nu = room.target.motion_noise
        self.speed0 = room.target.speed
        L = settings.n_particles
        self.x = np.zeros((L, 2))
        self.tau = np.zeros((L, 2))
        self.s = np.full(L, self.speed0)
        self.regime = np.zeros(L, dtype=np.int8)
        self.logw = np.full(L, -math.log(L))
        self.started = False
        self.recoveries = 0
        self.sir_fallbacks = 0
        self.global_reseeds = 0
        self.likelihood_seconds = 0.0
        bx0, by0, bx1, by1 = self.space.bounds
        self._diag = math.hypot(bx1 - bx0, by1 - by0)

    # -- the likelihood -------------------------------------------------------------------------

    def log_likelihood(self, points: np.ndarray, z: np.ndarray, kind: str, priors) -> np.ndarray:
        t0 = time.perf_counter()
        out = self.like.log_likelihood(points, z, kind, priors)
        self.likelihood_seconds += time.perf_counter() - t0
        return out

    @staticmethod
    def step_priors(kind: str, means: np.ndarray, covs: np.ndarray, diameter: float):
        """The priors of one step in the form the likelihood takes (None for kind "none")."""
        if kind == "none":
            return None
        if kind == "perfect":
            return _Positions(np.ascontiguousarray(means, dtype=np.float64).reshape(-1, 2))
        return GaussianPriors.build(means, covs, diameter)

    # -- the importance density (4.1) -----------------------------------------------------------

    def predicted(self) -> np.ndarray:
        """κ_ℓ = E[x(t) | u_ℓ(t-1)] (position part; the likelihood depends on x only)."""
        return kernels.predict_positions(self.x, self.tau, self.s, self._p_at, self._p_away)

    def propagate(self, parents: np.ndarray) -> None:
        """Draw u_ℓ(t) ~ f(u(t) | u_{parent}(t-1)) for every particle (compiled loop)."""
        self.x, self.tau, self.s, self.regime = kernels.propagate_particles(
            self.x,
            self.tau,
            self.s,
            np.ascontiguousarray(parents, dtype=np.int64),
            self._p_at,
            self._p_away,
            float(self.sigma_nu),
            float(self.settings.motion.phi),
            self.space.kernel_space,
            self.rng,
            _TARGET_TRIES,
        )

    # -- start and recovery ---------------------------------------------------------------------

    def _reseed(self, z: np.ndarray, kind: str, priors) -> bool:
        """Re-seed the cloud from this step alone: importance sampling of the posterior under a
        uniform prior on the free floor. Proposal: half uniform on the free floor, half along the
        bearing lines of the cameras that see the object (bearing atan(z/f) + N(0, σ_a²), range
        uniform in [0, room diagonal]); weights f(Z, η | x) / proposal density; then L are drawn.
        Returns False (cloud unchanged) when no candidate is consistent."""
        rng = self.rng
        L = self.settings.n_particles
        n = self.settings.init_factor * L
        seen = np.isfinite(z)
        cams = self.cameras
        idx = np.nonzero(seen)[0]
        area = self.space.area
        sa = self.settings.reseed_angle_std
        n_ray = n // 2 if len(idx) else 0
        uni = self.space.sample(n - n_ray, rng)
        parts = [uni]
        if n_ray:
            which = idx[rng.integers(0, len(idx), n_ray)]
            bearing = (
                cams.headings[which]
                + np.arctan(z[which] / cams.focal_px[which])
                + sa * rng.standard_normal(n_ray)
            )
            rr = self._diag * rng.random(n_ray)
            ray = cams.positions[which] + rr[:, None] * np.column_stack(
                [np.cos(bearing), np.sin(bearing)]
            )
            parts.append(ray)
        cand = np.ascontiguousarray(np.vstack(parts))
        inside = self.space.contains(cand)
        # proposal density: 0.5 / area (+ 0.5 mean over seen cameras of the ray density)
        dens = np.full(len(cand), (1.0 if not n_ray else 0.5) / area)
        if n_ray:
            acc = np.zeros(len(cand))
            for i in idx:
                rel = cand - cams.positions[i]
                r = np.maximum(np.hypot(rel[:, 0], rel[:, 1]), 1e-12)
                ang = np.arctan2(rel[:, 1], rel[:, 0])
                mu = cams.headings[i] + math.atan(z[i] / cams.focal_px[i])
                dang = (ang - mu + np.pi) % (2 * np.pi) - np.pi
                pa = np.exp(-0.5 * (dang / sa) ** 2) / (math.sqrt(2 * np.pi) * sa)
                acc += pa / (self._diag * r)
            dens += 0.5 * acc / len(idx)
        ll = np.full(len(cand), -np.inf)
        if inside.any():
            ll[inside] = self.log_likelihood(cand[inside], z, kind, priors)
        lw = ll - np.log(dens)
        top = np.max(lw)
        if not np.isfinite(top):
            return False
        w = np.exp(lw - top)
        pick = self.resample(w / w.sum(), rng, L)
        self.x = cand[pick].copy()
        self.tau = self.space.draw_targets(self.x, rng)
        self.s = np.full(L, self.speed0)
        self.regime = np.zeros(L, dtype=np.int8)
        self.logw = np.full(L, -math.log(L))
        return True

    def _roughen(self, z: np.ndarray, kind: str, priors) -> bool:
        """Local recovery: jittered copies of the current cloud, weighted by the likelihood and
        resampled (they keep their parents' targets and speeds). False when none is consistent."""
        k = self.settings.roughen_copies
        if k < 1:
            return False
        rng = self.rng
        L = len(self.x)
        base = max(self.sigma_nu, 0.25 * self.speed0, 1e-9)
        idx = np.repeat(np.arange(L), k)
        scale = np.where(np.arange(L * k) % 2 == 0, 3.0 * base, 10.0 * base)
        cand = np.ascontiguousarray(self.x[idx] + scale[:, None] * rng.standard_normal((L * k, 2)))
        inside = self.space.contains(cand)
        if not inside.any():
            return False
        cand, idx = cand[inside], idx[inside]
        ll = self.log_likelihood(cand, z, kind, priors)
        if not np.isfinite(np.max(ll)):
            return False
        pick = self.resample(_normalise(ll), rng, L)
        parent = idx[pick]
        self.x = cand[pick].copy()
        self.tau = self.tau[parent]
        self.s = self.s[parent]
        self.regime = self.regime[parent]
        self.logw = np.full(L, -math.log(L))
        return True

    # -- one step -------------------------------------------------------------------------------

    def step(self, z: np.ndarray, kind: str, priors) -> np.ndarray:
        """Advance the filter with the measurements z (N,) of this step; returns the estimate (2,).

        `kind` is "gaussian", "perfect" or "none"; `priors` from `step_priors`."""
        z = np.asarray(z, dtype=np.float64).reshape(-1)
        if not self.started:
            self.started = True
            if not self._reseed(z, kind, priors):
                self.x = self.space.sample(self.settings.n_particles, self.rng)
                self.tau = self.space.draw_targets(self.x, self.rng)
                self.recoveries += 1
            return self.estimate()
        kappa = self.predicted()
        ll_k = self.log_likelihood(kappa, z, kind, priors)
        first = self.logw + ll_k
        if not np.isfinite(np.max(first)):
            first = self.logw
            ll_k = np.zeros_like(ll_k)
            self.sir_fallbacks += 1
        parents = self.resample(_normalise(first), self.rng)
        self.propagate(parents)
        ll = self.log_likelihood(self.x, z, kind, priors)
        logw = ll - ll_k[parents]
        top = np.max(logw)
        if not np.isfinite(top):
            self.recoveries += 1
            if not self._roughen(z, kind, priors):
                self.global_reseeds += 1
                if not self._reseed(z, kind, priors):
                    self.logw = np.full(len(self.x), -math.log(len(self.x)))  # keep the prediction
            return self.estimate()
        logw = logw - top
        self.logw = logw - math.log(np.sum(np.exp(logw)))
        return self.estimate()

    def estimate(self) -> np.ndarray:
        """Posterior mean of the position."""
        w = np.exp(self.logw - np.max(self.logw))
        return (w @ self.x) / w.sum()


@dataclass(frozen=True)
class _Positions:
    """Exact occluder positions (kind "perfect")."""

    means: np.ndarray

    def __len__(self) -> int:
        return len(self.means)


def _normalise(logw: np.ndarray) -> np.ndarray:
    w = np.exp(logw - np.max(logw))
    return w / w.sum()


def track(
    room: Room,
    cameras: Cameras,
    trace,
    priors,
    settings: TrackerSettings | None = None,
    rng: np.random.Generator | None = None,
    visibility: VisibilityMap | None = None,
    progress: Callable[[int], None] | None = None,
) -> TrackResult:
    """Track the object of a world trace: estimates for every step and RMSE_tr.

    `priors` is an `occplan.priors.produce.OccluderPriors` for the trace. `rng` drives the filter (use
    `occplan.seeding.stream(seed, "tracker")`). `progress(n)` is called with the number of steps done
    since the last call (every 50 steps and at the end)."""
    settings = TrackerSettings() if settings is None else settings
    if rng is None:
        raise InputError("track: pass an explicit numpy Generator (rng)")
    T = int(trace.steps)
    if trace.measurements.shape != (T, len(cameras)):
        raise InputError(
            f"trace has measurements of shape {trace.measurements.shape}, "
            f"expected ({T}, {len(cameras)}) for these cameras"
        )
    if tuple(trace.camera_ids) != tuple(cameras.ids):
        raise InputError("trace was simulated for other cameras")
    if priors.steps < T:
        raise InputError(f"priors cover {priors.steps} steps, the trace has {T}")
    tracker = Tracker(room, cameras, settings, rng, visibility, diameter=trace.diameter)
    kind = _kind(priors.kind)
    est = np.empty((T, 2))
    t0 = time.perf_counter()
    done = 0
    for t in range(T):
        means, covs = priors.at(t)
        est[t] = tracker.step(
            trace.measurements[t], kind, tracker.step_priors(kind, means, covs, trace.diameter)
        )
        if progress is not None and (t + 1) % _PROGRESS_EVERY == 0:
            progress(t + 1 - done)
            done = t + 1
    seconds = time.perf_counter() - t0
    if progress is not None and done < T:
        progress(T - done)
    err = est - trace.object_positions[:T]
    rmse = float(np.sqrt(np.mean(np.sum(err**2, axis=1)))) if T else 0.0
    return TrackResult(
        estimates=est,
        rmse_tr=rmse,
        recoveries=tracker.recoveries,
        seconds=seconds,
        ms_per_step=1000.0 * seconds / max(T, 1),
        sir_fallbacks=tracker.sir_fallbacks,
        global_reseeds=tracker.global_reseeds,
        likelihood_ms_per_step=1000.0 * tracker.likelihood_seconds / max(T, 1),
    )
