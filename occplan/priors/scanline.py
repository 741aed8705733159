"""The camera node (paper section 3, Fig. 2): images -> scan line -> blobs, and simulated scan lines.

A scan line is one boolean per image column: the background-subtracted image, summed vertically and
thresholded. Its runs of foreground columns are the blobs. Column u (0 = leftmost image column) is the
scan-line coordinate z = c - u with c = (W - 1)/2, so that z = f h(x)/d(x) of eq. 1 (h > 0 to the
camera's left, which is the left of the image).

In the simulated world every person is a cylinder of diameter D. Each camera casts one ray per
column (through the column's centre); a column is foreground where the nearest thing the ray meets
before the walls and static occluders is a person. Columns where the nearest thing is the tracked
object are reported apart (the node distinguishes the object, as the paper assumes in section 3).
Blob edges carry the noise of eq. 2: a shift common to the blob with the pose part of σ_v
(σ_θ, σ_pos) and independent read noise σ_read per edge.

Cameras above the crowd (a room with mounting heights, issue 13, docs/visual-hull.md): the scan
line is the image row through the people's visible band, at `Room.visible_height`. Column u sees
the point at plan distance t along its ray when the 2.5-D rule of `occplan.model.sightline` says
the camera sees that point: t lies in one of the column's seen intervals (`ScanGeometry.seen_lo`,
`seen_hi`: the column ray cut by the camera's visible polygon, so the blind disk, the far limit
and the bounded shadows of occluders with a top), and no other person's cylinder meets the part
[t_lo t, t_hi t] of the ray below the heads (`people_block_span`). A column shows the object when
it sees the object, else the nearest person it sees. With span (0, 1) and one interval [0, wall
depth] this is the z-buffer of the flat model, which a 2-D room keeps (bit for bit).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from occplan.compiled import njit
from occplan.errors import ParameterError
from occplan.model.camera import Cameras, measurement_std
from occplan.model.room import Room
from occplan.model.sightline import people_block_span
from occplan.model.visibility import VisibilityMap, build_visibility
from occplan.model.world import WorldTrace
from occplan.seeding import camera_streams

# ---------------------------------------------------------------------------------------------
# From images (section 3, Fig. 2)
# ---------------------------------------------------------------------------------------------


def scan_line(
    frame: np.ndarray,
    background: np.ndarray,
    *,
    pixel_threshold: float = 40.0,
    column_fraction: float = 0.15,
    close_gaps: int = 2,
) -> np.ndarray:
    """The scan line of one frame (Fig. 2): (W,) bool, True where the column holds foreground.

    Background subtraction (sum over colour channels of |frame - background| > `pixel_threshold`),
    vertical sum of the foreground pixels, threshold at `column_fraction` of the image height; gaps of at
    most `close_gaps` columns inside a blob are closed (a shirt the colour of the wall)."""
    f = np.asarray(frame, dtype=np.float32)
    b = np.asarray(background, dtype=np.float32)
    if f.shape != b.shape or f.ndim not in (2, 3):
        raise ParameterError(
            "frame", f"{f.shape} and background {b.shape} must be equal H x W (x C) images"
        )
    diff = np.abs(f - b)
    if diff.ndim == 3:
        diff = diff.sum(axis=2)
    profile = (diff > pixel_threshold).sum(axis=0)
    line = profile >= column_fraction * f.shape[0]
    if close_gaps > 0 and line.any():
        pad = close_gaps + 1
        padded = np.pad(line, pad)
        from scipy import ndimage  # heavy to import: only when scan lines are rendered

        closed = ndimage.binary_closing(padded, structure=np.ones(close_gaps + 1, dtype=bool))
        line = closed[pad:-pad]
    return line


@dataclass(frozen=True)
class Blobs:
    """Runs of foreground columns: column `start` to `stop - 1` (image order, left to right)."""

    start: np.ndarray  # (B,) int
    stop: np.ndarray  # (B,) int, one past the last column

    def __len__(self) -> int:
        return len(self.start)

    @property
    def centre(self) -> np.ndarray:
        """Centre column of each blob, (B,) float (the one number the paper's nodes send)."""
        return (self.start + self.stop - 1) / 2.0

    @property
    def width(self) -> np.ndarray:
        return self.stop - self.start


def find_blobs(line: np.ndarray, min_width: int = 1) -> Blobs:
    """The blobs of a scan line: runs of True at least `min_width` columns wide."""
    x = np.asarray(line, dtype=bool).ravel()
    edges = np.diff(np.concatenate(([False], x, [False])).astype(np.int8))
    start = np.flatnonzero(edges == 1)
    stop = np.flatnonzero(edges == -1)
    keep = (stop - start) >= min_width
    return Blobs(start[keep], stop[keep])


def column_to_z(column: np.ndarray | float, width: int) -> np.ndarray:
    """Scan-line coordinate z (pixels, eq. 1) of image column u: z = (W - 1)/2 - u."""
    return (width - 1) / 2.0 - np.asarray(column, dtype=float)


def z_to_column(z: np.ndarray | float, width: int) -> np.ndarray:
    """Image column (float) of scan-line coordinate z: the inverse of `column_to_z`."""
    return (width - 1) / 2.0 - np.asarray(z, dtype=float)


# ---------------------------------------------------------------------------------------------
# Simulated scan lines in the world
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ScanGeometry:
    """Per-camera column rays of a (room, camera set), computed once.

    `ray_dirs[i, u]` is the unit direction of column u of camera i; `wall_depth[i, u]` is how far that
    ray runs on the free floor before a wall or static occluder (or the camera's range) stops it; 0 for
    columns beyond camera i's width.

    With mounting heights (`cameras.has_height`), `seen_lo[i, u, k]`, `seen_hi[i, u, k]` are the
    plan-distance intervals along the ray where camera i sees a point at the visible height (padded
    with empty intervals, lo = inf); `wall_depth` is then the far end of the last one, and `span`
    (N, 2) the part [t_lo, t_hi] of a sight line where people can block it. None in a 2-D room."""

    cameras: Cameras
    widths: np.ndarray  # (N,) int, image width in pixels
    ray_dirs: np.ndarray  # (N, W_max, 2)
    wall_depth: np.ndarray  # (N, W_max)
    seen_lo: np.ndarray | None = None  # (N, W_max, K) with heights
    seen_hi: np.ndarray | None = None
    span: np.ndarray | None = None  # (N, 2)

    @property
    def max_width(self) -> int:
        return int(self.ray_dirs.shape[1])

    def column_of(self, points: np.ndarray) -> np.ndarray:
        """(L, N) int: the column whose ray passes closest to each point, -1 if the camera cannot
        see the point through the walls (wall depth along that column) or it is out of the image."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        cams = self.cameras
        rx = pts[:, None, 0] - cams.positions[None, :, 0]
        ry = pts[:, None, 1] - cams.positions[None, :, 1]
        c, s = np.cos(cams.headings), np.sin(cams.headings)
        depth = c * rx + s * ry
        lateral = -s * rx + c * ry
        with np.errstate(divide="ignore", invalid="ignore"):
            z = cams.focal_px * lateral / depth
            col = np.rint((self.widths - 1) / 2.0 - z)
        ok = (depth > 0) & (col >= 0) & (col <= self.widths - 1)
        col = np.where(ok, col, 0).astype(np.int64)
        dist = np.hypot(rx, ry)
        cam = np.arange(len(cams))[None, :]
        seen_lo, seen_hi = self.seen_lo, self.seen_hi
        if seen_lo is None or seen_hi is None:
            ok &= dist <= self.wall_depth[cam, col]
        else:
            d = dist[..., None]
            ok &= ((d >= seen_lo[cam, col]) & (d <= seen_hi[cam, col])).any(axis=-1)
        return np.where(ok, col, -1)


def scan_geometry(
    room: Room, cameras: Cameras, visibility: VisibilityMap | None = None
) -> ScanGeometry:
    """Column rays and their wall depths for every camera (shapely, once per room and camera set).
    With mounting heights the rays are cut by the visibility map's visible polygons (`visibility`:
    the map of these cameras, built here when not given)."""
    n = len(cameras)
    widths = np.rint(2.0 * cameras.focal_px * np.tan(cameras.half_fov)).astype(np.int64)
    w_max = int(widths.max()) if n else 0
    cols = np.arange(w_max, dtype=float)
    z = (widths[:, None] - 1) / 2.0 - cols[None, :]
    ang = cameras.headings[:, None] + np.arctan(z / cameras.focal_px[:, None])
    dirs = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    minx, miny, maxx, maxy = room.outline.bounds
    far = 2.0 * np.hypot(maxx - minx, maxy - miny) + 1.0
    start = np.broadcast_to(cameras.positions[:, None, :], dirs.shape)
    rays = shapely.linestrings(np.stack([start, start + far * dirs], axis=2).reshape(-1, 2, 2))
    if cameras.has_height:  # the seen intervals give the depth: no 2-D ray cast
        return _seen_intervals(room, cameras, widths, dirs, rays, visibility)
    inside = shapely.intersection(rays, room.free_floor)
    cam_pts = shapely.points(start.reshape(-1, 2))
    depth: np.ndarray = np.zeros(n * w_max)
    parts, owner = shapely.get_parts(inside, return_index=True)
    if len(parts):
        touching = shapely.distance(parts, cam_pts[owner]) < 1e-7
        far_end = shapely.hausdorff_distance(parts, cam_pts[owner])
        np.maximum.at(depth, owner[touching], far_end[touching])
    depth = depth.reshape(n, w_max)
    depth = np.minimum(depth, cameras.max_range[:, None])
    depth[cols[None, :] >= widths[:, None]] = 0.0
    return ScanGeometry(cameras, widths, dirs, depth)


def _seen_intervals(room, cameras, widths, dirs, rays, vis) -> ScanGeometry:
    """The 2.5-D scan geometry: each column ray cut by the camera's visible polygon (the point
    query's own polygons: FOV, range, vertical field of view, walls and bounded shadows)."""
    n, w_max = dirs.shape[:2]
    if vis is None or tuple(vis.cameras.ids) != tuple(cameras.ids):
        vis = build_visibility(room, cameras)
    owner_cam = np.repeat(np.arange(n), w_max)
    polys = np.asarray(vis.visible_polygons, dtype=object)[owner_cam]
    parts, owner = shapely.get_parts(shapely.intersection(rays, polys), return_index=True)
    keep = shapely.get_type_id(parts) == 1  # LineStrings; points where a ray grazes a corner
    parts, owner = parts[keep], owner[keep]
    cam_pts = shapely.points(cameras.positions[owner_cam[owner]])
    lo = shapely.distance(parts, cam_pts)
    hi = shapely.hausdorff_distance(parts, cam_pts)
    col = owner % w_max
    ok = col < widths[owner_cam[owner]]
    owner, lo, hi = owner[ok], lo[ok], hi[ok]
    order = np.lexsort((lo, owner))
    owner, lo, hi = owner[order], lo[order], hi[order]
    counts = np.bincount(owner, minlength=n * w_max)
    k_max = max(int(counts.max()) if len(counts) else 0, 1)
    first = np.concatenate(([0], np.cumsum(counts)[:-1]))
    rank = np.arange(len(owner)) - first[owner]
    seen_lo = np.full((n * w_max, k_max), np.inf)
    seen_hi = np.full((n * w_max, k_max), -np.inf)
    seen_lo[owner, rank] = lo
    seen_hi[owner, rank] = hi
    depth = np.clip(seen_hi.max(axis=1), 0.0, None).reshape(n, w_max)
    t_lo, t_hi = people_block_span(cameras, room.crowd_height, room.visible_height)
    return ScanGeometry(
        cameras,
        widths,
        dirs,
        depth,
        seen_lo.reshape(n, w_max, k_max),
        seen_hi.reshape(n, w_max, k_max),
        np.stack([t_lo, t_hi], axis=1),
    )


