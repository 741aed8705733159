"""Visibility regions (paper 4.3): the arrangement of the visible polygons over the free floor, each
region a connected part of it seen by exactly one camera set (the empty set included).

The overlay is GEOS's snap-rounding overlay (`grid_size`) in coordinates local to the free floor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from occplan.errors import OccplanError, ParameterError
from occplan.model.visible_polygons import translate

SLIVER = 1e-12  # x free-floor area: pieces of the arrangement smaller than this are numerical noise


@dataclass(frozen=True)
class Region:
    """A maximal connected part of the free floor seen by exactly the same set of cameras."""

    id: int
    cameras: tuple[int, ...]  # indices into the VisibilityMap's cameras
    polygon: shapely.Geometry

    @property
    def area(self) -> float:
        return float(self.polygon.area)

    @property
    def centroid(self) -> tuple[float, float]:
        c = self.polygon.centroid
        return (float(c.x), float(c.y))


def arrangement(
    free: shapely.Geometry,
    visible: tuple[shapely.Geometry, ...],
    grid: float,
    max_crossings: int | None = None,
) -> tuple[Region, ...]:
    """The regions: the boundaries of the free floor and of the visible polygons, noded with
    snap-rounding on `grid` (robust) in coordinates local to the free floor (its centroid,
    rounded) and polygonised into faces; each face is labelled by the cameras whose polygon holds
    an inner point of it, and the faces of one label are merged and split into connected parts.

    Checked: the regions' areas sum to the free floor's, and those holding camera i to its
    visible polygon's (a face wrongly merged across a polygon's edge breaks that); otherwise the
    arrangement is redone on a 100 and then 10^4 times coarser grid."""
    size = math.hypot(*(np.subtract(free.bounds[2:], free.bounds[:2])))
    step = 10.0 ** math.floor(math.log10(size))  # a round offset keeps decimal vertices on the grid
    center = np.round(np.asarray(free.centroid.coords[0]) / step) * step
    geoms = translate(np.array([free, *visible], dtype=object), -center)
    want = np.append(shapely.area(geoms[1:]), free.area)
    edges = _interior_edges(geoms[1:], geoms[0], 4 * grid)
    if max_crossings is not None and _count_crossings(edges, max_crossings) > max_crossings:
        raise ParameterError(
            "cameras",
            f"regions of {len(visible)} cameras: their visible polygons' edges cross more than "
            f"{max_crossings:,} times (the limit: about a minute of overlay; the static occluders "
            "multiply the shadow edges); choose fewer cameras, or "
            "build_visibility(..., max_region_crossings=None)",
        )
    for g in (grid, 1e2 * grid, 1e4 * grid):
        if g != grid:
            edges = _interior_edges(geoms[1:], geoms[0], 4 * g)
        pieces = _label_faces(geoms, edges, g, SLIVER * free.area)
        got = np.zeros(len(visible) + 1)
        for cams, poly in pieces:
            got[[*cams, -1]] += poly.area
        tol = 1e-9 * free.area + 8 * g * np.append(shapely.length(geoms[1:]), free.length)
        if (np.abs(got - want) <= tol).all():
            break
    else:
        raise OccplanError(
            f"visibility regions: the arrangement's areas ({got.tolist()}) are not the visible "
            f"polygons' and the free floor's ({want.tolist()}) on any grid (please report the room)"
        )
    pieces.sort(key=lambda sp: (len(sp[0]), sp[0], -sp[1].area))
    polys = translate(np.array([p for _, p in pieces], dtype=object), center)
    return tuple(Region(k, s, p) for k, ((s, _), p) in enumerate(zip(pieces, polys, strict=True)))


def _label_faces(
    geoms: np.ndarray, edges: np.ndarray, grid: float, tiny: float
) -> list[tuple[tuple[int, ...], shapely.Geometry]]:
    """(camera set, polygon) of every connected region; geoms = [free floor, *visible], edges
    the visible polygons' edges off the walls (`_interior_edges`)."""
    free, visible = geoms[0], geoms[1:]
    lines = np.append(edges, shapely.boundary(free))
    noded = shapely.get_parts(shapely.union_all(lines, grid_size=grid))
    faces = shapely.get_parts(shapely.polygonize(noded))
    faces = faces[shapely.area(faces) > tiny]
    inner = shapely.get_coordinates(shapely.point_on_surface(faces))
    on_floor = shapely.contains_xy(free, *inner.T)
    faces, inner = faces[on_floor], inner[on_floor]
    labels = np.zeros((len(faces), len(visible)), dtype=bool)
    for i, v in enumerate(visible):
        if not v.is_empty:
            shapely.prepare(v)
            labels[:, i] = shapely.contains_xy(v, *inner.T)
    codes = np.packbits(labels, axis=1)
    order = np.lexsort(codes.T[::-1]) if codes.shape[1] else np.arange(len(faces))
    codes, faces, labels = codes[order], faces[order], labels[order]
    new = np.ones(len(faces), dtype=bool)
    new[1:] = (codes[1:] != codes[:-1]).any(axis=1)
    starts = np.flatnonzero(new)
    out = []
    for s, e in zip(starts, np.append(starts[1:], len(faces)), strict=True):
        key = tuple(np.flatnonzero(labels[s]).tolist())
        if e - s == 1:
            parts = [faces[s]]
        else:
            try:  # faces of a polygonisation share exact edges: a coverage
                merged = shapely.coverage_union_all(faces[s:e])
            except shapely.errors.GEOSException:
                merged = shapely.union_all(faces[s:e], grid_size=grid)
            parts = shapely.get_parts(merged)
        out += [(key, p) for p in parts if shapely.get_type_id(p) == 3 and p.area > tiny]
    return out


