"""What one run reports beside RMSE_tr (issue 14, docs/metrics.md): the 95th-percentile error, the
track-loss rate, the filter's consistency (ANEES) and, per zone of the room, RMSE, P95 and the DORI
probability.

All of them are functions of (room, cameras, world trace, track result), vectorised over steps and
cameras; none draws a random number, so RMSE_tr and every number the paper's rooms gave before are
untouched.

- per-step error e_t = ||x̂(t) - x(t)|| (2-D, the same as RMSE_tr's);
- `p95_error`: `np.percentile(e, 95)` with numpy's default linear interpolation between order
  statistics (method "linear", type 7 of Hyndman and Fan);
- `track_loss`: share of steps with e_t > d, d = the room's `requirements.track_loss_distance`,
  else `default_track_loss_distance(crowd.diameter)` (two body widths);
- `anees`: mean over steps of NEES_t = e_t' P_t^-1 e_t / 2, P_t the weighted covariance of the
  posterior particles at step t (the filter records it). A consistent filter gives 1; a step whose
  P_t is degenerate (not finite, or eigenvalue ratio below 1e-12: every particle on one line or
  point) is skipped and counted (`anees_skipped`). `anees_bounds` gives the chi-square interval;
- zones: over the steps whose true position lies inside the zone (`shapely.contains_xy`), RMSE and
  P95 of e_t, and `dori_probability`, the share of those steps in which at least one camera has the
  person unobstructed (cause SEEN or MISSED: a detector's miss does not block the view; FOV, static
  occluders, walls and people do) at a pixel density of at least the zone's `px_per_m`, density =
  f / slant distance in metres (`occplan.model.requirements.pixel_density`). A zone without a
  density requirement has NaN there; a zone the person never entered has NaN everywhere, 0 steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from scipy.special import chdtri  # chi2.ppf(p, n) = chdtri(n, 1 - p); lighter than scipy.stats

from occplan.model.camera import Cameras
from occplan.model.requirements import METRES_PER_UNIT, default_track_loss_distance
from occplan.model.room import Room
from occplan.model.world import NaNCause, WorldTrace

__all__ = [
    "RunMetrics",
    "anees_bounds",
    "average_nees",
    "nees",
    "p95_error",
    "pixel_densities",
    "position_errors",
    "run_metrics",
    "track_loss",
    "track_loss_distance_of",
    "unobstructed",
    "zone_metrics",
]

#: A covariance whose smaller eigenvalue is below this share of the larger is degenerate.
DEGENERATE_RATIO = 1e-12
#: The NEES dimension: the 2-D position.
DIM = 2


@dataclass(frozen=True)
class RunMetrics:
    """The metrics of one run beside RMSE_tr (fields as in `RunResult`)."""

    p95_error: float
    track_loss: float
    track_loss_distance: float
    anees: float
    anees_skipped: int
    zones: dict[str, dict[str, Any]] = field(default_factory=dict)


def position_errors(estimates: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(T,) 2-D Euclidean error of each step (the error RMSE_tr averages)."""
    est = np.asarray(estimates, dtype=float)
    return np.sqrt(np.sum((est - np.asarray(truth, dtype=float)[: len(est)]) ** 2, axis=1))


def p95_error(errors: np.ndarray) -> float:
    """95th percentile of the per-step errors, numpy's linear interpolation; NaN with no step."""
    e = np.asarray(errors, dtype=float)
    return float(np.percentile(e, 95.0)) if e.size else math.nan


def track_loss_distance_of(room: Room) -> float:
    """The error above which a step counts as a lost track: the room's requirement, else 2 D."""
    d = room.requirements.track_loss_distance
    return float(default_track_loss_distance(room.crowd.diameter) if d is None else d)


def track_loss(errors: np.ndarray, distance: float) -> float:
    """Share of steps whose error exceeds `distance`; NaN with no step."""
    e = np.asarray(errors, dtype=float)
    return float(np.mean(e > distance)) if e.size else math.nan


def nees(error_vectors: np.ndarray, covariances: np.ndarray) -> np.ndarray:
    """(T,) NEES_t = e_t' P_t^-1 e_t / 2 for errors (T, 2) and covariances (T, 2, 2); NaN where
    P_t is degenerate (closed-form 2 x 2 inverse, no per-step solve)."""
    e = np.asarray(error_vectors, dtype=float)
    P = np.asarray(covariances, dtype=float)
    a, b, c = P[:, 0, 0], 0.5 * (P[:, 0, 1] + P[:, 1, 0]), P[:, 1, 1]
    d = a * c - b * b  # determinant
    tr = a + c
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        ok = np.isfinite(d) & np.isfinite(tr) & (tr > 0) & (d > DEGENERATE_RATIO * tr * tr)
        ex, ey = e[:, 0], e[:, 1]
        q = (c * ex * ex - 2.0 * b * ex * ey + a * ey * ey) / d
    return np.where(ok & np.isfinite(q), q / DIM, np.nan)


