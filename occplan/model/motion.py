"""Random-waypoint motion (paper 4.1 and section 5), shared by the simulated world and the tracker.

Two things live here:

- the tracker's regime model of 4.1 (`MotionParams`, `Regime`): particles move toward a target
  (MTT), change target (CT) or wait (W), with the paper's β1, λ1, β2, λ2 and speed smoothing φ;
- the free floor as a fast geometric object (`FreeSpace`): point and segment tests and the
  *reachable-target rule* both the world and the tracker use. A new target is drawn uniformly over
  the part of the free floor that is in straight line of sight from the walker (rejection sampling:
  uniform in the free floor, kept when the straight segment stays free). In a convex room this is the
  paper's "new target uniformly in the room"; on L-shaped floors and between shelves it never picks
  a target behind a wall, so a walk toward the target never runs into a wall by construction.

The world's crowd kernel (`walk`) moves the object and the people by the world's deterministic
rules of section 5 (no Wait regime); see docs/world.md. The tracker's compiled propagation by the
regime model is in `occplan.model.motion_kernels`; it walks the free floor with this module's leaf
kernels `step_free` and `draw_target`. A `FreeSpace` per (room, clearance) is built once per run
and kept by the run's `occplan.model.scene.Scene`.

Geometry kernels are numba-compiled (cache=True). A `FreeSpace` keeps the boundary edges of the
free floor (eroded by a clearance, e.g. a person's radius D/2) in a uniform grid; a segment test
walks the grid cells the segment crosses (Amanatides-Woo) and tests only their edges.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
import shapely

from occplan.compiled import numba
from occplan.errors import RoomError
from occplan.model.room import Room

__all__ = [
    "FreeSpace",
    "MotionParams",
    "Regime",
    "draw_target",
    "sample_free_points",
    "step_free",
    "walk",
]


class Regime(IntEnum):
    """Particle regimes of 4.1: move toward target, change target, wait."""

    MTT = 0
    CT = 1
    W = 2


@dataclass(frozen=True)
class MotionParams:
    """The tracker's random-waypoint importance density (4.1).

    At the target (distance below the speed): MTT w.p. β1, CT w.p. λ1, W otherwise; away from it
    β2, λ2. Speed smoothing s(t) = (1 - φ) s(t-1) + φ |x(t) - x(t-1)|.
    """

    beta1: float = 0.05
    lambda1: float = 0.9
    beta2: float = 0.9
    lambda2: float = 0.05
    phi: float = 0.7

    def regime_probabilities(self, reached: np.ndarray) -> np.ndarray:
        """(L, 3) probabilities of (MTT, CT, W) for particles that have / have not reached their target."""
        reached = np.asarray(reached, dtype=bool)
        at = np.array([self.beta1, self.lambda1, 1.0 - self.beta1 - self.lambda1])
        away = np.array([self.beta2, self.lambda2, 1.0 - self.beta2 - self.lambda2])
        return np.where(reached[:, None], at, away)


def sample_free_points(
    room: Room, n: int, rng: np.random.Generator, clearance: float = 0.0
) -> np.ndarray:
    """(n, 2) points uniform in the free floor (eroded by `clearance`): vectorised rejection in the
    bounding box with shapely.contains_xy."""
    geom = room.free_floor if clearance <= 0 else room.free_floor.buffer(-clearance, quad_segs=4)
    if geom.is_empty:
        raise RoomError(room.source, "floor", f"no free floor left at clearance {clearance:g}")
    shapely.prepare(geom)
    x0, y0, x1, y1 = geom.bounds
    fill = geom.area / max((x1 - x0) * (y1 - y0), 1e-300)
    out = np.empty((n, 2))
    have = 0
    while have < n:
        k = int(1.2 * (n - have) / fill) + 8
        cand = rng.uniform((x0, y0), (x1, y1), size=(k, 2))
        ok = cand[shapely.contains_xy(geom, cand[:, 0], cand[:, 1])]
        take = min(len(ok), n - have)
        out[have : have + take] = ok[:take]
        have += take
    return out


# Leaf kernels take arrays but never allocate: compiled without reference counting (`_nrt=False`),
# which removes ~20 ns of incref/decref per array argument and call from the hot loops.
_leaf = numba.njit(cache=True, _nrt=False)

# ---------------------------------------------------------------------------------------------
# numba geometry kernels. A "space" is the tuple (edges, cell_start, cell_edges, geo, dims, state):
#   edges (E, 4) boundary segments x1 y1 x2 y2; CSR lists of edge indices per grid cell;
#   geo = [grid x0, grid y0, cell size h, bbox x1, bbox y1]; dims = [nx, ny];
#   state (nx*ny,) int8: 1 cell free of edges and inside, 0 free of edges and outside, -1 has edges.
# ---------------------------------------------------------------------------------------------


@_leaf
def _orient(ax, ay, bx, by, cx, cy):
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@_leaf
def _cell_hits(edges, cell_start, cell_edges, cell, ax, ay, bx, by):
    """Does segment a-b touch any edge listed in grid cell `cell` (closed segments: touching counts)?"""
    lo_x, hi_x = min(ax, bx), max(ax, bx)
    lo_y, hi_y = min(ay, by), max(ay, by)
    for k in range(cell_start[cell], cell_start[cell + 1]):
        e = cell_edges[k]
        cx, cy, dx, dy = edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]
        if max(cx, dx) < lo_x or min(cx, dx) > hi_x or max(cy, dy) < lo_y or min(cy, dy) > hi_y:
            continue
        d1 = _orient(cx, cy, dx, dy, ax, ay)
        d2 = _orient(cx, cy, dx, dy, bx, by)
        if d1 * d2 > 0.0:
            continue
        d3 = _orient(ax, ay, bx, by, cx, cy)
        d4 = _orient(ax, ay, bx, by, dx, dy)
        if d3 * d4 > 0.0:
            continue
        return True
    return False


@_leaf
def _crosses(space, ax, ay, bx, by):
    """True when segment a-b touches the boundary of the space (grid walk over the cells it crosses).

    Both ends must lie in the grid's bounding box (callers check)."""
    edges, cell_start, cell_edges, geo, dims = space[0], space[1], space[2], space[3], space[4]
    x0, y0, h = geo[0], geo[1], geo[2]
    nx, ny = dims[0], dims[1]
    fx, fy = (ax - x0) / h, (ay - y0) / h
    gx, gy = (bx - x0) / h, (by - y0) / h
    i = min(max(int(math.floor(fx)), 0), nx - 1)
    j = min(max(int(math.floor(fy)), 0), ny - 1)
    ie = min(max(int(math.floor(gx)), 0), nx - 1)
    je = min(max(int(math.floor(gy)), 0), ny - 1)
    ddx, ddy = gx - fx, gy - fy
    inf = np.inf
    if ddx > 0:
        sx, tmx, tdx = 1, (i + 1 - fx) / ddx, 1.0 / ddx
    elif ddx < 0:
        sx, tmx, tdx = -1, (fx - i) / -ddx, -1.0 / ddx
    else:
        sx, tmx, tdx = 0, inf, inf
    if ddy > 0:
        sy, tmy, tdy = 1, (j + 1 - fy) / ddy, 1.0 / ddy
    elif ddy < 0:
        sy, tmy, tdy = -1, (fy - j) / -ddy, -1.0 / ddy
    else:
        sy, tmy, tdy = 0, inf, inf
    for _ in range(nx + ny + 2):
        if _cell_hits(edges, cell_start, cell_edges, j * nx + i, ax, ay, bx, by):
            return True
        if i == ie and j == je:
            return False
        if tmx < tmy:
            if tmx > 1.0:
                break
            i += sx
            tmx += tdx
        else:
            if tmy > 1.0:
                break
            j += sy
            tmy += tdy
        if i < 0 or i >= nx or j < 0 or j >= ny:
            break
    # floating-point safety: the end cell is always tested
    return _cell_hits(edges, cell_start, cell_edges, je * nx + ie, ax, ay, bx, by)


