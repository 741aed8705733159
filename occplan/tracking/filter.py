"""The ASIR particle filter of the paper's Fig. 4 with the random-waypoint importance density of 4.1.

Particle state u = [x, τ, s, r]: position, target (waypoint), speed, regime. One step, given the
weighted particles of t-1, the measurements Z(t) (η derived from them) and the occluder priors of t:

1. κ_ℓ = E[x(t) | u_ℓ(t-1)] (below); first-stage log-weights log w_ℓ(t-1) + log f(Z, η | κ_ℓ).
2. Resample (systematic by default); parents i^ℓ.
3. Draw u_ℓ(t) ~ f(u(t) | u_{i^ℓ}(t-1)) by the regime model.
4. Second-stage log-weights log f(Z, η | u_ℓ) - log f(Z, η | κ_{i^ℓ}); normalise (logsumexp).
5. Estimate: the posterior mean Σ_ℓ w_ℓ x_ℓ, and its weighted covariance (recorded per step for
   the consistency check ANEES, `occplan.engine.metrics`).

The parts, each in its own module: the importance density and the first stage
(`occplan.tracking.proposal`), the likelihood (`occplan.tracking.likelihood`, its occlusion model
chosen once per run from the prior mode), resampling (`occplan.tracking.resampling`) and recovery
(`occplan.tracking.recovery`). This module composes them.

Start: the posterior of the first step under a uniform prior on the free floor, by importance
sampling `init_factor` x L candidates (`recovery.reseed`) and resampling L of them. Recovery: when
every particle has zero likelihood, the event is counted and the cloud is rebuilt, first locally
(`recovery.roughen`, `roughen_copies` jittered copies per particle), else globally by a re-seed
from the current step alone (counted in `global_reseeds`). When only the first stage is all -inf,
that step falls back to plain SIR (first-stage weights = the old weights), counted in
`sir_fallbacks`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from occplan.compiled import njit
from occplan.errors import ParameterError
from occplan.model.camera import Cameras
from occplan.model.motion import MotionParams
from occplan.model.motion_kernels import GeneratorBox
from occplan.model.room import Room
from occplan.model.scene import Scene
from occplan.model.sightline import people_block_span
from occplan.model.visibility import VisibilityMap
from occplan.model.world import WorldTrace
from occplan.priors.occluder_priors import OccluderPriors
from occplan.tracking import recovery
from occplan.tracking.likelihood import (
    GaussianOccluders,
    KnownPositions,
    Likelihood,
    NoInformation,
    OcclusionModel,
    occlusion_model_for,
)
from occplan.tracking.perfect_kernels import soften
from occplan.tracking.proposal import (
    RandomWaypointProposal,
    first_stage_weights,
    shadow_propagate,
    shadow_targets,
)
from occplan.tracking.resampling import get_resampler, shift_by_max
from occplan.tracking.robust import PriorReliability, RobustOccluders

__all__ = ["MODEL_FIELDS", "Tracker", "TrackerSettings", "TrackResult", "track"]

# The settings that choose the tracker's model (issue 16) rather than its effort: what `occplan
# track`, `sweep` and `plan` take as options and a plan reports (the paper's model at defaults).
MODEL_FIELDS = ("occlusion_region", "robust_priors", "erf", "perfect_softness")

_PROGRESS_EVERY = 50  # steps between progress callbacks


@dataclass(frozen=True)
class TrackerSettings:
    """Everything that shapes the filter (hashable, picklable, plain values)."""

    n_particles: int = 1000
    resampler: str = "systematic"
    motion: MotionParams = field(default_factory=MotionParams)
    erf: str = "fast"  # "exact": math.erf in q_s^m (slower, for checks); "tail": accurate tails
    occlusion_region: str = "rectangle"  # "capsule": A_s(x) plus half-discs (issue 16)
    init_factor: int = 20  # candidates per particle at the start and at a global re-seed
    reseed_angle_std: float = 0.03  # rad: spread of the bearing-line proposal of a re-seed
    roughen_copies: int = 10  # jittered copies per particle in a local recovery (0: none)
    # robust priors (issue 16, `occplan.tracking.robust`): the priors' occlusion model mixed with
    # the no-prior model at a weight learned online; False: the paper's model exactly
    robust_priors: bool = False
    robust_forgetting: float = 0.5  # γ of the weight's update (memory ~ 1 / (1 - γ) steps)
    robust_floor: float = 1e-3  # the weight stays in [floor, 1 - floor]
    # the shadow-aware importance density (issue 16, `proposal.shadow_propagate`): the share a of
    # the motion noise drawn toward the priors' shadows that explain a miss (0: the paper's 4.1),
    # for particles whose next position lies within shadow_reach σ_ν of such a shadow
    shadow_share: float = 0.0
    shadow_reach: float = 3.0
    # perfect priors with soft edges σ_e (issue 16, `occplan.tracking.perfect_kernels`); 0: the
    # paper's 0/1 consistency
    perfect_softness: float = 0.0

    def __post_init__(self) -> None:
        if self.n_particles < 1:
            raise ParameterError("n_particles", f"must be at least 1, got {self.n_particles}")
        get_resampler(self.resampler)
        if self.erf not in ("fast", "exact", "tail"):
            raise ParameterError("erf", f"must be 'fast', 'exact' or 'tail', got {self.erf!r}")
        if self.occlusion_region not in ("rectangle", "capsule"):
            raise ParameterError(
                "occlusion_region",
                f"must be 'rectangle' or 'capsule', got {self.occlusion_region!r}",
            )
        if self.init_factor < 1:
            raise ParameterError("init_factor", f"must be at least 1, got {self.init_factor}")
        if self.roughen_copies < 0:
            raise ParameterError(
                "roughen_copies", f"must not be negative, got {self.roughen_copies}"
            )
        PriorReliability(self.robust_forgetting, self.robust_floor)  # checks both
        if not 0.0 <= self.shadow_share < 1.0:
            raise ParameterError("shadow_share", f"must lie in [0, 1), got {self.shadow_share}")
        if self.shadow_reach <= 0.0:
            raise ParameterError("shadow_reach", f"must be positive, got {self.shadow_reach}")
        if not self.perfect_softness >= 0.0:
            raise ParameterError(
                "perfect_softness", f"must not be negative, got {self.perfect_softness}"
            )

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
    # (T, 2, 2) weighted covariance of the posterior particles at each step (for ANEES)
    covariances: np.ndarray | None = None
    # (T,) the robust priors' weight w after each step (None without robust priors)
    prior_weights: np.ndarray | None = None


class Tracker:
    """The filter's state (particles u = [x, τ, s, r] and log-weights) and one ASIR step (`step`);
    `track` runs it over a world trace. `scene` (the room and cameras' visibility map and free
    floor) is built from the other arguments when not given."""

    def __init__(
        self,
        room: Room,
        cameras: Cameras,
        settings: TrackerSettings,
        rng: np.random.Generator,
        visibility: VisibilityMap | None = None,
        diameter: float | None = None,
        *,
        scene: Scene | None = None,
    ) -> None:
        scene = Scene.of(room, cameras, scene=scene, visibility=visibility)
        self.room = room
        self.cameras = cameras
        self.settings = settings
        self.rng = rng
        self._boxed = (rng, GeneratorBox(rng))  # rng unboxed once for the propagation kernel
        self.visibility = scene.visibility
        self.diameter = room.crowd.diameter if diameter is None else float(diameter)
        # mounting heights (issue 13): people block only the part of each sight line below their
        # heads; (0, 1) per camera in a 2-D room, the paper's model
        span = people_block_span(cameras, room.crowd_height, room.visible_height)
        self.like = Likelihood(
            cameras,
            self.diameter,
            self.visibility,
            erf=settings.erf,
            span=span,
            occlusion_region=settings.occlusion_region,
        )
        self.space = scene.object_space
        self.resample = get_resampler(settings.resampler)
        self.proposal = RandomWaypointProposal(
            settings.motion, self.space, room.target.motion_noise
        )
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
        self._w = np.ones(L)
        self.reliability = (
            PriorReliability(settings.robust_forgetting, settings.robust_floor)
            if settings.robust_priors
            else None
        )

    # -- the likelihood -------------------------------------------------------------------------

    def log_likelihood(
        self, points: np.ndarray, z: np.ndarray, occlusion: OcclusionModel
    ) -> np.ndarray:
        """(L,) log f(Z, η | x) of `points` (timed: `likelihood_seconds`)."""
        t0 = time.perf_counter()
        out = self.like.log_likelihood(points, z, occlusion)
        self.likelihood_seconds += time.perf_counter() - t0
        return out

    # -- the importance density (4.1) -----------------------------------------------------------

    def predicted(self) -> np.ndarray:
        """κ_ℓ = E[x(t) | u_ℓ(t-1)] (position part; the likelihood depends on x only)."""
        return self.proposal.predicted(self.x, self.tau, self.s)

    def propagate(self, parents: np.ndarray) -> None:
        """Draw u_ℓ(t) ~ f(u(t) | u_{parent}(t-1)) for every particle (compiled loop)."""
        if self._boxed[0] is not self.rng:
            self._boxed = (self.rng, GeneratorBox(self.rng))
        self.x, self.tau, self.s, self.regime = self.proposal.propagate(
            self.x, self.tau, self.s, parents, self._boxed[1]
        )

    def propagate_shadow(
        self, parents: np.ndarray, z: np.ndarray, occlusion: OcclusionModel
    ) -> np.ndarray | None:
        """`propagate` by the shadow-aware density when a camera misses and the step's priors
        place occluders (`proposal.shadow_propagate`); the (L,) log-weight corrections p/q, or
        None when the plain density was used."""
        if self.settings.shadow_share <= 0.0:
            self.propagate(parents)
            return None
        missing = ~np.isfinite(z)
        occ = occluder_points(occlusion)
        if not missing.any() or not len(occ):
            self.propagate(parents)
            return None
        pos = self.cameras.positions
        half_d = 0.5 * self.diameter
        reach = self.settings.shadow_reach * self.sigma_nu

        def shadow(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return shadow_targets(m, pos, missing, self.like.visible(m), occ, half_d, reach)

        self.x, self.tau, self.s, self.regime, corr = shadow_propagate(
            self.proposal,
            self.x,
            self.tau,
            self.s,
            parents,
            self.rng,
            shadow,
            self.settings.shadow_share,
        )
        return corr

    # -- start and recovery ---------------------------------------------------------------------

    def _reseed(self, z: np.ndarray, occlusion: OcclusionModel) -> bool:
        """Re-seed the cloud from this step alone (`recovery.reseed`); False: cloud unchanged."""
        rng = self.rng
        L = self.settings.n_particles
        share = self.settings.shadow_share
        occ = occluder_points(occlusion)
        missing = ~np.isfinite(z)
        shadows = None
        if share > 0.0 and missing.any() and len(occ):
            pos = self.cameras.positions
            shadows = (share, recovery.shadow_wedges(pos, missing, occ, 0.5 * self.diameter))
        x = recovery.reseed(
            z,
            self.cameras,
            lambda pts: self.log_likelihood(pts, z, occlusion),
            self.space,
            rng,
            self.resample,
            n_particles=L,
            candidates=self.settings.init_factor * L,
            angle_std=self.settings.reseed_angle_std,
            shadows=shadows,
        )
        if x is None:
            return False
        self.x = x
        self.tau = self.space.draw_targets(self.x, rng)
        self.s = np.full(L, self.speed0)
        self.regime = np.zeros(L, dtype=np.int8)
        self.logw = np.full(L, -math.log(L))
        return True

    def _roughen(self, z: np.ndarray, occlusion: OcclusionModel) -> bool:
        """Local recovery (`recovery.roughen`): the copies keep their parents' targets and speeds."""
        found = recovery.roughen(
            self.x,
            lambda pts: self.log_likelihood(pts, z, occlusion),
            self.space,
            self.rng,
            self.resample,
            copies=self.settings.roughen_copies,
            base=max(self.sigma_nu, 0.25 * self.speed0, 1e-9),
        )
        if found is None:
            return False
        self.x, parent = found
        self.tau = self.tau[parent]
        self.s = self.s[parent]
        self.regime = self.regime[parent]
        self.logw = np.full(len(self.x), -math.log(len(self.x)))
        return True

    # -- one step -------------------------------------------------------------------------------

    def step(self, z: np.ndarray, occlusion: OcclusionModel) -> np.ndarray:
        """Advance the filter with the measurements z (N,) of this step and the step's occlusion
        model (`Likelihood.occlusion`); returns the estimate (2,)."""
        z = np.asarray(z, dtype=np.float64).reshape(-1)
        if self.reliability is not None and not isinstance(occlusion, NoInformation):
            occlusion = self.reliability.model(occlusion)
        if not self.started:
            self.started = True
            if not self._reseed(z, occlusion):
                self.x = self.space.sample(self.settings.n_particles, self.rng)
                self.tau = self.space.draw_targets(self.x, self.rng)
                self.recoveries += 1
            return self.estimate()
        kappa = self.predicted()
        ll_kappa = self.log_likelihood(kappa, z, occlusion)
        if isinstance(occlusion, RobustOccluders):
            self.reliability.update(self.logw, ll_kappa, occlusion, self.like.cams)
        weights, ll_k, fell_back = first_stage_weights(self.logw, ll_kappa)
        self.sir_fallbacks += fell_back
        parents = self.resample(weights, self.rng)
        corr = self.propagate_shadow(parents, z, occlusion)
        ll = self.log_likelihood(self.x, z, occlusion)
        logw = np.empty(len(ll))
        if corr is None:  # logw = ll - ll_k[parents] - its max, compiled (exact: the same numbers)
            top = _second_stage(ll, ll_k, parents, logw)
        else:
            logw = ll - ll_k[parents] + corr
            top = np.max(logw)
            logw -= top
        if not np.isfinite(top):
            self.recoveries += 1
            if not self._roughen(z, occlusion):
                self.global_reseeds += 1
                if not self._reseed(z, occlusion):
                    self.logw = np.full(len(self.x), -math.log(len(self.x)))  # keep the prediction
            return self.estimate()
        w = self._weights(len(logw))
        np.exp(logw, out=w)
        logw -= math.log(np.sum(w))
        self.logw = logw
        return self.estimate()

    def _weights(self, n: int) -> np.ndarray:
        """The (n,) scratch array of the weights (kept between steps; `covariance` reads it)."""
        if self._w.shape != (n,):
            self._w = np.empty(n)
        return self._w

    def estimate(self) -> np.ndarray:
        """Posterior mean of the position."""
        w = self._weights(len(self.logw))
        shift_by_max(self.logw, w)
        np.exp(w, out=w)
        return (w @ self.x) / w.sum()

    def covariance(self, mean: np.ndarray) -> np.ndarray:
        """(2, 2) weighted covariance of the particle positions about `mean` (the posterior's, as
        `estimate` last returned it; its weights are reused)."""
        w = self._w
        d = self.x - mean
        return (w * d.T) @ d / w.sum()


