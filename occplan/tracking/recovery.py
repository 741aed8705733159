"""Recovery of the particle cloud when no particle explains the measurements (docs/tracker.md).

When every particle has zero likelihood (the second-stage weights are all -inf, e.g. the object is
seen where no particle is consistent), the cloud is rebuilt: first locally, by `roughen` (Gordon et
al. 1993): `copies` jittered copies of every particle (half with std 3 b, half 10 b,
b = max(σ_ν, speed / 4)), weighted by the likelihood and resampled, keeping their parents' targets
and speeds; when no copy is consistent either, globally, by `reseed`: importance sampling of the
posterior of the current step alone under a uniform prior on the free floor (also the start).

Both take the step's log-likelihood as a function of the points, `log_likelihood(points)`, and
return None (cloud unchanged) when no candidate is consistent.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from occplan.model.camera import Cameras
from occplan.model.motion import FreeSpace
from occplan.tracking.resampling import Resampler, normalised

__all__ = ["LogLikelihood", "Shadows", "reseed", "roughen", "shadow_wedges"]

LogLikelihood = Callable[[np.ndarray], np.ndarray]


def roughen(
    x: np.ndarray,
    log_likelihood: LogLikelihood,
    space: FreeSpace,
    rng: np.random.Generator,
    resample: Resampler,
    *,
    copies: int,
    base: float,
) -> tuple[np.ndarray, np.ndarray] | None:
    """Local recovery: `copies` jittered copies of each particle of `x` (std 3 `base` and 10 `base`
    alternately), weighted by the likelihood and resampled: (positions (L, 2), parent indices)."""
    if copies < 1:
        return None
    L = len(x)
    idx = np.repeat(np.arange(L), copies)
    scale = np.where(np.arange(L * copies) % 2 == 0, 3.0 * base, 10.0 * base)
    cand = np.ascontiguousarray(x[idx] + scale[:, None] * rng.standard_normal((L * copies, 2)))
    inside = space.contains(cand)
    if not inside.any():
        return None
    cand, idx = cand[inside], idx[inside]
    ll = log_likelihood(cand)
    if not np.isfinite(np.max(ll)):
        return None
    pick = resample(normalised(ll), rng, L)
    return cand[pick].copy(), idx[pick]


def reseed(
    z: np.ndarray,
    cameras: Cameras,
    log_likelihood: LogLikelihood,
    space: FreeSpace,
    rng: np.random.Generator,
    resample: Resampler,
    *,
    n_particles: int,
    candidates: int,
    angle_std: float,
    shadows: Shadows | None = None,
) -> np.ndarray | None:
    """Global recovery and start: `n_particles` positions drawn from the posterior of this step
    alone under a uniform prior on the free floor, by importance sampling `candidates` points.

    Proposal: half uniform on the free floor, half along the bearing lines of the cameras that see
    the object (bearing atan(z/f) + N(0, `angle_std`²), range uniform in [0, room diagonal]);
    weights f(Z, η | x) / proposal density.

    `shadows` (issue 16): (share, wedges) with wedges = `shadow_wedges(...)` of the cameras that
    miss the object; `share` of the candidates are then drawn uniformly in angle and range inside
    those cameras' shadows behind the priors' occluders, and the density is the three-part
    mixture's."""
    n = candidates
    wedges = None
    n_sh = 0
    if shadows is not None and len(shadows[1][0]):
        wedges = shadows[1]
        n_sh = int(round(shadows[0] * n))
    n -= n_sh
    seen = np.isfinite(z)
    idx = np.nonzero(seen)[0]
    area = space.area
    sa = angle_std
    bx0, by0, bx1, by1 = space.bounds
    diag = math.hypot(bx1 - bx0, by1 - by0)
    n_ray = n // 2 if len(idx) else 0
    uni = space.sample(n - n_ray, rng)
    parts = [uni]
    if n_ray:
        which = idx[rng.integers(0, len(idx), n_ray)]
        bearing = (
            cameras.headings[which]
            + np.arctan(z[which] / cameras.focal_px[which])
            + sa * rng.standard_normal(n_ray)
        )
        rr = diag * rng.random(n_ray)
        ray = cameras.positions[which] + rr[:, None] * np.column_stack(
            [np.cos(bearing), np.sin(bearing)]
        )
        parts.append(ray)
    if n_sh:
        parts.append(_draw_wedges(wedges, diag, n_sh, rng))
    cand = np.ascontiguousarray(np.vstack(parts))
    inside = space.contains(cand)
    # proposal density: 0.5 / area (+ 0.5 mean over seen cameras of the ray density)
    dens = np.full(len(cand), (1.0 if not n_ray else 0.5) / area)
    if n_ray:
        acc = np.zeros(len(cand))
        for i in idx:
            rel = cand - cameras.positions[i]
            r = np.maximum(np.hypot(rel[:, 0], rel[:, 1]), 1e-12)
            ang = np.arctan2(rel[:, 1], rel[:, 0])
            mu = cameras.headings[i] + math.atan(z[i] / cameras.focal_px[i])
            dang = (ang - mu + np.pi) % (2 * np.pi) - np.pi
            pa = np.exp(-0.5 * (dang / sa) ** 2) / (math.sqrt(2 * np.pi) * sa)
            acc += pa / (diag * r)
        dens += 0.5 * acc / len(idx)
    if n_sh:
        dens = (n * dens + n_sh * _wedge_density(wedges, diag, cand)) / (n + n_sh)
    ll = np.full(len(cand), -np.inf)
    if inside.any():
        ll[inside] = log_likelihood(cand[inside])
    lw = ll - np.log(dens)
    top = np.max(lw)
    if not np.isfinite(top):
        return None
    w = np.exp(lw - top)
    pick = resample(w / w.sum(), rng, n_particles)
    return cand[pick].copy()