@_leaf
def _in_bbox(space, px, py):
    geo = space[3]
    return geo[0] <= px <= geo[3] and geo[1] <= py <= geo[4]


@_leaf
def _contains(space, px, py):
    """Point in the free space. Even-odd ray cast to +x along the grid row, stopping at the first cell
    without edges (whose inside/outside state is known). Boundary points may go either way."""
    if not _in_bbox(space, px, py):
        return False
    edges, cell_start, cell_edges, geo, dims, state = space
    x0, y0, h = geo[0], geo[1], geo[2]
    nx, ny = dims[0], dims[1]
    j = min(max(int(math.floor((py - y0) / h)), 0), ny - 1)
    i0 = min(max(int(math.floor((px - x0) / h)), 0), nx - 1)
    if state[j * nx + i0] >= 0:
        return state[j * nx + i0] == 1
    count = 0
    for i in range(i0, nx):
        cell = j * nx + i
        if state[cell] >= 0:  # no edges here: its state, flipped by the crossings before it
            return (count % 2 == 1) != (state[cell] == 1)
        lo = x0 + i * h
        hi = x0 + (i + 1) * h if i < nx - 1 else np.inf
        if i == 0:
            lo = -np.inf
        for k in range(cell_start[cell], cell_start[cell + 1]):
            e = cell_edges[k]
            y1, y2 = edges[e, 1], edges[e, 3]
            if (y1 > py) == (y2 > py):
                continue
            x1, x2 = edges[e, 0], edges[e, 2]
            xi = x1 + (py - y1) * (x2 - x1) / (y2 - y1)
            if xi > px and lo <= xi < hi:
                count += 1
    return count % 2 == 1