@njit(cache=True)
def _render(cam_pos, headings, focal, widths, ray_dirs, wall_depth, people, radius, noise, obj):
    """Z-buffer every cylinder into every camera's columns; returns the label of the nearest person
    per column (-1 background). `noise[i, k]` = (common shift, left read, right read) in pixels."""
    n = cam_pos.shape[0]
    k_count = people.shape[0]
    w_max = ray_dirs.shape[1]
    label = np.full((n, w_max), -1, dtype=np.int32)
    r2 = radius * radius
    for i in range(n):
        cx = cam_pos[i, 0]
        cy = cam_pos[i, 1]
        ch = np.cos(headings[i])
        sh = np.sin(headings[i])
        f = focal[i]
        w = widths[i]
        centre = (w - 1) / 2.0
        zbuf = wall_depth[i].copy()
        for k in range(k_count):
            px = people[k, 0] - cx
            py = people[k, 1] - cy
            if not (np.isfinite(px) and np.isfinite(py)):
                continue
            dist2 = px * px + py * py
            if dist2 <= r2:
                continue
            d = ch * px + sh * py
            h = -sh * px + ch * py
            beta = np.arctan2(h, d)
            alpha = np.arcsin(radius / np.sqrt(dist2))
            lo = beta - alpha
            hi = beta + alpha
            lim = np.arctan((centre + 0.5) / f)  # the image's edge: the FOV
            if hi <= -lim or lo >= lim:
                continue
            lo = max(lo, -lim)
            hi = min(hi, lim)
            z_lo = f * np.tan(lo) + noise[i, k, 0] + noise[i, k, 1]
            z_hi = f * np.tan(hi) + noise[i, k, 0] + noise[i, k, 2]
            if z_hi <= z_lo:
                continue
            u0 = int(np.ceil(centre - z_hi))
            u1 = int(np.floor(centre - z_lo))
            u0 = max(u0, 0)
            u1 = min(u1, w - 1)
            for u in range(u0, u1 + 1):
                t = ray_dirs[i, u, 0] * px + ray_dirs[i, u, 1] * py
                disc = r2 - (dist2 - t * t)
                if disc > 0.0:
                    t = t - np.sqrt(disc)
                if t < zbuf[u]:
                    zbuf[u] = t
                    label[i, u] = k
    return label


