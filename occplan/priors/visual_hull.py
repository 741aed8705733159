"""The cluster head's visual hull (paper 4.4, Fig. 7): scan lines -> cones -> hull polygons -> priors.

Each camera's blobs back-project to cones (wedges inside the floor that camera sees). The visual hull
(VH) is the intersection, over cameras, of (the union of that camera's cones) ∪ (the floor it cannot
see): every place no camera can prove empty. It bounds occupancy from above; its connected parts
become occluder priors, a Gaussian fitted to the part's centroid and second moments, or a uniform
distribution over the part (then q_s^m(x) of eq. 4 is `occlusion_probability_uniform`).

Two implementations of the same hull:

- `HullGrid` (this module, the fast path used for priors): the free floor on a grid of cells
  (default D/6); a cell is in the hull when every camera that can see the cell's centre has a people
  column within ±`margin_sigmas` σ_v (eq. 2) of the column the centre projects to. Components by
  `scipy.ndimage.label`, moments in a compiled pass.
- `occplan.priors.hull_polygons.visual_hull_polygons` (exact, shapely): wedges, unions and
  intersections of polygons, for plots, for the uniform prior and as the reference the grid is
  tested against.

Phantoms (parts holding nobody) and the object's own blob (paper 4.4, last paragraph):

- the object's columns (the node labels them, `occplan.priors.scanline`) are empty up to the far side of the
  object's own hull, which is removed (`object_blob = "depth"`; also "carve" and "unknown");
- parts smaller than `min_area_fraction` x the footprint π D²/4 cannot hold a person: dropped;
- support (after Yang et al., ICCV 2003, the paper's [24]): a part is *certain* when some camera has
  a blob whose cone meets no other part (that blob needs somebody, and only this part can hold him);
  a part is kept when it is certain now or overlaps a part kept at the previous step (persistence);
  at the first step every large part is kept.

Priors (`occplan.priors.hull_priors`): each kept part's Gaussian is repeated by its share (by area)
of the expected crowd M, and one diffuse catch-all prior stands for the people the hull missed.
docs/visual-hull.md explains each choice with the measurement behind it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from occplan.compiled import njit
from occplan.errors import ParameterError
from occplan.model.camera import Cameras, camera_frame, measurement_std
from occplan.model.room import Room
from occplan.priors.scanline import ScanGeometry, scan_geometry

__all__ = [
    "OBJECT_BLOB_MODES",
    "HullGrid",
    "HullParts",
    "HullSettings",
    "hull_grid",
    "hull_occupancy",
    "hull_parts",
]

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
            raise ParameterError(
                "support", f"must be none, certain or persistent, not {self.support!r}"
            )
        if self.count not in ("one", "area"):
            raise ParameterError("count", f"must be one or area, not {self.count!r}")
        if self.object_blob not in OBJECT_BLOB_MODES:
            raise ParameterError(
                "object_blob",
                f"must be one of {', '.join(OBJECT_BLOB_MODES)}, not {self.object_blob!r}",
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
def _occupancy(lo, hi, olo, ohi, dist, pcs, ocs, obj_cams, mode, t_lo):
    """Hull cells (C,) bool. Per camera a cell is ruled out when the camera sees it (lo >= 0) and
    its column window [lo, hi] holds no people column and, for object columns, the cell is nearer
    the camera than the object's far side (mode 0 "depth": the farthest cell of the object's own
    hull; 1 "carve": at any depth; 2 "unknown": never). Cells of the object's own hull (every camera that sees the
    object sees the cell in its object window; at least two such cameras) are left out. With
    mounting heights, "depth" empties only [t_lo[i] x reach, reach): a person nearer camera i than
    that is under its sight line to the object and would not hide it (`people_block_span`; t_lo = 0
    in a 2-D room)."""
    out = np.empty(lo.shape[0], dtype=np.bool_)
    own = np.zeros(lo.shape[0], dtype=np.bool_)
    _occupancy_into(lo, hi, olo, ohi, dist, pcs, ocs, obj_cams, mode, t_lo, own, out)
    return out


@njit(cache=True)
def _occupancy_into(lo, hi, olo, ohi, dist, pcs, ocs, obj_cams, mode, t_lo, own, out):
    """`_occupancy` into out (C,) bool, with own (C,) bool the object's own hull cells (buffers a
    run reuses: `occplan.priors.hull_run`)."""
    c_count, n = lo.shape
    n_obj = 0
    for i in range(n):
        if obj_cams[i]:
            n_obj += 1
    own[:] = False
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
    lower = np.zeros(n)  # object columns are empty from here on (to `reach`)
    if mode == 0:
        for i in range(n):
            if t_lo[i] > 0.0:
                lower[i] = t_lo[i] * reach[i]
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
                if ocs[i, b] - ocs[i, a] > 0 and (dist[c, i] >= reach[i] or dist[c, i] < lower[i]):
                    continue
                inside = False
                break
        out[c] = inside


def _people_block_from(geometry: ScanGeometry) -> np.ndarray:
    """t_lo per camera (N,): where people start to block a sight line; 0 in a 2-D room."""
    if geometry.span is None:
        return np.zeros(len(geometry.cameras))
    return np.ascontiguousarray(geometry.span[:, 0], dtype=float)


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
        _people_block_from(grid.geometry),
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


_FOUR = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)  # parts are 4-connected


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
    from scipy import ndimage  # heavy (about 0.15 s to import): only when a hull is built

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
