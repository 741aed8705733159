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

from occplan.compiled import njit
from occplan.errors import ParameterError
from occplan.model.scene import Scene
from occplan.model.world import WorldTrace
from occplan.prior_spec import PriorMode, PriorSpec
from occplan.priors.hull_run import hull_run
from occplan.priors.occluder_priors import OccluderPriors, rmse_max
from occplan.priors.scanline import ScanLines, scan_geometry, trace_scan_lines
from occplan.priors.visual_hull import HullGrid, HullSettings, hull_grid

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
    the object's parts. The hull of every step is built in one compiled pass (`hull_run`)."""
    t0 = time.perf_counter()
    t_count = scan_lines.n_steps
    settings = grid.settings
    run = hull_run(grid, scan_lines, diameter, occluder_positions, object_positions)
    extra = (settings.size_sigma * diameter) ** 2 * np.eye(2)
    starts = run.starts
    n_kept = np.diff(starts)
    step_of = np.repeat(np.arange(t_count), n_kept)
    cov = run.cov + extra
    reps = np.ones(len(run.area), dtype=np.int64)
    if settings.count == "area" and crowd:
        sums = np.ones(t_count)
        for t in np.flatnonzero(n_kept):  # the per-step sum as numpy sums it (pairwise)
            sums[t] = run.area[starts[t] : starts[t + 1]].sum()
        reps = np.maximum(1, np.rint(crowd * run.area / sums[step_of])).astype(np.int64)
    n_hull = np.bincount(step_of, weights=reps, minlength=t_count).astype(np.int64)
    n_gauss = n_hull + settings.catch_all
    k_max = int(n_gauss.max()) if t_count else 0
    out_m = np.zeros((t_count, k_max, 2))
    out_c = np.tile(np.eye(2), (t_count, k_max, 1, 1))
    slot = np.arange(k_max)[None, :]
    valid = slot < n_gauss[:, None]
    from_hull = slot < n_hull[:, None]
    row = np.repeat(np.arange(len(reps)), reps)
    row_step = step_of[row]
    first_row = np.concatenate(([0], np.cumsum(n_hull)[:-1]))
    pos = np.arange(len(row)) - first_row[row_step]
    out_m[row_step, pos] = run.centroid[row]
    out_c[row_step, pos] = cov[row]
    catch = valid & ~from_hull
    out_m[catch] = grid.floor_mean
    out_c[catch] = grid.floor_cov
    st = HullStats(
        steps=t_count,
        parts=int(run.n_parts.sum()),
        priors=int(n_kept.sum()),
        gaussians=int(n_gauss.sum()),
        seconds=time.perf_counter() - t0,
    )
    if occluder_positions is not None:
        st.phantoms = int(run.phantoms.sum())
        st.object_parts = run.object_parts
        st.missed = run.missed
        st.people = run.people
        st.merged = run.merged
    st.per_step = {
        "priors": n_kept.astype(np.int32),
        "phantoms": run.phantoms.astype(np.int32),
    }
    return HullPriors(out_m, out_c, valid, st, from_hull)


@njit(cache=True)
def _nearest_d2(occ, means, valid):
    """(T, M) squared distance from each person to the nearest valid prior mean (inf: none)."""
    t_count, m_count = occ.shape[0], occ.shape[1]
    out = np.full((t_count, m_count), np.inf)
    for t in range(t_count):
        for p in range(m_count):
            best = np.inf
            for k in range(means.shape[1]):
                if valid[t, k]:
                    dx = occ[t, p, 0] - means[t, k, 0]
                    dy = occ[t, p, 1] - means[t, k, 1]
                    best = min(best, dx * dx + dy * dy)
            out[t, p] = best
    return out


def nearest_prior_rmse(
    means: np.ndarray, valid: np.ndarray, occluder_positions: np.ndarray, fallback: np.ndarray
) -> float:
    """RMSE over person-steps of the distance from each person to the nearest valid prior mean
    (to `fallback`, the room centre, at steps without any prior): RMSE_occ for priors with K != M."""
    occ = np.asarray(occluder_positions, dtype=float)
    best = _nearest_d2(np.ascontiguousarray(occ), np.ascontiguousarray(means, dtype=float), valid)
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
        cams = scene.cameras
        geometry = scan_geometry(room, cams, scene.visibility if cams.has_height else None)
        grid = hull_grid(room, cams, trace.diameter, settings, geometry=geometry)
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
