"""The exact visual hull (shapely) and uniform occluder priors over its parts (paper 4.4).

`visual_hull_polygons` intersects, over cameras, (the union of a camera's cones) ∪ (the floor it
cannot see), as polygons: for plots, for the paper's suggested uniform prior and as the reference the
grid hull of `occplan.priors.visual_hull` is tested against. `polygon_moments` gives a uniform
density's area, centroid and covariance; `occlusion_probability_uniform` (polygons) and
`occlusion_probability_cells` (grid parts) give q_s^m(x) of eq. 4 for centres uniform over a part.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import shapely

from occplan.compiled import njit
from occplan.model.room import Room
from occplan.model.visibility import build_visibility
from occplan.priors.scanline import ScanGeometry, find_blobs
from occplan.priors.visual_hull import HullGrid, HullParts

__all__ = [
    "fan_polygons",
    "occlusion_probability_cells",
    "occlusion_probability_uniform",
    "polygon_moments",
    "visual_hull_polygons",
]


def fan_polygons(geometry: ScanGeometry) -> list[shapely.Geometry]:
    """Each camera's visible floor at column resolution: the fan of its column rays (wall depths).
    With mounting heights each ray runs to its last seen point: the fan includes the blind disk and
    the bounded shadows (the visible polygons have them exactly)."""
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
