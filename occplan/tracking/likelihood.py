"""The tracker's likelihood f(Z, η | x) = p(η | x) f(Z | η, x) (paper eqs. 3-6, section 4.3).

Public pieces, each vectorised over L points (the compiled loops are in `occplan.tracking.kernels`):

- `occlusion_probability`   q_s^m(x), eq. 4: P(occluder m hides x from camera s), (L, N, K).
- `all_clear_probability`   p_S^mv(x), eq. 5: P(every camera of S sees x), moving occluders only.
- `pattern_probability`     p(η | x): eq. 6's recursion restricted by the partitioning of 4.3, or
                            the two extremes of section 5 (`perfect`, `none`).
- `measurement_log_likelihood`  log f(Z | η, x), eq. 3's Gaussian product with σ_v of eq. 2.
- `Likelihood`              all of it for the tracker: log f(Z, η | x) for L particles at once.

Conventions. η is derived from the measurements, η_i = 1 where z_i is finite (the cluster head
derives η from Z). "Camera i sees x" (the visibility region of 4.3) means through static occluders,
walls, FOV and range: `VisibilityMap.sees`; without a visibility map only FOV and range count.
Occluder priors are Gaussians (μ_m, Σ_m); Σ_m's eigenvalues are floored at (`SIGMA_FLOOR` D)² so
that a perfect-looking prior (Σ = 0) is the limit of eq. 4 (the indicator of the rectangle).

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

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from occplan.errors import InputError
from occplan.model.camera import Cameras, in_field_of_view
from occplan.tracking import kernels

SIGMA_FLOOR = 1e-6  # x D: smallest prior standard deviation used in eq. 4
KINDS = ("gaussian", "perfect", "none")


def camera_table(cameras: Cameras) -> np.ndarray:
    """(N, 9) float array of the camera fields the kernels read (columns: kernels.CX..PDET)."""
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
    det: np.ndarray  # (K,) from the eigenvalues
    sigma_major: np.ndarray  # (K,) sqrt of the larger eigenvalue (the paper's σ_m)
    sqrt_alpha: np.ndarray  # (K,) sqrt(α), α = ratio of the eigenvalues >= 1
    iso: np.ndarray  # (K,) bool

    @classmethod
    def build(cls, means: np.ndarray, covs: np.ndarray, diameter: float) -> GaussianPriors:
        mu = np.ascontiguousarray(np.asarray(means, dtype=np.float64).reshape(-1, 2))
        cv = np.asarray(covs, dtype=np.float64).reshape(-1, 2, 2)
        if len(mu) != len(cv):
            raise InputError(f"{len(mu)} prior means but {len(cv)} covariances")
        if not (np.all(np.isfinite(mu)) and np.all(np.isfinite(cv))):
            raise InputError("occluder priors must be finite")
        cv = 0.5 * (cv + np.swapaxes(cv, 1, 2))
        lam, vec = np.linalg.eigh(cv)  # ascending
        floor = (SIGMA_FLOOR * max(float(diameter), 1e-12)) ** 2
        lam = np.maximum(lam, floor)
        iso = lam[:, 1] - lam[:, 0] <= ISO_RTOL * lam[:, 1]
        lam[iso] = lam[iso].mean(axis=1, keepdims=True)
        cv = np.einsum("kij,kj,klj->kil", vec, lam, vec)
        cv[iso] = lam[iso, :1, None] * np.eye(2)
        return cls(
            means=mu,
            covs=np.ascontiguousarray(cv),
            det=lam[:, 0] * lam[:, 1],
            sigma_major=np.sqrt(lam[:, 1]),
            sqrt_alpha=np.sqrt(lam[:, 1] / lam[:, 0]),
            iso=iso,
        )

    def __len__(self) -> int:
        return len(self.means)

    def tables(self, cams: np.ndarray, active: np.ndarray | None = None) -> tuple:
        """(kernel tables, order) for the active occluders (default all); see kernels.prior_tables."""
        idx = np.arange(len(self)) if active is None else active
        return kernels.prior_tables(
            cams, self.means, self.covs, self.det, self.iso, np.ascontiguousarray(idx)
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
        raise InputError(
            f"visibility has shape {vis.shape}, expected {(len(points), len(cameras))}"
        )
    return vis


def _exact(erf: str) -> bool:
    if erf not in ("exact", "fast"):
        raise InputError(f"erf must be 'exact' or 'fast', got {erf!r}")
    return erf == "exact"


def occlusion_probability(
    points: np.ndarray,
    cameras: Cameras,
    prior_means: np.ndarray,
    prior_covs: np.ndarray,
    diameter: float,
    *,
    erf: str = "exact",
) -> np.ndarray:
    """q_s^m(x) of eq. 4 for L points, N cameras and K occluder priors: (L, N, K).

    The probability that occluder m's centre lies in the rectangle A_s(x) of width D from camera s
    to x, in the erf form of the paper (small-D approximation (b)). `erf="fast"` uses the tracker's
    polynomial erf (error <= 3e-7)."""
    pts = _points(points)
    pri = GaussianPriors.build(prior_means, prior_covs, diameter)
    cams = camera_table(cameras)
    if len(pri) == 0:
        return np.zeros((len(pts), len(cameras), 0))
    tables, order = pri.tables(cams)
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
) -> np.ndarray:
    """p_S^mv(x) of eq. 5 for the cameras S = `subset` (indices or a bool mask; default all): (L,).

    Π_m max(0, 1 - Σ_{s∈S} q_s^m(x)), clamped at 0 where approximation (d) overshoots."""
    q = occlusion_probability(points, cameras, prior_means, prior_covs, diameter, erf=erf)
    sel = np.arange(len(cameras)) if subset is None else np.asarray(subset)
    if sel.dtype == bool:
        sel = np.nonzero(sel)[0]
    return np.prod(np.clip(1.0 - q[:, sel, :].sum(axis=1), 0.0, None), axis=1)


def _log_pattern(
    pts: np.ndarray,
    vis: np.ndarray,
    seen: np.ndarray,
    cams: np.ndarray,
    kind: str,
    priors: GaussianPriors | None,
    diameter: float,
    exact: bool,
    zcut: float | None,
) -> np.ndarray:
    out = np.empty(len(pts))
    half_d = 0.5 * float(diameter)
    if kind == "none" or (kind == "gaussian" and priors is None):
        kernels.log_pattern_none(pts, vis, seen, cams, out)
    elif kind == "perfect":
        occ = np.zeros((0, 2)) if priors is None else priors.means
        kernels.log_pattern_perfect(pts, vis, seen, cams, occ, half_d, out)
    elif kind == "gaussian":
        active = None
        if zcut is not None and len(priors):
            active = kernels.active_occluders(
                pts, vis, cams, priors.means, priors.sigma_major, priors.sqrt_alpha, half_d, zcut
            )
        tables, _ = priors.tables(cams, active)
        kernels.log_pattern_gaussian(pts, vis, seen, cams, tables, half_d, exact, out)
    else:
        raise InputError(f"unknown prior kind {kind!r} (expected one of {', '.join(KINDS)})")
    return out


def pattern_probability(
    points: np.ndarray,
    seen: np.ndarray,
    cameras: Cameras,
    prior_means: np.ndarray | None = None,
    prior_covs: np.ndarray | None = None,
    diameter: float = 0.0,
    *,
    kind: str = "gaussian",
    visibility=None,
    erf: str = "exact",
) -> np.ndarray:
    """p(η | x) for L points and one occlusion pattern `seen` (N,) bool: (L,).

    kind "gaussian": eq. 6's inclusion-exclusion over the cameras with η_i = 0, restricted to the
    cameras whose visibility region contains x (4.3), with the detection probabilities p_detect of
    the camera model (p = 1 gives eq. 6 exactly). A camera that sees the object while x is outside
    its view gives 0. kind "perfect": `prior_means` are the exact occluder positions, treated as
    static. kind "none": consistency with static occluders and FOV only. `visibility` is a
    `VisibilityMap`, an (L, N) bool array, or None (FOV and range only)."""
    pts = _points(points)
    seen = np.ascontiguousarray(np.asarray(seen, dtype=np.bool_).reshape(-1))
    if len(seen) != len(cameras):
        raise InputError(f"η has {len(seen)} entries for {len(cameras)} cameras")
    vis = _visible(pts, cameras, visibility)
    priors = None
    if kind in ("gaussian", "perfect") and prior_means is not None:
        if kind == "perfect":
            priors = GaussianPriors.build(
                prior_means, np.zeros((len(np.reshape(prior_means, (-1, 2))), 2, 2)), diameter
            )
        else:
            priors = GaussianPriors.build(prior_means, prior_covs, diameter)
    logp = _log_pattern(
        pts, vis, seen, camera_table(cameras), kind, priors, diameter, _exact(erf), None
    )
    return np.exp(logp)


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

    `erf="fast"` (default) uses the polynomial erf; `zcut` (default kernels.ZCUT) enables dropping
    occluders that cannot reach any line of sight of the cloud (None: keep all)."""

    def __init__(
        self,
        cameras: Cameras,
        diameter: float,
        visibility=None,
        *,
        erf: str = "fast",
        zcut: float | None = kernels.ZCUT,
    ) -> None:
        self.cameras = cameras
        self.diameter = float(diameter)
        self.visibility = visibility
        self.exact = _exact(erf)
        self.zcut = zcut
        self.cams = camera_table(cameras)

    def visible(self, points: np.ndarray) -> np.ndarray:
        return _visible(_points(points), self.cameras, self.visibility)

    def log_likelihood(
        self,
        points: np.ndarray,
        z: np.ndarray,
        kind: str,
        priors: GaussianPriors | None,
        visible: np.ndarray | None = None,
    ) -> np.ndarray:
        """(L,) log f(Z, η | x_ℓ); -inf where η is impossible at x_ℓ."""
        pts = _points(points)
        z = np.asarray(z, dtype=np.float64).reshape(-1)
        seen = np.ascontiguousarray(np.isfinite(z))
        vis = self.visible(pts) if visible is None else np.ascontiguousarray(visible, dtype=bool)
        logp = _log_pattern(
            pts, vis, seen, self.cams, kind, priors, self.diameter, self.exact, self.zcut
        )
        if seen.any():
            meas = np.empty(len(pts))
            kernels.log_measurement(pts, seen, np.where(seen, z, 0.0), self.cams, meas)
            logp += meas
        return logp