def average_nees(error_vectors: np.ndarray, covariances: np.ndarray) -> tuple[float, int]:
    """(ANEES over the non-degenerate steps, steps skipped); ANEES is NaN when every step is."""
    n = nees(error_vectors, covariances)
    good = np.isfinite(n)
    skipped = int(n.size - np.count_nonzero(good))
    return (float(np.mean(n[good])) if good.any() else math.nan), skipped


def anees_bounds(runs: int, steps: int, level: float = 0.95, dim: int = DIM) -> tuple[float, float]:
    """Two-sided `level` interval of ANEES for a consistent filter over `runs` x `steps` NEES
    values: dim x R x T x ANEES ~ chi-square with dim x R x T degrees of freedom (Bar-Shalom,
    Li and Kirubarajan 2001, 5.4), so the bounds are chi2.ppf((1 -+ level) / 2, n) / n (by
    scipy.special.chdtri). The steps of one run are correlated, which this count ignores: the band
    is narrower than the truth."""
    n = dim * int(runs) * int(steps)
    if n < 1:
        return (math.nan, math.nan)
    tail = (1.0 - level) / 2.0
    lo, hi = chdtri(n, 1.0 - tail), chdtri(n, tail)
    return float(lo / n), float(hi / n)


def pixel_densities(room: Room, cameras: Cameras, points: np.ndarray) -> np.ndarray:
    """(T, N) pixels per metre at each point from each camera: f / slant distance in metres, the
    slant from the camera's height to the person's head (`room.target_height`; the plan distance
    in a 2-D room), as `occplan.model.requirements.pixel_density`, vectorised."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    plan = np.hypot(
        pts[:, None, 0] - cameras.positions[None, :, 0],
        pts[:, None, 1] - cameras.positions[None, :, 1],
    )
    heights = cameras.heights if cameras.heights is not None else np.zeros(len(cameras))
    rise = heights[None, :] - room.target_height
    metres = np.hypot(plan, rise) * METRES_PER_UNIT[room.units]
    with np.errstate(divide="ignore"):
        return np.where(metres > 0, cameras.focal_px[None, :] / metres, np.inf)


def unobstructed(trace: WorldTrace) -> np.ndarray:
    """(T, N) bool: camera i has the person in view, unblocked by walls, static occluders and
    people (the detector may still miss: SEEN or MISSED)."""
    c = trace.causes
    return (c == NaNCause.SEEN) | (c == NaNCause.MISSED)


def zone_metrics(
    room: Room, cameras: Cameras, trace: WorldTrace, estimates: np.ndarray
) -> dict[str, dict[str, Any]]:
    """{zone name: {rmse, p95, dori_probability, steps}} over the steps the person is in each zone
    of `room.zones` ({} without zones)."""
    if not room.zones:
        return {}
    T = len(estimates)
    truth = np.asarray(trace.object_positions, dtype=float)[:T]
    err = position_errors(estimates, truth)
    view = unobstructed(trace)[:T]
    density: np.ndarray | None = None
    out: dict[str, dict[str, Any]] = {}
    for zone in room.zones:
        inside = np.asarray(shapely.contains_xy(zone.polygon, truth[:, 0], truth[:, 1]), bool)
        n = int(np.count_nonzero(inside))
        e = err[inside]
        px = zone.px_per_m
        dori = math.nan
        if px is not None and n:
            if density is None:
                density = pixel_densities(room, cameras, truth)
            good = view[inside] & (density[inside] >= px)
            dori = float(np.mean(good.any(axis=1))) if good.shape[1] else 0.0
        out[zone.name] = {
            "rmse": float(np.sqrt(np.mean(e**2))) if n else math.nan,
            "p95": p95_error(e),
            "dori_probability": dori,
            "steps": n,
        }
    return out


def run_metrics(
    room: Room,
    cameras: Cameras,
    trace: WorldTrace,
    estimates: np.ndarray,
    covariances: np.ndarray | None,
) -> RunMetrics:
    """Every metric of one run from its trace, the tracker's estimates (T, 2) and posterior
    covariances (T, 2, 2) (None: ANEES NaN, every step skipped)."""
    est = np.asarray(estimates, dtype=float)
    T = len(est)
    vec = est - np.asarray(trace.object_positions, dtype=float)[:T]
    err = np.sqrt(np.sum(vec**2, axis=1))
    dist = track_loss_distance_of(room)
    if covariances is None:
        a, skipped = math.nan, T
    else:
        a, skipped = average_nees(vec, covariances)
    return RunMetrics(
        p95_error=p95_error(err),
        track_loss=track_loss(err, dist),
        track_loss_distance=dist,
        anees=a,
        anees_skipped=skipped,
        zones=zone_metrics(room, cameras, trace, est),
    )