@_leaf
def _segment_free(space, ax, ay, bx, by):
    """Both ends in the free space and the straight segment between them crossing no boundary."""
    if not (_contains(space, ax, ay) and _in_bbox(space, bx, by)):
        return False
    if _crosses(space, ax, ay, bx, by):
        return False
    return _contains(space, bx, by)


@_leaf
def step_free(space, ax, ay, bx, by):
    """Segment test for a walker already in the free space: only boundary crossings matter."""
    if not _in_bbox(space, bx, by):
        return False
    return not _crosses(space, ax, ay, bx, by)


@_leaf
def _uniform_point(space, rng, max_tries):
    geo = space[3]
    x0, y0, x1, y1 = geo[0], geo[1], geo[3], geo[4]
    for _ in range(max_tries):
        px = x0 + (x1 - x0) * rng.random()
        py = y0 + (y1 - y0) * rng.random()
        if _contains(space, px, py):
            return px, py, True
    return 0.0, 0.0, False


@_leaf
def draw_target(space, rng, ox, oy, max_tries):
    """A target uniform over the free floor in straight line of sight from (ox, oy).

    Rejection: uniform in the bounding box, kept when inside and the segment is free. When nothing is
    found in `max_tries` (a walker boxed in), the origin itself is returned (reached at once, so the
    walker draws again next step)."""
    geo = space[3]
    x0, y0, x1, y1 = geo[0], geo[1], geo[3], geo[4]
    for _ in range(max_tries):
        px = x0 + (x1 - x0) * rng.random()
        py = y0 + (y1 - y0) * rng.random()
        if _contains(space, px, py) and not _crosses(space, ox, oy, px, py):
            return px, py
    return ox, oy


@numba.njit(cache=True)
def _contains_many(space, pts):
    out = np.empty(pts.shape[0], dtype=np.bool_)
    for k in range(pts.shape[0]):
        out[k] = _contains(space, pts[k, 0], pts[k, 1])
    return out


@numba.njit(cache=True)
def _segments_free_many(space, a, b):
    out = np.empty(a.shape[0], dtype=np.bool_)
    for k in range(a.shape[0]):
        out[k] = _segment_free(space, a[k, 0], a[k, 1], b[k, 0], b[k, 1])
    return out


@numba.njit(cache=True)
def _uniform_points_many(space, rng, n, max_tries):
    """n points by `_uniform_point` in one compiled call (the same draws in the same order; a call
    per point from Python unboxes the Generator each time: ~90 us a point); ok False if one fails."""
    out = np.empty((n, 2))
    for k in range(n):
        x, y, ok = _uniform_point(space, rng, max_tries)
        if not ok:
            return out, False
        out[k, 0] = x
        out[k, 1] = y
    return out, True


