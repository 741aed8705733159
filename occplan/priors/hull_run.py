"""The grid hull of every step of a run in one compiled pass (paper 4.4): the fast path of
`occplan.priors.hull_priors.visual_hull_priors`.

Per step it does what `occplan.priors.visual_hull.hull_parts` does (the hull's cells, its
4-connected parts labelled in raster order as `scipy.ndimage.label` labels them, their moments,
the phantom rules) and, with the true positions, what the hull got right (`HullStats`), straight
from the bit-packed scan lines: no per-step Python, no (ny, nx) label image per step, and the
parts, the moments and the support rule visit only the hull's own cells. Same arithmetic in the
same order as the per-step path, so the same priors bit for bit (tests/test_hull_run.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from occplan.compiled import njit
from occplan.priors.scanline import ScanLines
from occplan.priors.visual_hull import (
    OBJECT_BLOB_MODES,
    HullGrid,
    _occupancy_into,
    _people_block_from,
)

__all__ = ["HullRun", "hull_run"]


@dataclass(frozen=True, eq=False)
class HullRun:
    """The kept parts of every step, concatenated: step t's are rows starts[t]:starts[t + 1]."""

    starts: np.ndarray  # (T + 1,) int64
    area: np.ndarray  # (P,)
    centroid: np.ndarray  # (P, 2)
    cov: np.ndarray  # (P, 2, 2) second moments plus each cell's own spread
    n_parts: np.ndarray  # (T,) parts of the raw hull
    phantoms: np.ndarray  # (T,) kept parts holding no person's centre (with the truth)
    people: int  # person-steps with a finite position
    missed: int
    merged: int
    object_parts: int


@njit(cache=True)
def _unpack(bits, t, n, w_max, out):
    for i in range(n):
        for u in range(w_max):
            out[i, u] = (bits[t, i, u >> 3] >> (7 - (u & 7))) & 1


@njit(cache=True)
def _find(parent, a):
    while parent[a] != a:
        parent[a] = parent[parent[a]]
        a = parent[a]
    return a


@njit(cache=True)
def _grow(a, need):
    if need <= a.shape[0]:
        return a
    shape = (max(2 * a.shape[0], need),) + a.shape[1:]
    b = np.empty(shape, dtype=a.dtype)
    b[: a.shape[0]] = a
    return b


