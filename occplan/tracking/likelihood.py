"""The tracker's likelihood f(Z, η | x) = p(η | x) f(Z | η, x) (paper eqs. 3-6, section 4.3).

Public pieces, each vectorised over L points (the compiled loops are in `occplan.tracking.kernels`):

- `occlusion_probability`   q_s^m(x), eq. 4: P(occluder m hides x from camera s), (L, N, K).
- `all_clear_probability`   p_S^mv(x), eq. 5: P(every camera of S sees x), moving occluders only.
- `OcclusionModel`          p(η | x) of one step, one class per kind of occluder prior:
                            `GaussianOccluders` (eq. 6's recursion restricted by the partitioning
                            of 4.3; prior modes sigma-v and visual-hull), and the two extremes of
                            section 5, `KnownPositions` (perfect) and `NoInformation` (none);
                            `occlusion_model_for(spec)` picks the class of a prior mode.
- `pattern_probability`     p(η | x) by one of those models.
- `measurement_log_likelihood`  log f(Z | η, x), eq. 3's Gaussian product with σ_v of eq. 2.
- `Likelihood`              all of it for the tracker: log f(Z, η | x) for L particles at once.

Conventions. η is derived from the measurements, η_i = 1 where z_i is finite (the cluster head
derives η from Z). "Camera i sees x" (the visibility region of 4.3) means through static occluders,
walls, FOV and range: `VisibilityMap.sees`; without a visibility map only FOV and range count.
Occluder priors are Gaussians (μ_m, Σ_m); Σ_m's eigenvalues are floored at (`SIGMA_FLOOR` D)² so
that a perfect-looking prior (Σ = 0) is the limit of eq. 4 (the indicator of the rectangle), and
eq. 4 is evaluated from the eigenpairs, never from Σ rebuilt: a nearly rank-1 prior with a large σ
along the line of sight keeps its tiny across-variance (its entries' round-off, ~1e-16 σ², would
swamp it).

Mounting heights (issue 13). A camera above the people sees over them except near the object: a
person blocks only the part [t_lo, t_hi] of the sight line c + t (x - c) below their heads
(`occplan.model.sightline.people_block_span`), so A_s(x) is the rectangle of width D over that part
and eqs. 4-6 keep their form (the `span` arguments; (0, 1) per camera is the 2-D model, bit for bit).

Where eq. 4's small-D approximation breaks, and the clamps. (b) replaces the thin rectangle
A_s(x) (width D, from the camera to x) by its centre line for the along-the-ray factor: exact for
isotropic priors and whenever the ray is along an eigenvector of Σ_m, and accurate when D is small
against the prior's spread across the ray; for a tilted, elongated prior narrower than D it can be
off (tests/test_likelihood.py measures it). (d) adds the probabilities of the different cameras'
rectangles as if disjoint; every rectangle ends at x, so for a prior concentrated near x (or
cameras close together) Σ_s q_s^m can exceed 1: each factor 1 - Σ_s q_s^m is clamped at 0, and so is
the inclusion-exclusion sum of eq. 6. Each q is a product of two probabilities, in [0, 1] by
construction (the fast erf is monotone and odd, so this holds for it too). Occluders beyond the
object or behind the camera do not occlude: the along factor integrates a over [0, |x - c|] only.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from occplan.errors import ParameterError
from occplan.model.camera import Cameras, in_field_of_view
from occplan.prior_spec import PriorMode, PriorSpec
from occplan.tracking import capsule_kernels, kernels

__all__ = [
    "GaussianOccluders",
    "GaussianPriors",
    "KnownPositions",
    "Likelihood",
    "NoInformation",
    "OcclusionModel",
    "all_clear_probability",
    "camera_table",
    "measurement_log_likelihood",
    "occlusion_model_for",
    "occlusion_probability",
    "pattern_probability",
]

SIGMA_FLOOR = 1e-6  # x D: smallest prior standard deviation used in eq. 4


Span = tuple[np.ndarray, np.ndarray]  # (t_lo, t_hi) per camera


def _span(cameras: Cameras, span: Span | None) -> Span:
    if span is None:
        return np.zeros(len(cameras)), np.ones(len(cameras))
    lo, hi = (np.asarray(v, dtype=np.float64).reshape(-1) for v in span)
    if lo.shape != (len(cameras),) or hi.shape != (len(cameras),):
        raise ParameterError("span", f"needs (t_lo, t_hi) for each of {len(cameras)} cameras")
    if not (np.all((lo >= 0) & (lo <= 1)) and np.all((hi >= 0) & (hi <= 1))):
        raise ParameterError("span", "t_lo and t_hi must lie in [0, 1]")
    return lo, hi


def camera_table(cameras: Cameras, span: Span | None = None) -> np.ndarray:
    """(N, 11) float array of the camera fields the kernels read (columns: kernels.CX..THI).

    `span` = (t_lo, t_hi) per camera: the part c + t (x - c) of each sight line the people can
    block, `occplan.model.sightline.people_block_span` (issue 13: the rectangle A_s(x) of eq. 4
    runs from c + t_lo (x - c) to c + t_hi (x - c)); None: all of it, the 2-D model."""
    t_lo, t_hi = _span(cameras, span)
    return np.ascontiguousarray(
        np.column_stack(
            [
                cameras.positions[:, 0],
                cameras.positions[:, 1],
                np.cos(cameras.headings),
                np.sin(cameras.headings),
                cameras.focal_px,
                cameras.sigma_pos,
                cameras.sigma_theta,
                cameras.sigma_read,
                cameras.p_detect,
                t_lo,
                t_hi,
            ]
        ),
        dtype=np.float64,
    )


ISO_RTOL = 1e-12  # a prior whose eigenvalues agree to this is isotropic (Σ = σ² I exactly)


@dataclass(frozen=True, eq=False)
class GaussianPriors:
    """K Gaussian occluder priors, regularised and decomposed once (per step)."""

    means: np.ndarray  # (K, 2)
    covs: np.ndarray  # (K, 2, 2), eigenvalues floored; isotropic ones exactly σ² I
    lam: np.ndarray  # (K, 2) floored eigenvalues, ascending (the kernels read these, not covs)
    major: np.ndarray  # (K, 2) unit eigenvector of the larger eigenvalue
    det: np.ndarray  # (K,) from the eigenvalues
    sigma_major: np.ndarray  # (K,) sqrt of the larger eigenvalue (the paper's σ_m)
    sqrt_alpha: np.ndarray  # (K,) sqrt(α), α = ratio of the eigenvalues >= 1
    iso: np.ndarray  # (K,) bool

    @classmethod
    def build(cls, means: np.ndarray, covs: np.ndarray, diameter: float) -> GaussianPriors:
        mu = np.ascontiguousarray(np.asarray(means, dtype=np.float64).reshape(-1, 2))
        cv = np.asarray(covs, dtype=np.float64).reshape(-1, 2, 2)
        if len(mu) != len(cv):
            raise ParameterError("prior_covs", f"{len(mu)} prior means but {len(cv)} covariances")
        if not (np.all(np.isfinite(mu)) and np.all(np.isfinite(cv))):
            raise ParameterError("prior_means", "occluder priors must be finite")
        cv = 0.5 * (cv + np.swapaxes(cv, 1, 2))
        floor = (SIGMA_FLOOR * max(float(diameter), 1e-12)) ** 2
        if len(cv) and np.all((cv[:, 0, 1] == 0.0) & (cv[:, 0, 0] == cv[:, 1, 1])):
            return cls._isotropic(mu, cv[:, 0, 0], floor)  # the sensors' Kalman priors
        lam, vec = np.linalg.eigh(cv)  # ascending
        lam = np.maximum(lam, floor)
        iso = lam[:, 1] - lam[:, 0] <= ISO_RTOL * lam[:, 1]
        lam[iso] = lam[iso].mean(axis=1, keepdims=True)
        cv = np.einsum("kij,kj,klj->kil", vec, lam, vec)
        cv[iso] = lam[iso, :1, None] * np.eye(2)
        major = vec[:, :, 1] / np.linalg.norm(vec[:, :, 1], axis=1, keepdims=True)
        major[iso] = (1.0, 0.0)
        return cls(
            means=mu,
            covs=np.ascontiguousarray(cv),
            lam=np.ascontiguousarray(lam),
            major=np.ascontiguousarray(major),
            det=lam[:, 0] * lam[:, 1],
            sigma_major=np.sqrt(lam[:, 1]),
            sqrt_alpha=np.sqrt(lam[:, 1] / lam[:, 0]),
            iso=iso,
        )

    @classmethod
    def _isotropic(cls, mu: np.ndarray, var: np.ndarray, floor: float) -> GaussianPriors:
        """`build` of priors that are all exactly σ² I: what the eigen-decomposition gives them
        (eigenvalues (σ², σ²) exactly, then floored; isotropic, so the major axis (1, 0)) without
        it (tests/test_likelihood.py checks it against the general path bit for bit)."""
        v = np.maximum(var, floor)
        lam = np.ascontiguousarray(np.stack((v, v), axis=1))
        cv = v[:, None, None] * np.eye(2)
        major = np.zeros((len(v), 2))
        major[:, 0] = 1.0
        return cls(
            means=mu,
            covs=cv,
            lam=lam,
            major=major,
            det=v * v,
            sigma_major=np.sqrt(v),
            sqrt_alpha=np.sqrt(v / v),
            iso=np.ones(len(v), dtype=bool),
        )

    def __len__(self) -> int:
        return len(self.means)

    def tables(
        self,
        cams: np.ndarray,
        active: np.ndarray | None = None,
        *,
        tail: bool = False,
        capsule: bool = False,
    ) -> tuple:
        """(kernel tables, order) for the active occluders (default all); see kernels.prior_tables.
        `tail`: the rectangle by the tail-accurate erf; `capsule`: q over the capsule."""
        idx = np.arange(len(self)) if active is None else active
        return kernels.prior_tables(
            cams,
            self.means,
            self.lam,
            self.major,
            self.iso,
            np.ascontiguousarray(idx),
            bool(tail),
            bool(capsule),
        )


def _points(points: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 2))


def _visible(points: np.ndarray, cameras: Cameras, visibility) -> np.ndarray:
    if visibility is None:
        vis = in_field_of_view(cameras, points)
    elif isinstance(visibility, np.ndarray):
        vis = visibility
    else:
        vis = visibility.sees(points)
    vis = np.ascontiguousarray(vis, dtype=np.bool_)
    if vis.shape != (len(points), len(cameras)):
        raise ParameterError(
            "visibility", f"shape {vis.shape}, expected {(len(points), len(cameras))}"
        )
    return vis


ERF_MODES = ("fast", "exact", "tail")
OCCLUSION_REGIONS = ("rectangle", "capsule")


def _exact(erf: str) -> bool:
    if erf not in ERF_MODES:
        raise ParameterError("erf", f"must be one of {', '.join(ERF_MODES)}, got {erf!r}")
    return erf == "exact"


def _capsule(region: str, cams: np.ndarray | None = None) -> bool:
    """True for the capsule; refuses a capsule whose correction (d) would not hold (heights)."""
    if region not in OCCLUSION_REGIONS:
        raise ParameterError(
            "occlusion_region", f"must be 'rectangle' or 'capsule', got {region!r}"
        )
    if region == "capsule" and cams is not None:
        bad = np.nonzero(~((cams[:, kernels.THI] == 1.0) & (cams[:, kernels.TLO] < 1.0)))[0]
        if len(bad):
            raise ParameterError(
                "occlusion_region",
                f"the capsule needs every camera's blockable part of the sight line to reach the "
                f"object (t_hi = 1, t_lo < 1); camera {int(bad[0])} has "
                f"[{cams[bad[0], kernels.TLO]:g}, {cams[bad[0], kernels.THI]:g}]",
            )
    return region == "capsule"


def occlusion_probability(
    points: np.ndarray,
    cameras: Cameras,
    prior_means: np.ndarray,
    prior_covs: np.ndarray,
    diameter: float,
    *,
    erf: str = "exact",
    span: Span | None = None,
    occlusion_region: str = "rectangle",
) -> np.ndarray:
    """q_s^m(x) of eq. 4 for L points, N cameras and K occluder priors: (L, N, K).

    The probability that occluder m's centre lies in the rectangle A_s(x) of width D from camera s
    to x, in the erf form of the paper (small-D approximation (b)); with mounting heights, `span`
    (see `camera_table`) shortens it to the part of the sight line below the people's heads.
    `erf="fast"` uses the tracker's polynomial erf (error <= 3e-7), `"tail"` the fast erfc-based
    form accurate in the tails. `occlusion_region="capsule"`: the region the world blocks, the
    rectangle plus half-discs of radius D/2 at both ends (docs/tracker.md, "The occlusion region")."""
    pts = _points(points)
    pri = GaussianPriors.build(prior_means, prior_covs, diameter)
    cams = camera_table(cameras, span)
    capsule = _capsule(occlusion_region, cams)
    if len(pri) == 0:
        return np.zeros((len(pts), len(cameras), 0))
    tables, order = pri.tables(cams, tail=erf == "tail", capsule=capsule)
    return kernels.occlusion_probability_all(
        pts, cams, tables, order, len(pri), 0.5 * float(diameter), _exact(erf)
    )


def all_clear_probability(
    points: np.ndarray,
    cameras: Cameras,
    prior_means: np.ndarray,
    prior_covs: np.ndarray,
    diameter: float,
    subset: Sequence[int] | np.ndarray | None = None,
    *,
    erf: str = "exact",
    span: Span | None = None,
    occlusion_region: str = "rectangle",
) -> np.ndarray:
    """p_S^mv(x) of eq. 5 for the cameras S = `subset` (indices or a bool mask; default all): (L,).

    Π_m max(0, 1 - Σ_{s∈S} q_s^m(x)), clamped at 0 where approximation (d) overshoots. With the
    capsule, the cameras' regions overlap in the disc B(x, D/2) they all contain: Π_m max(0,
    1 - P_B^m - Σ_{s∈S} max(q_s^m - P_B^m, 0)) for S nonempty."""
    q = occlusion_probability(
        points,
        cameras,
        prior_means,
        prior_covs,
        diameter,
        erf=erf,
        span=span,
        occlusion_region=occlusion_region,
    )
    sel = np.arange(len(cameras)) if subset is None else np.asarray(subset)
    if sel.dtype == bool:
        sel = np.nonzero(sel)[0]
    if occlusion_region == "capsule" and len(sel) and q.shape[2]:
        pri = GaussianPriors.build(prior_means, prior_covs, diameter)
        tables, order = pri.tables(camera_table(cameras, span), tail=True, capsule=True)
        pb = capsule_kernels.disc_probability_all(
            _points(points), camera_table(cameras, span), tables, order, len(pri), 0.5 * diameter
        )
        union = pb + np.clip(q[:, sel, :] - pb[:, None, :], 0.0, None).sum(axis=1)
        return np.prod(np.clip(1.0 - union, 0.0, None), axis=1)
    return np.prod(np.clip(1.0 - q[:, sel, :].sum(axis=1), 0.0, None), axis=1)


class OcclusionModel(ABC):
    """p(η | x) of one step for one kind of occluder prior (eq. 6 and section 5's extremes).

    Every kind is built from one step's priors by `of_step(means, covs, diameter, exact=, zcut=)`
    (the same signature for all, so the tracker picks the kind once per run, `occlusion_model_for`)
    and gives log p(η | x) for L points by `log_pattern`."""

    @classmethod
    @abstractmethod
    def of_step(
        cls,
        means: np.ndarray,
        covs: np.ndarray | None,
        diameter: float,
        *,
        exact: bool = False,
        zcut: float | None = None,
        tail: bool = False,
        capsule: bool = False,
    ) -> OcclusionModel:
        """The model of one step's priors: means (K, 2) and covs (K, 2, 2); `tail`, `capsule`:
        the tail-accurate erf and the capsule region (Gaussian priors only; the others ignore
        them: known positions already block by the world's capsule rule)."""

    @abstractmethod
    def log_pattern(
        self, points: np.ndarray, visible: np.ndarray, seen: np.ndarray, cams: np.ndarray
    ) -> np.ndarray:
        """(L,) log p(η | x_ℓ); `visible` (L, N) bool, `seen` (N,) bool, `cams` the camera table."""


@dataclass(frozen=True)
class NoInformation(OcclusionModel):
    """Prior mode `none`: consistency with the static occluders and the FOV only (section 5)."""

    @classmethod
    def of_step(cls, means, covs, diameter, *, exact=False, zcut=None, **_) -> NoInformation:
        return cls()

    def log_pattern(self, points, visible, seen, cams) -> np.ndarray:
        out = np.empty(len(points))
        kernels.log_pattern_none(points, visible, seen, cams, out)
        return out


@dataclass(frozen=True, eq=False)
class KnownPositions(OcclusionModel):
    """Prior mode `perfect`: the people's true positions, treated as static discs of diameter D."""

    positions: np.ndarray  # (K, 2)
    diameter: float

    @classmethod
    def of_step(cls, means, covs, diameter, *, exact=False, zcut=None, **_) -> KnownPositions:
        return cls(_points(means), float(diameter))

    def log_pattern(self, points, visible, seen, cams) -> np.ndarray:
        out = np.empty(len(points))
        kernels.log_pattern_perfect(
            points, visible, seen, cams, self.positions, 0.5 * self.diameter, out
        )
        return out


@dataclass(frozen=True, eq=False)
class GaussianOccluders(OcclusionModel):
    """Gaussian priors (μ_m, Σ_m): prior modes `sigma-v=S` and `visual-hull` (eqs. 4-6, 4.3).

    `exact`: math.erf in q_s^m (else the fast erf); `zcut`: drop occluders that cannot reach any
    line of sight of the cloud (None: keep all; the culling's reach covers the capsule's ends, which
    lie within D/2 of the wedge); `tail`: the tail-accurate erf; `capsule`: the capsule region
    with its correction of assumption (d)."""

    priors: GaussianPriors
    diameter: float
    exact: bool = False
    zcut: float | None = None
    tail: bool = False
    capsule: bool = False

    @classmethod
    def of_step(
        cls, means, covs, diameter, *, exact=False, zcut=None, tail=False, capsule=False
    ) -> GaussianOccluders:
        pri = GaussianPriors.build(means, covs, diameter)
        return cls(pri, float(diameter), exact, zcut, tail, capsule)

    def log_pattern(self, points, visible, seen, cams) -> np.ndarray:
        out = np.empty(len(points))
        half_d = 0.5 * self.diameter
        priors = self.priors
        active = None
        if self.zcut is not None and len(priors):
            active = kernels.active_occluders(
                points,
                visible,
                cams,
                priors.means,
                priors.sigma_major,
                priors.sqrt_alpha,
                half_d,
                self.zcut,
            )
        tables, _ = priors.tables(cams, active, tail=self.tail, capsule=self.capsule)
        kernels.log_pattern_gaussian(points, visible, seen, cams, tables, half_d, self.exact, out)
        return out


def occlusion_model_for(spec: PriorSpec) -> type[OcclusionModel]:
    """The occlusion model of a prior mode: `none`, `perfect`, or Gaussian (sensors, visual hull)."""
    match spec.mode:
        case PriorMode.NONE:
            return NoInformation
        case PriorMode.PERFECT:
            return KnownPositions
        case PriorMode.SIGMA_V | PriorMode.VISUAL_HULL:
            return GaussianOccluders
    raise ParameterError("prior", f"no occlusion model for prior mode {spec.mode!r}")


def pattern_probability(
    points: np.ndarray,
    seen: np.ndarray,
    cameras: Cameras,
    prior_means: np.ndarray | None = None,
    prior_covs: np.ndarray | None = None,
    diameter: float = 0.0,
    *,
    occlusion: type[OcclusionModel] = GaussianOccluders,
    visibility=None,
    erf: str = "exact",
    span: Span | None = None,
    occlusion_region: str = "rectangle",
) -> np.ndarray:
    """p(η | x) for L points and one occlusion pattern `seen` (N,) bool: (L,).

    `GaussianOccluders` (default): eq. 6's inclusion-exclusion over the cameras with η_i = 0,
    restricted to the cameras whose visibility region contains x (4.3), with the detection
    probabilities p_detect of the camera model (p = 1 gives eq. 6 exactly); without priors, as
    `NoInformation`. A camera that sees the object while x is outside its view gives 0.
    `KnownPositions`: `prior_means` are the exact occluder positions, treated as static.
    `NoInformation`: consistency with static occluders and FOV only. `visibility` is a
    `VisibilityMap`, an (L, N) bool array, or None (FOV and range only); `span` as in
    `camera_table` (mounting heights: people block only the sight lines' low parts)."""
    pts = _points(points)
    seen = np.ascontiguousarray(np.asarray(seen, dtype=np.bool_).reshape(-1))
    if len(seen) != len(cameras):
        raise ParameterError("seen", f"η has {len(seen)} entries for {len(cameras)} cameras")
    if not (isinstance(occlusion, type) and issubclass(occlusion, OcclusionModel)):
        raise ParameterError("occlusion", f"expected an OcclusionModel class, got {occlusion!r}")
    vis = _visible(pts, cameras, visibility)
    opts = dict(
        exact=_exact(erf),
        tail=erf == "tail",
        capsule=_capsule(occlusion_region, camera_table(cameras, span)),
    )
    if prior_means is None:
        means = np.zeros((0, 2))
        model = (
            NoInformation()
            if occlusion is GaussianOccluders
            else occlusion.of_step(means, None, diameter, **opts)
        )
    else:
        model = occlusion.of_step(prior_means, prior_covs, diameter, **opts)
    return np.exp(model.log_pattern(pts, vis, seen, camera_table(cameras, span)))


def measurement_log_likelihood(points: np.ndarray, z: np.ndarray, cameras: Cameras) -> np.ndarray:
    """log f(Z | η, x) of eq. 3: Σ over cameras with finite z_i of log N(z_i; f h/d, σ_v_i(x)²)."""
    pts = _points(points)
    z = np.asarray(z, dtype=np.float64).reshape(-1)
    seen = np.isfinite(z)
    out = np.empty(len(pts))
    kernels.log_measurement(
        pts, np.ascontiguousarray(seen), np.where(seen, z, 0.0), camera_table(cameras), out
    )
    return out


class Likelihood:
    """log f(Z, η | x) for the tracker: one object per (camera set, occluder diameter).

    `erf="fast"` (default) uses the polynomial erf (`"tail"`: accurate in the tails, `"exact"`:
    math.erf); `occlusion_region`: "rectangle" (the paper's A_s(x)) or "capsule"; `zcut` (default kernels.ZCUT) enables dropping
    occluders that cannot reach any line of sight of the cloud (None: keep all); `span` as in
    `camera_table` (None: the 2-D model)."""

    def __init__(
        self,
        cameras: Cameras,
        diameter: float,
        visibility=None,
        *,
        erf: str = "fast",
        zcut: float | None = kernels.ZCUT,
        span: Span | None = None,
        occlusion_region: str = "rectangle",
    ) -> None:
        self.cameras = cameras
        self.diameter = float(diameter)
        self.visibility = visibility
        self.exact = _exact(erf)
        self.tail = erf == "tail"
        self.zcut = zcut
        self.cams = camera_table(cameras, span)
        self.capsule = _capsule(occlusion_region, self.cams)

    def visible(self, points: np.ndarray) -> np.ndarray:
        return _visible(_points(points), self.cameras, self.visibility)

    def occlusion(
        self, model: type[OcclusionModel], means: np.ndarray, covs: np.ndarray | None
    ) -> OcclusionModel:
        """One step's occlusion model of kind `model` with this likelihood's D, erf and zcut."""
        return model.of_step(
            means,
            covs,
            self.diameter,
            exact=self.exact,
            zcut=self.zcut,
            tail=self.tail,
            capsule=self.capsule,
        )

    def log_likelihood(
        self,
        points: np.ndarray,
        z: np.ndarray,
        occlusion: OcclusionModel,
        visible: np.ndarray | None = None,
    ) -> np.ndarray:
        """(L,) log f(Z, η | x_ℓ); -inf where η is impossible at x_ℓ."""
        pts = _points(points)
        z = np.asarray(z, dtype=np.float64).reshape(-1)
        seen = np.ascontiguousarray(np.isfinite(z))
        vis = self.visible(pts) if visible is None else np.ascontiguousarray(visible, dtype=bool)
        logp = occlusion.log_pattern(pts, vis, seen, self.cams)
        if seen.any():
            meas = np.empty(len(pts))
            kernels.log_measurement(pts, seen, np.where(seen, z, 0.0), self.cams, meas)
            logp += meas
        return logp