@njit(cache=True)
def _extent(cx, cy, ch, sh, f, w, px, py, radius, nz):
    """Columns [u0, u1] of a cylinder at camera-relative (px, py) with edge noise `nz` (the flat
    renderer's rule); u0 > u1 when it is not drawn."""
    dist2 = px * px + py * py
    if not (np.isfinite(px) and np.isfinite(py)) or dist2 <= radius * radius:
        return 1, 0
    centre = (w - 1) / 2.0
    d = ch * px + sh * py
    h = -sh * px + ch * py
    beta = np.arctan2(h, d)
    alpha = np.arcsin(radius / np.sqrt(dist2))
    lo = beta - alpha
    hi = beta + alpha
    lim = np.arctan((centre + 0.5) / f)
    if hi <= -lim or lo >= lim:
        return 1, 0
    lo = max(lo, -lim)
    hi = min(hi, lim)
    z_lo = f * np.tan(lo) + nz[0] + nz[1]
    z_hi = f * np.tan(hi) + nz[0] + nz[2]
    if z_hi <= z_lo:
        return 1, 0
    return max(int(np.ceil(centre - z_hi)), 0), min(int(np.floor(centre - z_lo)), w - 1)


@njit(cache=True)
def _render_heights(cam_pos, headings, focal, widths, ray_dirs, seen_lo, seen_hi, span, people,
                    radius, noise, obj):  # fmt: skip
    """The 2.5-D scan lines (module docstring): per column, the person (or object) k is seen when
    its ray hit t_k lies in a seen interval and no other person drawn in the column meets the ray
    on [t_lo t_k, t_hi t_k]; the object wins the column when seen, else the nearest seen person."""
    n = cam_pos.shape[0]
    k_count = people.shape[0]
    w_max = ray_dirs.shape[1]
    label = np.full((n, w_max), -1, dtype=np.int32)
    r2 = radius * radius
    u0 = np.empty(k_count, dtype=np.int64)
    u1 = np.empty(k_count, dtype=np.int64)
    near = np.empty(k_count)
    farr = np.empty(k_count)
    cand = np.empty(k_count, dtype=np.int64)
    for i in range(n):
        cx, cy = cam_pos[i, 0], cam_pos[i, 1]
        ch, sh = np.cos(headings[i]), np.sin(headings[i])
        t_lo, t_hi = span[i, 0], span[i, 1]
        for k in range(k_count):
            u0[k], u1[k] = _extent(
                cx, cy, ch, sh, focal[i], widths[i], people[k, 0] - cx, people[k, 1] - cy,
                radius, noise[i, k],
            )  # fmt: skip
        for u in range(widths[i]):
            dx, dy = ray_dirs[i, u, 0], ray_dirs[i, u, 1]
            m = 0
            for k in range(k_count):
                if u0[k] <= u <= u1[k]:
                    px, py = people[k, 0] - cx, people[k, 1] - cy
                    t = dx * px + dy * py
                    disc = r2 - (px * px + py * py - t * t)
                    root = np.sqrt(disc) if disc > 0.0 else 0.0
                    near[m], farr[m], cand[m] = t - root, t + root, k
                    m += 1
            best = -1
            best_t = np.inf
            for a in range(m):
                t = near[a]
                ok = False
                for j in range(seen_lo.shape[2]):
                    if seen_lo[i, u, j] <= t <= seen_hi[i, u, j]:
                        ok = True
                        break
                if not ok:
                    continue
                if t_lo < t_hi:
                    for b in range(m):
                        if b != a and near[b] <= t_hi * t and farr[b] >= t_lo * t:
                            ok = False
                            break
                if not ok:
                    continue
                if cand[a] == obj:
                    best = obj
                    break
                if t < best_t:
                    best, best_t = cand[a], t
            label[i, u] = best
    return label