@njit(cache=True)
def _hull_run(pbits, obits, w_max, lo, hi, olo, ohi, dist, columns, cells, centres, nx, ny,
              mode, t_lo, cell_var, ca, big_area, support, origin, cell, diameter,
              truth, occ_pos, obj_pos):  # fmt: skip
    """Every step's kept parts (see `hull_run`); support: 0 none, 1 certain, 2 persistent."""
    t_count, n = pbits.shape[0], pbits.shape[1]
    c_count = cells.shape[0]
    ppl = np.zeros((n, w_max), dtype=np.uint8)
    ob = np.zeros((n, w_max), dtype=np.uint8)
    pcs = np.zeros((n, w_max + 1), dtype=np.int32)
    ocs = np.zeros((n, w_max + 1), dtype=np.int32)
    obj_cams = np.zeros(n, dtype=np.bool_)
    col_lo = np.zeros((n, w_max), dtype=np.int64)
    col_hi = np.zeros((n, w_max), dtype=np.int64)
    own = np.zeros(c_count, dtype=np.bool_)
    inside = np.zeros(c_count, dtype=np.bool_)
    grid_lab = np.zeros(ny * nx, dtype=np.int32)  # provisional labels, 0 outside the hull
    cell_of_grid = np.full(ny * nx, -1, dtype=np.int64)
    for c in range(c_count):
        cell_of_grid[cells[c]] = c
    parent = np.zeros(c_count + 1, dtype=np.int64)
    final = np.zeros(c_count + 1, dtype=np.int64)
    hull_cells = np.empty(c_count, dtype=np.int64)
    part_of = np.zeros(c_count, dtype=np.int64)  # label k + 1 of each hull cell (by hull index)
    prev_kept = np.zeros(c_count, dtype=np.bool_)
    have_prev = False
    starts = np.zeros(t_count + 1, dtype=np.int64)
    out_area = np.empty(64)
    out_cen = np.empty((64, 2))
    out_cov = np.empty((64, 2, 2))
    n_parts = np.zeros(t_count, dtype=np.int64)
    phantoms = np.zeros(t_count, dtype=np.int64)
    people = 0
    missed = 0
    merged = 0
    object_parts = 0
    n_out = 0
    for t in range(t_count):
        # -- scan lines: prefix sums of people and object columns, blob ids (as hull_occupancy)
        _unpack(pbits, t, n, w_max, ppl)
        _unpack(obits, t, n, w_max, ob)
        for i in range(n):
            obj_cams[i] = False
            for u in range(w_max):
                pcs[i, u + 1] = pcs[i, u] + ppl[i, u]
                ocs[i, u + 1] = ocs[i, u] + ob[i, u]
                if ob[i, u]:
                    obj_cams[i] = True
        # -- occupancy (visual_hull's rule)
        _occupancy_into(lo, hi, olo, ohi, dist, pcs, ocs, obj_cams, mode, t_lo, own, inside)
        h = 0
        for c in range(c_count):
            if inside[c]:
                hull_cells[h] = c
                h += 1
        # -- 4-connected parts, labelled by their first cell in raster order
        n_prov = 0
        for j in range(h):
            c = hull_cells[j]
            p = cells[c]
            left = grid_lab[p - 1] if p % nx != 0 else 0
            up = grid_lab[p - nx] if p >= nx else 0
            if left == 0 and up == 0:
                n_prov += 1
                parent[n_prov] = n_prov
                grid_lab[p] = n_prov
            elif left == up:  # inside a part: no union to make
                grid_lab[p] = left
            elif left != 0 and up != 0:
                ra = _find(parent, left)
                rb = _find(parent, up)
                r = min(ra, rb)
                parent[ra] = r
                parent[rb] = r
                grid_lab[p] = r
            else:
                grid_lab[p] = left if left != 0 else up
        k = 0
        for q in range(1, n_prov + 1):
            r = _find(parent, q)
            if r == q:
                k += 1
                final[q] = k
            else:
                final[q] = final[r]
        for j in range(h):
            c = hull_cells[j]
            part_of[j] = final[grid_lab[cells[c]]]
        n_parts[t] = k
        # -- moments (visual_hull._moments, the same sums in the same cell order)
        acc = np.zeros((k, 6))
        for j in range(h):
            m = part_of[j] - 1
            c = hull_cells[j]
            x = centres[c, 0]
            y = centres[c, 1]
            acc[m, 0] += 1.0
            acc[m, 1] += x
            acc[m, 2] += y
            acc[m, 3] += x * x
            acc[m, 4] += y * y
            acc[m, 5] += x * y
        mean = np.zeros((k, 2))
        cov = np.zeros((k, 2, 2))
        area = np.empty(k)
        big = np.zeros(k, dtype=np.bool_)
        for m in range(k):
            cnt = acc[m, 0]
            mx = acc[m, 1] / cnt
            my = acc[m, 2] / cnt
            mean[m, 0] = mx
            mean[m, 1] = my
            cov[m, 0, 0] = max(acc[m, 3] / cnt - mx * mx, 0.0) + cell_var
            cov[m, 1, 1] = max(acc[m, 4] / cnt - my * my, 0.0) + cell_var
            cov[m, 0, 1] = acc[m, 5] / cnt - mx * my
            cov[m, 1, 0] = cov[m, 0, 1]
            area[m] = cnt * ca
            big[m] = area[m] >= big_area
        # -- the phantom rules (hull_parts)
        certain = np.zeros(k, dtype=np.bool_)
        if k and support != 0:
            # the lowest and highest big part each camera's column meets; a blob is certain
            # for part m when every part its columns meet is m (visual_hull._certain's rule)
            col_lo[:, :] = k
            col_hi[:, :] = -1
            for j in range(h):
                m = part_of[j] - 1
                if not big[m]:
                    continue
                c = hull_cells[j]
                for i in range(n):
                    u = columns[c, i]
                    if u >= 0:
                        col_lo[i, u] = min(col_lo[i, u], m)
                        col_hi[i, u] = max(col_hi[i, u], m)
            for i in range(n):
                u = 0
                while u < w_max:
                    if not ppl[i, u]:
                        u += 1
                        continue
                    b_lo = k
                    b_hi = -1
                    while u < w_max and ppl[i, u]:
                        b_lo = min(b_lo, col_lo[i, u])
                        b_hi = max(b_hi, col_hi[i, u])
                        u += 1
                    if b_hi >= 0 and b_lo == b_hi:
                        certain[b_lo] = True
        kept = np.zeros(k, dtype=np.bool_)
        for m in range(k):
            if support == 0 or (support == 2 and not have_prev):
                kept[m] = big[m]
            else:
                kept[m] = big[m] and certain[m]
        if support == 2 and have_prev:
            for j in range(h):
                m = part_of[j] - 1
                if prev_kept[hull_cells[j]] and big[m]:
                    kept[m] = True
        if support == 2:
            prev_kept[:] = False
            for j in range(h):
                prev_kept[hull_cells[j]] = kept[part_of[j] - 1]
            have_prev = True
        # -- what the hull got right (hull_priors._count_truth)
        if truth:
            holds = np.zeros(k, dtype=np.int64)
            for p in range(occ_pos.shape[1]):
                px = occ_pos[t, p, 0]
                py = occ_pos[t, p, 1]
                lab = 0
                if np.isfinite(px) and np.isfinite(py):
                    people += 1
                    gi = np.floor((px - origin[0]) / cell)
                    gj = np.floor((py - origin[1]) / cell)
                    if 0 <= gi < nx and 0 <= gj < ny:
                        g = int(gj) * nx + int(gi)
                        c = cell_of_grid[g]
                        if c >= 0 and inside[c]:
                            lab = final[grid_lab[g]]
                            if not kept[lab - 1]:
                                lab = 0
                if lab == 0:
                    missed += 1
                else:
                    holds[lab - 1] += 1
            ox = obj_pos[t, 0]
            oy = obj_pos[t, 1]
            obj_ok = np.isfinite(ox) and np.isfinite(oy)
            for m in range(k):
                if kept[m]:
                    if holds[m] == 0:
                        phantoms[t] += 1
                        if obj_ok:
                            dx = mean[m, 0] - ox
                            dy = mean[m, 1] - oy
                            if np.sqrt(dx * dx + dy * dy) < diameter:
                                object_parts += 1
                    elif holds[m] >= 2:
                        merged += 1
        # -- the kept parts, in label order
        n_keep = 0
        for m in range(k):
            if kept[m]:
                n_keep += 1
        out_area = _grow(out_area, n_out + n_keep)
        out_cen = _grow(out_cen, n_out + n_keep)
        out_cov = _grow(out_cov, n_out + n_keep)
        for m in range(k):
            if kept[m]:
                out_area[n_out] = area[m]
                out_cen[n_out] = mean[m]
                out_cov[n_out] = cov[m]
                n_out += 1
        starts[t + 1] = n_out
        for j in range(h):  # clear this step's labels
            grid_lab[cells[hull_cells[j]]] = 0
    return (starts, out_area[:n_out].copy(), out_cen[:n_out].copy(), out_cov[:n_out].copy(),
            n_parts, phantoms, people, missed, merged, object_parts)  # fmt: skip