@numba.njit(cache=True)
def _draw_targets_many(space, rng, origins, max_tries):
    out = np.empty_like(origins)
    for k in range(origins.shape[0]):
        out[k, 0], out[k, 1] = draw_target(space, rng, origins[k, 0], origins[k, 1], max_tries)
    return out


class FreeSpace:
    """The free floor (outline minus static occluders) eroded by `clearance`, for fast exact tests.

    `contains(points)`, `segment_is_free(a, b)` and `draw_targets(origins, rng)` are vectorised
    (numba loops); the tracker builds one per room (clearance 0, the object is a point) and calls
    them for all particles at once. Points exactly on the boundary may go either way.
    """

    def __init__(self, room: Room, clearance: float = 0.0, cells: int = 64) -> None:
        geom = room.free_floor
        if clearance > 0:
            geom = geom.buffer(-clearance, quad_segs=4)
        if geom.is_empty or geom.area <= 0:
            raise RoomError(
                room.source,
                "crowd.diameter",
                f"no free floor left for a walker of radius {clearance:g}",
            )
        self.room = room
        self.clearance = float(clearance)
        self.geometry = geom
        self.area = float(geom.area)
        edges = _boundary_edges(geom)
        bx0, by0, bx1, by1 = geom.bounds
        size = max(bx1 - bx0, by1 - by0)
        h = size / cells
        nx = max(1, math.ceil((bx1 - bx0) / h))
        ny = max(1, math.ceil((by1 - by0) / h))
        eps = 1e-6 * h
        ii, jj = np.meshgrid(np.arange(nx), np.arange(ny))
        ii, jj = ii.ravel(), jj.ravel()  # cell index = j * nx + i
        boxes = shapely.box(
            bx0 + ii * h - eps,
            by0 + jj * h - eps,
            bx0 + (ii + 1) * h + eps,
            by0 + (jj + 1) * h + eps,
        )
        lines = shapely.linestrings(edges.reshape(-1, 2, 2))
        cell_idx, edge_idx = shapely.STRtree(lines).query(boxes, predicate="intersects")
        order = np.lexsort((edge_idx, cell_idx))
        cell_idx, edge_idx = cell_idx[order], edge_idx[order]
        cell_start = np.zeros(nx * ny + 1, dtype=np.int64)
        np.add.at(cell_start, cell_idx + 1, 1)
        state = np.full(nx * ny, -1, dtype=np.int8)
        empty = cell_start[1:] == 0  # per-cell counts (before the cumulative sum)
        cx, cy = bx0 + (ii + 0.5) * h, by0 + (jj + 0.5) * h
        state[empty] = shapely.contains_xy(geom, cx[empty], cy[empty]).astype(np.int8)
        self.bounds = (bx0, by0, bx1, by1)
        self._space = (
            np.ascontiguousarray(edges, dtype=np.float64),
            np.cumsum(cell_start),
            edge_idx.astype(np.int64),
            np.array([bx0, by0, h, bx1, by1], dtype=np.float64),
            np.array([nx, ny], dtype=np.int64),
            state,
        )

    @property
    def kernel_space(self) -> tuple:
        """The tuple the numba kernels take (for other compiled code: tracker, benchmarks)."""
        return self._space

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(n,) bool: point in the free space."""
        pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 2))
        return _contains_many(self._space, pts)

    def segment_is_free(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(n,) bool: both ends in the free space and the straight segment a-b leaves it nowhere.

        `a` and `b` broadcast against each other ((n, 2) or (2,))."""
        a, b = np.broadcast_arrays(np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))
        a = np.ascontiguousarray(a.reshape(-1, 2))
        b = np.ascontiguousarray(b.reshape(-1, 2))
        return _segments_free_many(self._space, a, b)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n, 2) points uniform in this free space."""
        out, ok = _uniform_points_many(self._space, rng, int(n), 1_000_000)
        if not ok:  # pragma: no cover - a free space of positive area always yields
            raise RoomError(self.room.source, "floor", "cannot sample the free floor")
        return out

    def draw_targets(
        self, origins: np.ndarray, rng: np.random.Generator, max_tries: int = 2000
    ) -> np.ndarray:
        """(n, 2) new targets, each uniform over the free floor in straight line of sight from its
        origin (the reachable-target rule of world and tracker). A boxed-in origin gets itself."""
        pts = np.ascontiguousarray(np.asarray(origins, dtype=np.float64).reshape(-1, 2))
        return _draw_targets_many(self._space, rng, pts, int(max_tries))


def _boundary_edges(geom: shapely.Geometry) -> np.ndarray:
    """(E, 4) boundary segments of every ring (exteriors and holes) of a (multi)polygon."""
    rings = shapely.get_rings(shapely.get_parts(geom))
    out = []
    for ring in rings:
        c = shapely.get_coordinates(ring)
        out.append(np.hstack([c[:-1], c[1:]]))
    return np.vstack(out)


# ---------------------------------------------------------------------------------------------
# The world's walkers (section 5): deterministic regimes, people go around each other
# ---------------------------------------------------------------------------------------------

# Deflection angles tried, in order, when a step would overlap another walker (keep-left first).
_DEFLECT = np.radians(np.array([0.0, 30.0, -30.0, 60.0, -60.0, 90.0, -90.0]))
STUCK_STEPS = 8  # a walker blocked this many steps in a row picks a new target
_CT_RETRIES = 3  # new targets tried in one step when the step would leave the free space
_TARGET_TRIES = 2000


@_leaf
def _clear_of_others(pos, radius, a, ax, ay, bx, by):
    """The move a->b keeps walker `a` at least r_a + r_j from every other walker j (whole segment)."""
    vx, vy = bx - ax, by - ay
    vv = vx * vx + vy * vy
    span = math.sqrt(vv)
    for j in range(pos.shape[0]):
        need = radius[a] + radius[j]
        wx, wy = pos[j, 0] - ax, pos[j, 1] - ay
        reach = need + span
        if j == a or need <= 0.0 or abs(wx) >= reach or abs(wy) >= reach:
            continue
        t = 0.0
        if vv > 0.0:
            t = min(max((wx * vx + wy * vy) / vv, 0.0), 1.0)
        dx, dy = wx - t * vx, wy - t * vy
        if dx * dx + dy * dy < need * need:
            return False
    return True


@numba.njit(cache=True)
def _place(space0, space1, space_of, radius, rng0, rng1, max_tries):
    """Initial positions: uniform in each walker's free space, sequentially rejecting overlaps."""
    n = radius.shape[0]
    pos = np.full((n, 2), np.inf)
    for a in range(n):
        sp = space0 if space_of[a] == 0 else space1
        rng = rng0 if a == 0 else rng1
        placed = False
        for _ in range(max_tries):
            x, y, ok = _uniform_point(sp, rng, 1_000_000)
            if not ok:
                break
            pos[a, 0], pos[a, 1] = x, y
            if _clear_of_others(pos, radius, a, x, y, x, y):
                placed = True
                break
        if not placed:
            return pos, a
    return pos, -1


