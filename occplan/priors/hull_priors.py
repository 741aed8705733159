"""Visual-hull occluder priors over a world trace (paper 4.4): the prior mode `visual-hull`.

Each step, the hull's kept parts (`occplan.priors.visual_hull.hull_parts`) become Gaussians (the
part's centroid and second moments plus the person's own size), repeated by the part's share of the
expected crowd, and a diffuse catch-all prior stands for the people the hull missed. With the true
positions, `HullStats` counts phantoms, misses and merges. RMSE_occ of this mode (K need not equal
M) is the distance from each person to the nearest prior fitted to a hull part.

The hull grid depends only on the room, the cameras, D and the settings: `visual_hull_mode` builds
it once per call, or takes one built by the caller (`hull_grid`) to reuse it over several runs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from occplan.errors import ParameterError
from occplan.model.scene import Scene
from occplan.model.world import WorldTrace
from occplan.prior_spec import PriorMode, PriorSpec
from occplan.priors.occluder_priors import OccluderPriors, rmse_max
from occplan.priors.scanline import ScanLines, trace_scan_lines
from occplan.priors.visual_hull import HullGrid, HullParts, HullSettings, hull_grid, hull_parts

__all__ = [
    "HullPriors",
    "HullStats",
    "VisualHullPriors",
    "nearest_prior_rmse",
    "visual_hull_mode",
    "visual_hull_priors",
]


@dataclass
class HullStats:
    """What the hull got right and wrong over a run (counts summed over steps)."""

    steps: int = 0
    parts: int = 0  # parts of the raw hull
    priors: int = 0  # kept parts
    gaussians: int = 0  # Gaussian priors handed to the tracker (parts repeated by their count)
    phantoms: int = 0  # kept parts holding no person's centre
    object_parts: int = 0  # phantoms next to the tracked object (centroid within D of it)
    missed: int = 0  # people whose centre is in no kept part
    people: int = 0  # person-steps
    merged: int = 0  # kept parts holding two or more people
    seconds: float = 0.0  # hull + priors time (scan-line simulation excluded)
    per_step: dict[str, np.ndarray] = field(default_factory=dict)

    def summary(self) -> dict[str, float]:
        s = max(self.steps, 1)
        return {
            "steps": self.steps,
            "priors_per_step": self.priors / s,
            "gaussians_per_step": self.gaussians / s,
            "phantoms_per_step": self.phantoms / s,
            "phantom_share": self.phantoms / max(self.priors, 1),
            "object_parts_per_step": self.object_parts / s,
            "missed_share": self.missed / max(self.people, 1),
            "merged_per_step": self.merged / s,
            "ms_per_step": 1e3 * self.seconds / s,
        }


@dataclass(frozen=True, eq=False)
class HullPriors:
    """Gaussian priors from the hull, padded to K_max per step (K need not equal M)."""

    means: np.ndarray  # (T, K, 2)
    covs: np.ndarray  # (T, K, 2, 2)
    valid: np.ndarray  # (T, K) bool
    stats: HullStats
    from_hull: np.ndarray  # (T, K) bool: valid and fitted to a hull part (not a catch-all prior)


def _count_truth(grid: HullGrid, parts: HullParts, people, obj, diameter: float, st) -> int:
    kept_label = np.concatenate(([False], parts.kept))
    flat = parts.labels.ravel()
    idx = grid.cell_of(people)
    lab = np.where(idx >= 0, flat[np.maximum(idx, 0)], 0)
    lab = np.where(kept_label[lab], lab, 0)
    k = len(parts)
    holds = np.bincount(lab[lab > 0] - 1, minlength=k)
    st.people += int(np.isfinite(people).all(axis=1).sum())
    st.missed += int((lab == 0).sum())
    phantom = parts.kept & (holds == 0)
    st.phantoms += int(phantom.sum())
    st.merged += int((parts.kept & (holds >= 2)).sum())
    if np.isfinite(obj).all():
        near = np.linalg.norm(parts.centroid - obj.reshape(1, 2), axis=1) < diameter
        st.object_parts += int((phantom & near).sum())
    return int(phantom.sum())


def visual_hull_priors(
    grid: HullGrid,
    scan_lines: ScanLines,
    diameter: float,
    *,
    crowd: int | None = None,
    occluder_positions: np.ndarray | None = None,
    object_positions: np.ndarray | None = None,
) -> HullPriors:
    """Gaussian priors (centroid, second moments + (size_sigma D)² I) of the kept parts, every step.

    With `settings.count == "area"` and the expected crowd size `crowd` (M) given, part k stands for
    n_k = max(1, round(M area_k / Σ area)) people (people spread evenly over the hull): its Gaussian
    is repeated n_k times. With the true positions given, `stats` counts phantoms, missed people and
    the object's parts."""
    t_count = scan_lines.n_steps
    means: list[np.ndarray] = []
    covs: list[np.ndarray] = []
    st = HullStats()
    phantoms = np.zeros(t_count, dtype=np.int32)
    n_priors = np.zeros(t_count, dtype=np.int32)
    prev = None
    settings = grid.settings
    extra = (settings.size_sigma * diameter) ** 2 * np.eye(2)
    for t in range(t_count):
        t0 = time.perf_counter()
        parts = hull_parts(grid, scan_lines.people(t), diameter, scan_lines.object(t), prev)
        prev = parts.kept_mask() if settings.support == "persistent" else None
        mk, ck = parts.centroid[parts.kept], parts.cov[parts.kept] + extra
        if settings.count == "area" and crowd and len(mk):
            a = parts.area[parts.kept]
            reps = np.maximum(1, np.rint(crowd * a / a.sum())).astype(np.int64)
            mk, ck = np.repeat(mk, reps, axis=0), np.repeat(ck, reps, axis=0)
        if settings.catch_all:
            mk = np.vstack([mk, np.repeat(grid.floor_mean[None], settings.catch_all, axis=0)])
            ck = np.concatenate([ck, np.repeat(grid.floor_cov[None], settings.catch_all, axis=0)])
        means.append(mk)
        covs.append(ck)
        st.gaussians += len(mk)
        st.seconds += time.perf_counter() - t0
        st.parts += len(parts)
        st.priors += int(parts.kept.sum())
        n_priors[t] = int(parts.kept.sum())
        if occluder_positions is not None:
            obj = (
                object_positions[t : t + 1]
                if object_positions is not None
                else np.full((1, 2), np.nan)
            )
            phantoms[t] = _count_truth(grid, parts, occluder_positions[t], obj, diameter, st)
    st.steps = t_count
    st.per_step = {"priors": n_priors, "phantoms": phantoms}
    k_max = max((len(m) for m in means), default=0)
    out_m = np.zeros((t_count, k_max, 2))
    out_c = np.tile(np.eye(2), (t_count, k_max, 1, 1))
    valid = np.zeros((t_count, k_max), dtype=bool)
    from_hull = np.zeros((t_count, k_max), dtype=bool)
    for t, (m, c) in enumerate(zip(means, covs, strict=True)):
        out_m[t, : len(m)] = m
        out_c[t, : len(c)] = c
        valid[t, : len(m)] = True
        from_hull[t, : len(m) - settings.catch_all] = True
    return HullPriors(out_m, out_c, valid, st, from_hull)


