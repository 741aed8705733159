"""The cluster head's visual hull (paper 4.4, Fig. 7): scan lines -> cones -> hull polygons -> priors.

Each camera's blobs back-project to cones (wedges inside the floor that camera sees). The visual hull
(VH) is the intersection, over cameras, of (the union of that camera's cones) ∪ (the floor it cannot
see): every place no camera can prove empty. It bounds occupancy from above; its connected parts
become occluder priors, a Gaussian fitted to the part's centroid and second moments, or a uniform
distribution over the part (then q_s^m(x) of eq. 4 is `occlusion_probability_uniform`).

Two implementations of the same hull:

- `HullGrid` (the fast path used for priors): the free floor on a grid of cells (default D/6); a cell
  is in the hull when every camera that can see the cell's centre has a people column within
  ±`margin_sigmas` σ_v (eq. 2) of the column the centre projects to. Components by
  `scipy.ndimage.label`, moments in a compiled pass.
- `visual_hull_polygons` (exact, shapely): wedges, unions and intersections of polygons, for plots,
  for the uniform prior and as the reference the grid is tested against.

Phantoms (parts holding nobody) and the object's own blob (paper 4.4, last paragraph):

- the object's columns (the node labels them, `occplan.priors.scanline`) are empty up to the far side of the
  object's own hull, which is removed (`object_blob = "depth"`; also "carve" and "unknown");
- parts smaller than `min_area_fraction` x the footprint π D²/4 cannot hold a person: dropped;
- support (after Yang et al., ICCV 2003, the paper's [24]): a part is *certain* when some camera has
  a blob whose cone meets no other part (that blob needs somebody, and only this part can hold him);
  a part is kept when it is certain now or overlaps a part kept at the previous step (persistence);
  at the first step every large part is kept.

Priors: each kept part's Gaussian is repeated by its share (by area) of the expected crowd M, and one
diffuse catch-all prior stands for the people the hull missed. docs/visual-hull.md explains each
choice with the measurement behind it.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely
from numba import njit
from scipy import ndimage

from occplan.model.camera import Cameras, camera_frame, measurement_std
from occplan.model.room import Room
from occplan.model.visibility import build_visibility
from occplan.model.world import WorldTrace
from occplan.priors.produce import OccluderPriors, PriorSpec, register_prior_mode, rmse_max
from occplan.priors.scanline import (
    ScanGeometry,
    ScanLines,
    find_blobs,
    scan_geometry,
    trace_scan_lines,
)

# ---------------------------------------------------------------------------------------------
# Settings
# ---------------------------------------------------------------------------------------------


OBJECT_BLOB_MODES = ("depth", "carve", "unknown")


@dataclass(frozen=True)
class HullSettings:
    """How scan lines become priors. Defaults are chosen and explained in docs/visual-hull.md."""

    cell: float | None = None  # grid cell size; None: D / 6
    max_cells: int = 400_000  # coarser cells in large rooms, so a step stays cheap
    margin_sigmas: float = 2.0  # cones widened by this many σ_v (eq. 2) at each cell
    object_margin_sigmas: float = 2.0  # the same for the object's own hull
    object_blob: str = "depth"  # "depth", "carve" or "unknown": see the module docstring
    min_area_fraction: float = 0.5  # parts smaller than this x π D²/4 are dropped
    support: str = (
        "persistent"  # "none" (size only), "certain", "persistent" (certain or kept before)
    )
    size_sigma: float = 1.0  # the person's own size: (size_sigma D)² added to both variances
    count: str = "area"  # priors per part: "one", or "area" (the crowd M shared by hull area)
    catch_all: int = 1  # diffuse priors (uniform over the floor, fitted) for people the hull missed

    def __post_init__(self) -> None:
        if self.support not in ("none", "certain", "persistent"):
            raise ValueError(f"support must be none, certain or persistent, not {self.support!r}")
        if self.count not in ("one", "area"):
            raise ValueError(f"count must be one or area, not {self.count!r}")
        if self.object_blob not in OBJECT_BLOB_MODES:
            raise ValueError(
                f"object_blob must be one of {', '.join(OBJECT_BLOB_MODES)}, not {self.object_blob!r}"
            )


# ---------------------------------------------------------------------------------------------
# The grid hull (fast path)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class HullGrid:
    """The free floor as grid cells, with the scan-line columns each camera sees each cell through.

    `columns[c, i]` is the column of camera i whose ray passes closest to cell c's centre (-1 when
    camera i cannot see it); `lo`, `hi` widen it by `margin_sigmas` σ_v_i at the cell (eq. 2).
    Cell-major (C, N) int16 arrays: the kernels loop over cameras innermost."""

    geometry: ScanGeometry
    settings: HullSettings
    origin: np.ndarray  # (2,) lower-left corner of cell (0, 0)
    cell: float
    shape: tuple[int, int]  # (ny, nx)
    cells: np.ndarray  # (C,) flat indices of the free cells
    centres: np.ndarray  # (C, 2)
    columns: np.ndarray  # (C, N) int16
    lo: np.ndarray  # (C, N) int16
    hi: np.ndarray  # (C, N) int16
    distance: np.ndarray  # (C, N) distance from camera i to cell c
    object_lo: np.ndarray  # (C, N) int16: windows for the object's own hull
    object_hi: np.ndarray  # (C, N) int16
    floor_mean: np.ndarray  # (2,) mean of a point uniform over the free floor
    floor_cov: np.ndarray  # (2, 2) its covariance

    @property
    def cell_area(self) -> float:
        return self.cell * self.cell

    def cell_of(self, points: np.ndarray) -> np.ndarray:
        """Flat grid index of the cell holding each point, -1 outside the grid."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        with np.errstate(invalid="ignore"):
            ij = np.floor((pts - self.origin) / self.cell)
        ny, nx = self.shape
        ok = np.isfinite(ij).all(axis=1)
        ij = np.where(ok[:, None], ij, -1).astype(np.int64)
        ok &= (ij[:, 0] >= 0) & (ij[:, 0] < nx) & (ij[:, 1] >= 0) & (ij[:, 1] < ny)
        return np.where(ok, ij[:, 1] * nx + ij[:, 0], -1)