@numba.njit(cache=True)
def _walk_kernel(pos0, radius, speed, noise, space_of, space0, space1, steps, rng0, rng1, deflect):
    n = pos0.shape[0]
    out = np.empty((steps, n, 2))
    pos = pos0.copy()
    out[0] = pos
    target = np.empty((n, 2))
    stuck = np.zeros(n, dtype=np.int64)
    counts = np.zeros(3, dtype=np.int64)  # target changes, deflections, blocked steps
    cd, sd = np.cos(deflect), np.sin(deflect)
    for a in range(n):
        sp = space0 if space_of[a] == 0 else space1
        rng = rng0 if a == 0 else rng1
        target[a, 0], target[a, 1] = draw_target(sp, rng, pos[a, 0], pos[a, 1], _TARGET_TRIES)
    for t in range(1, steps):
        for a in range(n):
            sp = space0 if space_of[a] == 0 else space1
            rng = rng0 if a == 0 else rng1
            x, y = pos[a, 0], pos[a, 1]
            s = speed[a]
            # CT when the target is reached (closer than one step)
            if math.hypot(target[a, 0] - x, target[a, 1] - y) < s:
                target[a, 0], target[a, 1] = draw_target(sp, rng, x, y, _TARGET_TRIES)
                counts[0] += 1
            nu_x = noise[a] * rng.normal()
            nu_y = noise[a] * rng.normal()
            # MTT step; CT when it would enter a static occluder or leave the floor
            ok = False
            vx, vy = 0.0, 0.0
            for _ in range(_CT_RETRIES + 1):
                dx, dy = target[a, 0] - x, target[a, 1] - y
                dist = math.hypot(dx, dy)
                if dist > 0.0:
                    vx, vy = s * dx / dist + nu_x, s * dy / dist + nu_y
                else:
                    vx, vy = nu_x, nu_y
                if step_free(sp, x, y, x + vx, y + vy):
                    ok = True
                    break
                target[a, 0], target[a, 1] = draw_target(sp, rng, x, y, _TARGET_TRIES)
                counts[0] += 1
            moved = False
            if ok:
                # go around the others: deflect the step, else wait a step
                for k in range(deflect.shape[0]):
                    wx = cd[k] * vx - sd[k] * vy
                    wy = sd[k] * vx + cd[k] * vy
                    bx, by = x + wx, y + wy
                    if k > 0 and not step_free(sp, x, y, bx, by):
                        continue
                    if _clear_of_others(pos, radius, a, x, y, bx, by):
                        pos[a, 0], pos[a, 1] = bx, by
                        moved = True
                        if k > 0:
                            counts[1] += 1
                        break
            if moved:
                stuck[a] = 0
            else:
                counts[2] += 1
                stuck[a] += 1
                if stuck[a] >= STUCK_STEPS:
                    target[a, 0], target[a, 1] = draw_target(sp, rng, x, y, _TARGET_TRIES)
                    counts[0] += 1
                    stuck[a] = 0
        out[t] = pos
    return out, counts