def render_scan_lines(
    geometry: ScanGeometry,
    people: np.ndarray,
    diameter: float,
    object_position: np.ndarray | None = None,
    edge_noise: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """One step's scan lines: (people, object), two (N, W_max) bool arrays.

    `people` (M, 2) are the moving occluders; `object_position` (2,) is the tracked object, also a
    cylinder of diameter D, whose columns are reported apart. `edge_noise` (N, M + 1, 3) pixels (see
    the module docstring), the object's row last; None for noise-free scan lines."""
    pts = np.asarray(people, dtype=float).reshape(-1, 2)
    m = len(pts)
    if object_position is not None:
        pts = np.vstack([pts, np.asarray(object_position, dtype=float).reshape(1, 2)])
    cams = geometry.cameras
    if edge_noise is None:
        edge_noise = np.zeros((len(cams), len(pts), 3))
    if geometry.seen_lo is not None:
        label = _render_heights(
            cams.positions,
            cams.headings,
            cams.focal_px,
            geometry.widths,
            geometry.ray_dirs,
            geometry.seen_lo,
            geometry.seen_hi,
            geometry.span,
            pts,
            0.5 * float(diameter),
            np.ascontiguousarray(edge_noise[:, : len(pts)], dtype=float),
            m if object_position is not None else -1,
        )
        obj = label == m if object_position is not None else np.zeros(label.shape, dtype=bool)
        return (label >= 0) & ~obj, obj
    label = _render(
        cams.positions,
        cams.headings,
        cams.focal_px,
        geometry.widths,
        geometry.ray_dirs,
        geometry.wall_depth,
        pts,
        0.5 * float(diameter),
        np.ascontiguousarray(edge_noise[:, : len(pts)], dtype=float),
        m if object_position is not None else -1,
    )
    obj = label == m if object_position is not None else np.zeros(label.shape, dtype=bool)
    return (label >= 0) & ~obj, obj


def edge_noise_std(cameras: Cameras, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(pose part, read part) of the blob-edge noise std for blobs at `points`: two (L, N) arrays.

    The pose part sqrt(σ_v² - σ_read²) (σ_v of eq. 2) moves the whole blob; σ_read moves each edge."""
    sv = measurement_std(cameras, points)
    read = np.broadcast_to(cameras.sigma_read, sv.shape)
    pose = np.sqrt(np.clip(np.nan_to_num(sv, nan=0.0) ** 2 - read**2, 0.0, None))
    return pose, read


@dataclass(frozen=True, eq=False)
class ScanLines:
    """Simulated scan lines of T steps and N cameras, bit-packed along the columns.

    `people(t)` is the foreground the node sends (object columns excluded); `object(t)` is the
    object's own blob, reported apart."""

    widths: np.ndarray  # (N,)
    _people: np.ndarray  # (T, N, ceil(W/8)) uint8
    _object: np.ndarray  # (T, N, ceil(W/8)) uint8

    @property
    def n_steps(self) -> int:
        return int(self._people.shape[0])

    @property
    def max_width(self) -> int:
        return int(self.widths.max())

    def people(self, t: int) -> np.ndarray:
        """(N, W_max) bool foreground of step t, without the object's columns."""
        return np.unpackbits(self._people[t], axis=-1, count=self.max_width).astype(bool)

    def object(self, t: int) -> np.ndarray:
        """(N, W_max) bool: the columns where camera i sees the tracked object at step t."""
        return np.unpackbits(self._object[t], axis=-1, count=self.max_width).astype(bool)

    def blobs(self, t: int, camera: int) -> Blobs:
        """The people blobs camera `camera` sends at step t (object columns removed)."""
        return find_blobs(self.people(t)[camera, : self.widths[camera]])


def scanline_streams(seed: int, camera_ids: tuple[str, ...]) -> list[np.random.Generator]:
    """One generator per camera, children of the "scanline" stream of `occplan.seeding` keyed by the
    mount id: a camera's scan-line noise does not depend on the other cameras in the set."""
    return camera_streams(seed, "scanline", camera_ids)


def simulate_scan_lines(
    geometry: ScanGeometry,
    object_positions: np.ndarray,
    occluder_positions: np.ndarray,
    diameter: float,
    seed: int,
    *,
    noise: bool = True,
) -> ScanLines:
    """Scan lines of every camera at every step of a world (T steps, M people and the object).

    Noise comes from `scanline_streams(seed, camera ids)`, so the world's own streams are untouched."""
    obj = np.asarray(object_positions, dtype=float).reshape(-1, 2)
    occ = np.asarray(occluder_positions, dtype=float)
    n_steps, m = occ.shape[0], occ.shape[1]
    cams = geometry.cameras
    n = len(cams)
    people_bits = np.zeros((n_steps, n, (geometry.max_width + 7) // 8), dtype=np.uint8)
    object_bits = np.zeros_like(people_bits)
    gens = scanline_streams(seed, cams.ids) if noise else []
    chunk = 256
    for t0 in range(0, n_steps, chunk):
        t1 = min(t0 + chunk, n_steps)
        everyone = np.concatenate([occ[t0:t1], obj[t0:t1, None]], axis=1)  # (S, M + 1, 2)
        if noise:
            pose, read = edge_noise_std(cams, everyone.reshape(-1, 2))
            pose = pose.reshape(t1 - t0, m + 1, n)
            read = read.reshape(t1 - t0, m + 1, n)
            z = np.stack([g.standard_normal((t1 - t0, m + 1, 3)) for g in gens], axis=1)
            z[..., 0] *= pose.transpose(0, 2, 1)
            z[..., 1:] *= read.transpose(0, 2, 1)[..., None]
        for t in range(t0, t1):
            ppl, ob = render_scan_lines(
                geometry, occ[t], diameter, obj[t], z[t - t0] if noise else None
            )
            people_bits[t] = np.packbits(ppl, axis=-1)
            object_bits[t] = np.packbits(ob, axis=-1)
    return ScanLines(geometry.widths.copy(), people_bits, object_bits)


def trace_scan_lines(
    trace: WorldTrace, room: Room, geometry: ScanGeometry | None = None, *, noise: bool = True
) -> ScanLines:
    """The scan lines of a simulated world trace (its cameras, people, object and seed)."""
    if geometry is None:
        cams = Cameras.from_mounts([room.mount(c) for c in trace.camera_ids])
        geometry = scan_geometry(room, cams)
    return simulate_scan_lines(
        geometry,
        trace.object_positions,
        trace.occluder_positions,
        trace.diameter,
        trace.seed,
        noise=noise,
    )