Shadows = tuple[float, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]


def shadow_wedges(
    cameras: np.ndarray, missing: np.ndarray, occluders: np.ndarray, half_d: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The shadows of the cameras that miss: one wedge per (camera j missing, occluder k) from
    c_j, direction θ_jk to o_k, half-angle β = asin(D/2 / r_jk), from r_jk outward: arrays
    (apex (W, 2), θ (W,), β (W,), r (W,))."""
    apex, th, beta, r0 = [], [], [], []
    for j in np.nonzero(missing)[0]:
        rel = occluders - cameras[j]
        r = np.hypot(rel[:, 0], rel[:, 1])
        keep = r > half_d
        apex.append(np.repeat(cameras[j][None], keep.sum(), axis=0))
        th.append(np.arctan2(rel[keep, 1], rel[keep, 0]))
        beta.append(np.arcsin(half_d / r[keep]))
        r0.append(r[keep])
    if not apex:
        return np.zeros((0, 2)), np.zeros(0), np.zeros(0), np.zeros(0)
    return np.vstack(apex), np.concatenate(th), np.concatenate(beta), np.concatenate(r0)


def _draw_wedges(wedges, reach: float, n: int, rng: np.random.Generator) -> np.ndarray:
    """n points: a wedge uniformly, then angle uniform in ±β and range uniform in [r, r + reach]."""
    apex, th, beta, r0 = wedges
    w = rng.integers(0, len(th), n)
    ang = th[w] + beta[w] * (2.0 * rng.random(n) - 1.0)
    rr = r0[w] + reach * rng.random(n)
    return apex[w] + rr[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])


def _wedge_density(wedges, reach: float, points: np.ndarray) -> np.ndarray:
    """The density of `_draw_wedges` at `points`: mean over wedges of 1/(2β reach r) inside."""
    apex, th, beta, r0 = wedges
    acc = np.zeros(len(points))
    for a, t, b, r_lo in zip(apex, th, beta, r0, strict=True):
        rel = points - a
        r = np.hypot(rel[:, 0], rel[:, 1])
        d = (np.arctan2(rel[:, 1], rel[:, 0]) - t + np.pi) % (2 * np.pi) - np.pi
        inside = (np.abs(d) <= b) & (r >= r_lo) & (r <= r_lo + reach)
        acc[inside] += 1.0 / (2.0 * b * reach * r[inside])
    return acc / len(th)