def walk(
    spaces: tuple[FreeSpace, FreeSpace],
    space_of: np.ndarray,
    radius: np.ndarray,
    speed: np.ndarray,
    noise: np.ndarray,
    steps: int,
    rngs: tuple[np.random.Generator, np.random.Generator],
) -> tuple[np.ndarray, dict[str, int]]:
    """Random-waypoint walk of section 5 for walkers 0..A-1 (walker 0 draws from rngs[0], the rest
    from rngs[1]): (steps, A, 2) positions and event counts.

    Start: uniform in each walker's free space without overlaps. Each step, in walker order: a new
    target (line of sight, uniform) when the target is closer than one step; the step
    s (τ - x)/|τ - x| + ν, ν ~ N(0, σ² I); a new target (up to 3 per step) when the step would
    leave the free space; if the step comes closer than r_a + r_j to another walker it is deflected
    by ±30°, ±60°, ±90°, else the walker waits; after 8 blocked steps it picks a new target.
    """
    space_of = np.ascontiguousarray(space_of, dtype=np.int64)
    radius = np.ascontiguousarray(radius, dtype=np.float64)
    pos0, failed = _place(
        spaces[0].kernel_space, spaces[1].kernel_space, space_of, radius, rngs[0], rngs[1], 20_000
    )
    if failed >= 0:
        room = spaces[1].room
        raise RoomError(
            room.source,
            "crowd.count",
            f"cannot place {len(radius) - 1} people of diameter {2 * radius[-1]:g} without overlap "
            f"(walker {failed} found no room)",
        )
    if steps < 1:
        return np.empty((0, len(radius), 2)), {"target_changes": 0, "deflections": 0, "waits": 0}
    out, counts = _walk_kernel(
        pos0,
        radius,
        np.ascontiguousarray(speed, dtype=np.float64),
        np.ascontiguousarray(noise, dtype=np.float64),
        space_of,
        spaces[0].kernel_space,
        spaces[1].kernel_space,
        int(steps),
        rngs[0],
        rngs[1],
        _DEFLECT,
    )
    return out, {
        "target_changes": int(counts[0]),
        "deflections": int(counts[1]),
        "waits": int(counts[2]),
    }