@njit(cache=True)
def _second_stage(ll, ll_k, parents, out):
    """out = ll - ll_k[parents] - its max (left unshifted when the max is not finite); the max."""
    top = -np.inf
    for k in range(ll.shape[0]):
        v = ll[k] - ll_k[parents[k]]
        out[k] = v
        if v > top:
            top = v
        elif v != v and top == top:
            top = v
    if np.isfinite(top):
        for k in range(ll.shape[0]):
            out[k] -= top
    return top


def occluder_points(occlusion: OcclusionModel) -> np.ndarray:
    """(K, 2) where a step's occlusion model places the people (prior means; none: empty)."""
    if isinstance(occlusion, RobustOccluders):
        return occluder_points(occlusion.prior)
    if isinstance(occlusion, KnownPositions):
        return occlusion.positions
    if isinstance(occlusion, GaussianOccluders):
        return occlusion.priors.means
    return np.zeros((0, 2))


def track(
    room: Room,
    cameras: Cameras,
    trace: WorldTrace,
    priors: OccluderPriors,
    settings: TrackerSettings | None = None,
    rng: np.random.Generator | None = None,
    visibility: VisibilityMap | None = None,
    progress: Callable[[int], None] | None = None,
    *,
    scene: Scene | None = None,
) -> TrackResult:
    """Track the object of a world trace: estimates for every step and RMSE_tr.

    `priors` are the trace's occluder priors (`occplan.priors.produce.make_priors`); their mode
    chooses the likelihood's occlusion model once for the run. `rng` drives the filter (use
    `occplan.seeding.stream(seed, "tracker")`). `progress(n)` is called with the number of steps
    done since the last call (every 50 steps and at the end). `scene`: the (room, cameras) scene
    whose visibility map and free floor the filter uses (built when not given)."""
    settings = TrackerSettings() if settings is None else settings
    if rng is None:
        raise ParameterError("rng", "pass an explicit numpy Generator")
    T = int(trace.steps)
    if trace.measurements.shape != (T, len(cameras)):
        raise ParameterError(
            "trace",
            f"measurements of shape {trace.measurements.shape}, "
            f"expected ({T}, {len(cameras)}) for these cameras",
        )
    if tuple(trace.camera_ids) != tuple(cameras.ids):
        raise ParameterError("trace", "the trace was simulated for other cameras")
    if priors.steps < T:
        raise ParameterError("priors", f"the priors cover {priors.steps} steps, the trace {T}")
    tracker = Tracker(
        room, cameras, settings, rng, visibility, diameter=trace.diameter, scene=scene
    )
    model = occlusion_model_for(priors.spec)
    est = np.empty((T, 2))
    cov = np.empty((T, 2, 2))
    weights = np.full(T, np.nan)
    t0 = time.perf_counter()
    done = 0
    for t in range(T):
        occlusion = tracker.like.occlusion(model, *priors.at(t))
        if settings.perfect_softness > 0.0 and isinstance(occlusion, KnownPositions):
            occlusion = soften(occlusion, settings.perfect_softness)
        est[t] = tracker.step(trace.measurements[t], occlusion)
        cov[t] = tracker.covariance(est[t])
        if tracker.reliability is not None:
            weights[t] = tracker.reliability.weight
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
        covariances=cov,
        prior_weights=weights if tracker.reliability is not None else None,
    )