def hull_grid(
    room: Room,
    cameras: Cameras,
    diameter: float,
    settings: HullSettings = HullSettings(),
    geometry: ScanGeometry | None = None,
) -> HullGrid:
    """The grid of `room`'s free floor for camera set `cameras` (once per room, cameras and D)."""
    geometry = geometry if geometry is not None else scan_geometry(room, cameras)
    minx, miny, maxx, maxy = room.outline.bounds
    cell = settings.cell if settings.cell is not None else diameter / 6.0
    cell = max(cell, float(np.sqrt((maxx - minx) * (maxy - miny) / settings.max_cells)))
    nx = int(np.ceil((maxx - minx) / cell))
    ny = int(np.ceil((maxy - miny) / cell))
    gx = minx + (np.arange(nx) + 0.5) * cell
    gy = miny + (np.arange(ny) + 0.5) * cell
    xx, yy = np.meshgrid(gx, gy)
    free = shapely.contains_xy(room.free_floor, xx, yy).ravel()
    cells = np.flatnonzero(free)
    centres = np.stack([xx.ravel()[cells], yy.ravel()[cells]], axis=1)
    columns = geometry.column_of(centres)  # (C, N)
    lateral, depth = camera_frame(cameras, centres)
    with np.errstate(divide="ignore", invalid="ignore"):
        ucol = (geometry.widths - 1) / 2.0 - cameras.focal_px * lateral / depth
    seen = columns >= 0
    w1 = geometry.widths - 1
    sv = np.nan_to_num(measurement_std(cameras, centres))

    def window(k: float, sign: float) -> np.ndarray:
        return np.where(seen, np.clip(np.rint(np.nan_to_num(ucol + sign * k * sv)), 0, w1), -1)

    lo, hi = window(settings.margin_sigmas, -1.0), window(settings.margin_sigmas, 1.0)
    olo = window(settings.object_margin_sigmas, -1.0)
    ohi = window(settings.object_margin_sigmas, 1.0)

    def arr(a: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(a, dtype=np.int16)

    return HullGrid(
        geometry,
        settings,
        np.array([minx, miny]),
        cell,
        (ny, nx),
        cells,
        centres,
        arr(columns),
        arr(lo),
        arr(hi),
        np.ascontiguousarray(np.hypot(lateral, depth)),
        arr(olo),
        arr(ohi),
        centres.mean(axis=0),
        np.cov(centres.T, bias=True) + cell**2 / 12.0 * np.eye(2),
    )


@njit(cache=True)
def _occupancy(lo, hi, olo, ohi, dist, pcs, ocs, obj_cams, mode):
    """Hull cells (C,) bool. Per camera a cell is ruled out when the camera sees it (lo >= 0) and
    its column window [lo, hi] holds no people column and, for object columns, the cell is nearer
    the camera than the object's far side (mode 0 "depth": the farthest cell of the object's own
    hull; 1 "carve": at any depth; 2 "unknown": never). Cells of the object's own hull (every camera that sees the
    object sees the cell in its object window; at least two such cameras) are left out."""
    c_count, n = lo.shape
    n_obj = 0
    for i in range(n):
        if obj_cams[i]:
            n_obj += 1
    own = np.zeros(c_count, dtype=np.bool_)
    reach = np.full(n, np.inf)  # how far each camera's object columns are known empty
    if mode == 2:
        reach[:] = 0.0
    if n_obj >= 2:
        far = np.full(n, -np.inf)
        for c in range(c_count):
            o = True
            for i in range(n):
                if obj_cams[i]:
                    a = olo[c, i]
                    if a < 0 or ocs[i, ohi[c, i] + 1] - ocs[i, a] == 0:
                        o = False
                        break
            if o:
                own[c] = True
                for i in range(n):
                    if obj_cams[i] and dist[c, i] > far[i]:
                        far[i] = dist[c, i]
        if mode == 0:
            for i in range(n):
                if obj_cams[i] and np.isfinite(far[i]):
                    reach[i] = far[i]
    out = np.empty(c_count, dtype=np.bool_)
    for c in range(c_count):
        inside = not own[c]
        if inside:
            for i in range(n):
                a = lo[c, i]
                if a < 0:
                    continue
                b = hi[c, i] + 1
                if pcs[i, b] - pcs[i, a] > 0:
                    continue
                if ocs[i, b] - ocs[i, a] > 0 and dist[c, i] >= reach[i]:
                    continue
                inside = False
                break
        out[c] = inside
    return out


def _prefix(mask: np.ndarray) -> np.ndarray:
    out = np.zeros((mask.shape[0], mask.shape[1] + 1), dtype=np.int32)
    np.cumsum(mask, axis=1, out=out[:, 1:])
    return out


def hull_occupancy(
    grid: HullGrid, people: np.ndarray, object_columns: np.ndarray | None = None
) -> np.ndarray:
    """(ny, nx) bool grid of the visual hull for one step's scan lines.

    `people` (N, W_max) bool: foreground without the object's columns; `object_columns` (N, W_max):
    the object's own blob (None: no object). How the object's blob is handled: `settings.object_blob`."""
    people = np.asarray(people, dtype=bool)
    obj = np.zeros_like(people) if object_columns is None else np.asarray(object_columns, bool)
    occ = np.zeros(grid.shape[0] * grid.shape[1], dtype=bool)
    occ[grid.cells] = _occupancy(
        grid.lo,
        grid.hi,
        grid.object_lo,
        grid.object_hi,
        grid.distance,
        _prefix(people),
        _prefix(obj),
        obj.any(axis=1),
        OBJECT_BLOB_MODES.index(grid.settings.object_blob),
    )
    return occ.reshape(grid.shape)


@dataclass(frozen=True, eq=False)
class HullParts:
    """The connected parts of one step's hull, with their moments and the phantom rules' verdicts."""

    labels: np.ndarray  # (ny, nx) int32, 0 outside the hull, part k has label k + 1
    area: np.ndarray  # (K,)
    centroid: np.ndarray  # (K, 2)
    cov: np.ndarray  # (K, 2, 2) second central moments of the part (uniform density)
    big: np.ndarray  # (K,) bool: large enough to hold a person
    certain: np.ndarray  # (K,) bool: some blob's cone meets only this part
    kept: np.ndarray  # (K,) bool: becomes a prior

    def __len__(self) -> int:
        return len(self.area)

    def kept_mask(self) -> np.ndarray:
        """(ny, nx) bool: the cells of kept parts."""
        keep = np.concatenate(([False], self.kept))
        return keep[self.labels]


def _blob_ids(foreground: np.ndarray) -> np.ndarray:
    """(N, W) int: a distinct id per blob over all cameras, -1 on background."""
    fg = np.asarray(foreground, dtype=bool)
    starts = fg & ~np.concatenate([np.zeros((fg.shape[0], 1), dtype=bool), fg[:, :-1]], axis=1)
    ids = np.cumsum(starts.ravel()).reshape(fg.shape) - 1
    return np.where(fg, ids, -1)


_FOUR = ndimage.generate_binary_structure(2, 1)  # parts are 4-connected


@njit(cache=True)
def _moments(part_of_cell, centres, k):
    """Cell count (K,), mean (K, 2) and central second moments (K, 2, 2) of each part's cell centres."""
    acc = np.zeros((k, 6))
    for c in range(part_of_cell.shape[0]):
        j = part_of_cell[c] - 1
        if j < 0:
            continue
        x = centres[c, 0]
        y = centres[c, 1]
        acc[j, 0] += 1.0
        acc[j, 1] += x
        acc[j, 2] += y
        acc[j, 3] += x * x
        acc[j, 4] += y * y
        acc[j, 5] += x * y
    count = acc[:, 0]
    mean = np.zeros((k, 2))
    cov = np.zeros((k, 2, 2))
    for j in range(k):
        if count[j] > 0:
            mx = acc[j, 1] / count[j]
            my = acc[j, 2] / count[j]
            mean[j, 0] = mx
            mean[j, 1] = my
            cov[j, 0, 0] = max(acc[j, 3] / count[j] - mx * mx, 0.0)
            cov[j, 1, 1] = max(acc[j, 4] / count[j] - my * my, 0.0)
            cov[j, 0, 1] = acc[j, 5] / count[j] - mx * my
            cov[j, 1, 0] = cov[j, 0, 1]
    return count, mean, cov


@njit(cache=True)
def _certain(part_of_cell, big, columns, blob_ids):
    """(K,) bool: part k is the only big part some blob's cone (centre columns) meets.
    `part_of_cell` (C,) holds label k + 1 (0 outside the hull)."""
    c_count, n = columns.shape
    n_blobs = blob_ids.max() + 1
    first = np.full(max(n_blobs, 1), -1, dtype=np.int64)
    many = np.zeros(max(n_blobs, 1), dtype=np.bool_)
    for c in range(c_count):
        k = part_of_cell[c] - 1
        if k < 0 or not big[k]:
            continue
        for i in range(n):
            u = columns[c, i]
            if u < 0:
                continue
            b = blob_ids[i, u]
            if b < 0:
                continue
            if first[b] < 0:
                first[b] = k
            elif first[b] != k:
                many[b] = True
    out = np.zeros(big.shape[0], dtype=np.bool_)
    for b in range(n_blobs):
        if first[b] >= 0 and not many[b]:
            out[first[b]] = True
    return out


def hull_parts(
    grid: HullGrid,
    people: np.ndarray,
    diameter: float,
    object_columns: np.ndarray | None = None,
    previous_kept: np.ndarray | None = None,
) -> HullParts:
    """Label the hull's parts, fit moments and apply the phantom rules (module docstring).

    `previous_kept` (ny, nx) bool: the kept cells of the previous step (for `support="persistent"`)."""
    settings = grid.settings
    occ = hull_occupancy(grid, people, object_columns)
    foreground = np.asarray(people, dtype=bool)
    labels, k = ndimage.label(occ, structure=_FOUR)
    in_hull = labels.ravel()[grid.cells]
    count, mean, cov = _moments(in_hull, grid.centres, k)
    cov[:, 0, 0] += grid.cell**2 / 12.0  # each cell's own spread (uniform over the cell)
    cov[:, 1, 1] += grid.cell**2 / 12.0
    ca = grid.cell_area
    area = count * ca
    big = area >= settings.min_area_fraction * np.pi * diameter**2 / 4.0

    # certain: a blob whose cone meets exactly one (big) part
    if k and settings.support != "none":
        certain = _certain(in_hull, big, grid.columns, _blob_ids(foreground))
    else:
        certain = np.zeros(k, dtype=bool)
    if settings.support == "none":
        kept = big.copy()
    else:
        kept = big & certain
        if settings.support == "persistent":
            if previous_kept is None:  # no history yet: nothing to reject a part on
                kept = big.copy()
            else:
                persisted = np.bincount(labels[previous_kept & occ], minlength=k + 1)[1:] > 0
                kept |= big & persisted
    return HullParts(labels, area, mean, cov, big, certain, kept)


# ---------------------------------------------------------------------------------------------
# Priors from a world
# ---------------------------------------------------------------------------------------------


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


# ---------------------------------------------------------------------------------------------
# The exact hull (shapely) and polygon moments
# ---------------------------------------------------------------------------------------------


def fan_polygons(geometry: ScanGeometry) -> list[shapely.Geometry]:
    """Each camera's visible floor at column resolution: the fan of its column rays (wall depths)."""
    out = []
    for i in range(len(geometry.cameras)):
        w = int(geometry.widths[i])
        c = geometry.cameras.positions[i]
        ends = c + geometry.wall_depth[i, :w, None] * geometry.ray_dirs[i, :w]
        out.append(shapely.make_valid(shapely.Polygon(np.vstack([c, ends]))))
    return out


def visual_hull_polygons(
    room: Room,
    geometry: ScanGeometry,
    foreground: np.ndarray,
    visible: Sequence[shapely.Geometry] | None = None,
    min_area: float | None = None,
) -> np.ndarray:
    """The visual hull's parts as an array of shapely Polygons (exact, for one step's scan lines).

    `foreground` (N, W_max) bool; `visible[i]` is the floor camera i sees (default: the visibility
    map's visible polygons). Parts smaller than `min_area` (default 1e-6 x the free floor, slivers
    where polygon edges nearly coincide) are left out."""
    if visible is None:
        visible = build_visibility(room, geometry.cameras).visible_polygons
    cams = geometry.cameras
    minx, miny, maxx, maxy = room.outline.bounds
    far = 2.0 * np.hypot(maxx - minx, maxy - miny) + 1.0
    floor = room.free_floor
    hull = floor
    for i in range(len(cams)):
        w = int(geometry.widths[i])
        blobs = find_blobs(np.asarray(foreground[i, :w], dtype=bool))
        centre = (w - 1) / 2.0
        f = cams.focal_px[i]
        # column u spans z in [centre - u - 0.5, centre - u + 0.5]
        a_left = cams.headings[i] + np.arctan((centre - blobs.start + 0.5) / f)
        a_right = cams.headings[i] + np.arctan((centre - (blobs.stop - 1) - 0.5) / f)
        c = cams.positions[i]
        mid = 0.5 * (a_left + a_right)
        pts = np.stack(
            [
                np.broadcast_to(c, (len(blobs), 2)),
                c + far * np.stack([np.cos(a_right), np.sin(a_right)], axis=1),
                c + far * np.stack([np.cos(mid), np.sin(mid)], axis=1),
                c + far * np.stack([np.cos(a_left), np.sin(a_left)], axis=1),
            ],
            axis=1,
        )
        wedges = shapely.polygons(pts)
        cones = shapely.intersection(shapely.union_all(wedges), visible[i])
        hull = shapely.intersection(
            hull, shapely.union(cones, shapely.difference(floor, visible[i]))
        )
    parts = shapely.get_parts(hull)
    if not len(parts):
        return parts
    parts = parts[shapely.get_type_id(parts) == 3]
    tiny = 1e-6 * floor.area if min_area is None else min_area
    return parts[shapely.area(parts) >= tiny]


def polygon_moments(polygons: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Area (K,), centroid (K, 2) and covariance (K, 2, 2) of uniform densities on polygons (holes
    allowed), by the shoelace formulas over every ring."""
    polys = shapely.orient_polygons(np.asarray(polygons, dtype=object), exterior_cw=False)
    k = len(polys)
    rings, owner = shapely.get_rings(polys, return_index=True)
    coords, ring = shapely.get_coordinates(rings, return_index=True)
    same = ring[:-1] == ring[1:]
    p, q = coords[:-1][same], coords[1:][same]
    who = owner[ring[:-1][same]]
    cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
    area = np.bincount(who, cross, k) / 2.0
    sx = np.bincount(who, (p[:, 0] + q[:, 0]) * cross, k) / 6.0
    sy = np.bincount(who, (p[:, 1] + q[:, 1]) * cross, k) / 6.0
    sxx = np.bincount(who, (p[:, 0] ** 2 + p[:, 0] * q[:, 0] + q[:, 0] ** 2) * cross, k) / 12.0
    syy = np.bincount(who, (p[:, 1] ** 2 + p[:, 1] * q[:, 1] + q[:, 1] ** 2) * cross, k) / 12.0
    sxy = (
        np.bincount(
            who,
            (p[:, 0] * q[:, 1] + 2 * p[:, 0] * p[:, 1] + 2 * q[:, 0] * q[:, 1] + q[:, 0] * p[:, 1])
            * cross,
            k,
        )
        / 24.0
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        cx, cy = sx / area, sy / area
        cov = np.empty((k, 2, 2))
        cov[:, 0, 0] = sxx / area - cx**2
        cov[:, 1, 1] = syy / area - cy**2
        cov[:, 0, 1] = cov[:, 1, 0] = sxy / area - cx * cy
    return area, np.stack([cx, cy], axis=1), cov


# ---------------------------------------------------------------------------------------------
# q_s^m(x) for a prior uniform over a polygon (eq. 4 with the paper's suggested uniform prior)
# ---------------------------------------------------------------------------------------------


def occlusion_probability_uniform(
    polygons: np.ndarray,
    camera_positions: np.ndarray,
    points: np.ndarray,
    diameter: float,
    *,
    caps: str = "round",
) -> np.ndarray:
    """q_s^m(x) for centres uniform over polygon m: area(P_m ∩ A_s(x)) / area(P_m), (L, N, K).

    A_s(x) is the set of centres whose disc of diameter D meets the segment camera s -> x: the segment
    buffered by D/2 with round caps (the world's rule), or `caps="flat"` for the paper's rectangle."""
    polys = np.asarray(polygons, dtype=object).ravel()
    cams = np.asarray(camera_positions, dtype=float).reshape(-1, 2)
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    n_l, n_c, k = len(pts), len(cams), len(polys)
    out = np.zeros((n_l, n_c, k))
    if not (n_l and n_c and k):
        return out
    seg = np.stack(
        [np.broadcast_to(cams[None], (n_l, n_c, 2)), np.broadcast_to(pts[:, None], (n_l, n_c, 2))],
        axis=2,
    ).reshape(-1, 2, 2)
    zones = shapely.buffer(shapely.linestrings(seg), diameter / 2.0, cap_style=caps, quad_segs=16)
    tree = shapely.STRtree(polys)
    zi, pi = tree.query(zones, predicate="intersects")
    if len(zi):
        frac = shapely.area(shapely.intersection(zones[zi], polys[pi])) / shapely.area(polys[pi])
        out.reshape(-1, k)[zi, pi] = frac
    return out


# ---------------------------------------------------------------------------------------------
# The `--prior visual-hull` mode
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class VisualHullPriors(OccluderPriors):
    """`OccluderPriors` of the visual-hull mode, with the hull's phantom statistics."""

    stats: dict[str, float] = field(default_factory=dict)


_GRIDS: dict[tuple, tuple[ScanGeometry, HullGrid]] = {}


def cached_grid(
    room: Room, camera_ids: tuple[str, ...], diameter: float, settings: HullSettings
) -> tuple[ScanGeometry, HullGrid]:
    """Scan geometry and hull grid of (room, cameras, D, settings), built once per process."""
    key = (room.content_hash, tuple(camera_ids), float(diameter), settings)
    if key not in _GRIDS:
        if len(_GRIDS) > 16:
            _GRIDS.clear()
        cams = Cameras.from_mounts([room.mount(c) for c in camera_ids])
        geometry = scan_geometry(room, cams)
        _GRIDS[key] = (geometry, hull_grid(room, cams, diameter, settings, geometry))
    return _GRIDS[key]


def visual_hull_mode(
    trace: WorldTrace, room: Room, settings: HullSettings = HullSettings()
) -> VisualHullPriors:
    """Visual-hull priors for a world trace: its cameras' simulated scan lines (stream "scanline"
    of the trace's seed) -> hull -> Gaussian priors. `stats` holds `HullStats.summary()` plus
    `scan_ms_per_step` (the camera nodes' share)."""
    geometry, grid = cached_grid(room, trace.camera_ids, trace.diameter, settings)
    t0 = time.perf_counter()
    lines = trace_scan_lines(trace, room, geometry)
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
        kind="gaussian",
        means=hp.means,
        covs=hp.covs,
        valid=hp.valid,
        rmse_occ=nearest_prior_rmse(
            hp.means, hp.from_hull, trace.occluder_positions, room.free_centroid
        ),
        rmse_max=rmse_max(trace, room),
        spec="visual-hull",
        stats=stats,
    )


@register_prior_mode("visual-hull")
def _visual_hull(
    trace: WorldTrace, spec: PriorSpec, room: Room, rng: np.random.Generator
) -> OccluderPriors:
    """Producer for `--prior visual-hull` (the rng is unused: scan-line noise has its own stream)."""
    return visual_hull_mode(trace, room)


@njit(cache=True)
def _q_cells(cams, pts, centres, starts, r2):
    n_l, n_c, k = pts.shape[0], cams.shape[0], starts.shape[0] - 1
    out = np.zeros((n_l, n_c, k))
    for l in range(n_l):  # noqa: E741
        for i in range(n_c):
            ax, ay = cams[i, 0], cams[i, 1]
            vx, vy = pts[l, 0] - ax, pts[l, 1] - ay
            vv = vx * vx + vy * vy
            for m in range(k):
                hit = 0
                for c in range(starts[m], starts[m + 1]):
                    wx, wy = centres[c, 0] - ax, centres[c, 1] - ay
                    s = 0.0
                    if vv > 0.0:
                        s = min(max((wx * vx + wy * vy) / vv, 0.0), 1.0)
                    dx, dy = wx - s * vx, wy - s * vy
                    if dx * dx + dy * dy < r2:
                        hit += 1
                n = starts[m + 1] - starts[m]
                out[l, i, m] = hit / n if n > 0 else 0.0
    return out


def occlusion_probability_cells(
    grid: HullGrid,
    parts: HullParts,
    camera_positions: np.ndarray,
    points: np.ndarray,
    diameter: float,
) -> np.ndarray:
    """q_s^m(x) for centres uniform over each kept grid part: the share of its cells within D/2 of
    the segment camera s -> x (the grid form of `occlusion_probability_uniform`), (L, N, K_kept)."""
    lab = parts.labels.ravel()[grid.cells]
    kept_ids = np.flatnonzero(parts.kept) + 1
    remap = np.zeros(len(parts) + 1, dtype=np.int64)
    remap[kept_ids] = np.arange(1, len(kept_ids) + 1)
    m = remap[lab]
    order = np.argsort(m, kind="stable")
    m_sorted = m[order]
    sel = m_sorted > 0
    centres = np.ascontiguousarray(grid.centres[order][sel])
    starts = np.searchsorted(m_sorted[sel], np.arange(1, len(kept_ids) + 2))
    return _q_cells(
        np.ascontiguousarray(camera_positions, dtype=float).reshape(-1, 2),
        np.ascontiguousarray(points, dtype=float).reshape(-1, 2),
        centres,
        starts.astype(np.int64),
        (diameter / 2.0) ** 2,
    )