_SUPPORT = {"none": 0, "certain": 1, "persistent": 2}


def hull_run(
    grid: HullGrid,
    scan_lines: ScanLines,
    diameter: float,
    occluder_positions: np.ndarray | None = None,
    object_positions: np.ndarray | None = None,
) -> HullRun:
    """The kept parts of every step's hull (`hull_parts` of each step, persistence carried over),
    and, with the true positions, the phantoms, misses and merges of `HullStats`."""
    settings = grid.settings
    t_count = scan_lines.n_steps
    truth = occluder_positions is not None
    occ = np.asarray(occluder_positions if truth else np.zeros((t_count, 0, 2)), dtype=float)
    if object_positions is not None and truth:
        obj = np.asarray(object_positions, dtype=float).reshape(-1, 2)
    else:
        obj = np.full((t_count, 2), np.nan)
    out = _hull_run(
        np.ascontiguousarray(scan_lines._people),
        np.ascontiguousarray(scan_lines._object),
        scan_lines.max_width,
        grid.lo,
        grid.hi,
        grid.object_lo,
        grid.object_hi,
        grid.distance,
        np.ascontiguousarray(grid.columns),
        grid.cells.astype(np.int64),
        np.ascontiguousarray(grid.centres),
        grid.shape[1],
        grid.shape[0],
        OBJECT_BLOB_MODES.index(settings.object_blob),
        _people_block_from(grid.geometry),
        grid.cell**2 / 12.0,
        grid.cell_area,
        settings.min_area_fraction * np.pi * diameter**2 / 4.0,
        _SUPPORT[settings.support],
        np.asarray(grid.origin, dtype=float),
        float(grid.cell),
        float(diameter),
        truth,
        np.ascontiguousarray(occ),
        np.ascontiguousarray(obj),
    )
    starts, area, cen, cov, n_parts, phantoms, people, missed, merged, object_parts = out
    return HullRun(
        starts, area, cen, cov, n_parts, phantoms, int(people), int(missed), int(merged),
        int(object_parts),
    )  # fmt: skip