def nearest_prior_rmse(
    means: np.ndarray, valid: np.ndarray, occluder_positions: np.ndarray, fallback: np.ndarray
) -> float:
    """RMSE over person-steps of the distance from each person to the nearest valid prior mean
    (to `fallback`, the room centre, at steps without any prior): RMSE_occ for priors with K != M."""
    occ = np.asarray(occluder_positions, dtype=float)
    d2 = ((occ[:, :, None, :] - means[:, None, :, :]) ** 2).sum(-1)  # (T, M, K)
    d2 = np.where(valid[:, None, :], d2, np.inf)
    best = d2.min(axis=2) if d2.shape[2] else np.full(occ.shape[:2], np.inf)
    fb = ((occ - np.asarray(fallback)) ** 2).sum(-1)
    best = np.where(np.isfinite(best), best, fb)
    ok = np.isfinite(occ).all(-1)
    return float(np.sqrt(best[ok].mean())) if ok.any() else 0.0


@dataclass(frozen=True, eq=False)
class VisualHullPriors(OccluderPriors):
    """`OccluderPriors` of the visual-hull mode, with the hull's phantom statistics."""

    stats: dict[str, float] = field(default_factory=dict)


def visual_hull_mode(
    trace: WorldTrace,
    scene: Scene,
    settings: HullSettings = HullSettings(),
    *,
    grid: HullGrid | None = None,
) -> VisualHullPriors:
    """Visual-hull priors for a world trace: its cameras' simulated scan lines (stream "scanline"
    of the trace's seed) -> hull -> Gaussian priors. `scene`: the trace's room and cameras;
    `grid`: a `hull_grid` of them for the trace's D and `settings` (built here when not given).
    `stats` holds `HullStats.summary()` plus `scan_ms_per_step` (the camera nodes' share)."""
    if tuple(scene.cameras.ids) != tuple(trace.camera_ids):
        raise ParameterError("scene", "the scene's cameras are not the trace's")
    room = scene.room
    if grid is None:
        grid = hull_grid(room, scene.cameras, trace.diameter, settings)
    elif grid.settings != settings or tuple(grid.geometry.cameras.ids) != tuple(trace.camera_ids):
        raise ParameterError("grid", "the hull grid was built for other cameras or settings")
    t0 = time.perf_counter()
    lines = trace_scan_lines(trace, room, grid.geometry)
    scan_s = time.perf_counter() - t0
    hp = visual_hull_priors(
        grid,
        lines,
        trace.diameter,
        crowd=trace.n_occluders,
        occluder_positions=trace.occluder_positions,
        object_positions=trace.object_positions,
    )
    stats = hp.stats.summary()
    stats["scan_ms_per_step"] = 1e3 * scan_s / max(trace.steps, 1)
    return VisualHullPriors(
        spec=PriorSpec(PriorMode.VISUAL_HULL),
        means=hp.means,
        covs=hp.covs,
        valid=hp.valid,
        rmse_occ=nearest_prior_rmse(
            hp.means, hp.from_hull, trace.occluder_positions, room.free_centroid
        ),
        rmse_max=rmse_max(trace, room),
        stats=stats,
    )