def _interior_edges(visible: np.ndarray, free: shapely.Geometry, tol: float) -> np.ndarray:
    """The edges of the visible polygons as segments, less those on the free floor's boundary
    (within `tol`: the walls every camera's polygon runs along would otherwise be noded once per
    camera); the ends of the others that lie on a wall are put exactly on it, so that the noding
    joins them to the wall."""
    rings = shapely.get_rings(shapely.get_parts(visible))
    xy, ring = shapely.get_coordinates(rings, return_index=True)
    same = ring[1:] == ring[:-1]
    a, b = xy[:-1][same], xy[1:][same]
    wxy, wring = shapely.get_coordinates(
        shapely.get_rings(shapely.get_parts(free)), return_index=True
    )
    same = wring[1:] == wring[:-1]
    wa, wb = wxy[:-1][same], wxy[1:][same]
    tree = shapely.STRtree(shapely.linestrings(np.stack([wa, wb], axis=1)))

    def on_wall(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # (which, nearest wall edge)
        i, w = tree.query_nearest(shapely.points(p), max_distance=tol, all_matches=False)
        return i, w

    wall = np.ones(len(a), dtype=bool)
    for p in (a, b, (a + b) / 2):
        near = np.zeros(len(a), dtype=bool)
        near[on_wall(p)[0]] = True
        wall &= near
    a, b = a[~wall].copy(), b[~wall].copy()
    for p in (a, b):
        i, w = on_wall(p)
        d = wb[w] - wa[w]
        t = np.clip(((p[i] - wa[w]) * d).sum(1) / np.maximum((d * d).sum(1), 1e-300), 0.0, 1.0)
        p[i] = wa[w] + t[:, None] * d
    return shapely.linestrings(np.stack([a, b], axis=1))


def _count_crossings(edges: np.ndarray, stop: int | None, block: int = 4096) -> int:
    """How many pairs of `edges` (segments) meet, counted until past `stop` (None: all)."""
    tree = shapely.STRtree(edges)
    total = 0
    for k in range(0, len(edges), block):
        i, j = tree.query(edges[k : k + block], predicate="intersects")
        total += int(np.count_nonzero(j > i + k))  # each pair once, not an edge with itself
        if stop is not None and total > stop:
            break
    return total
