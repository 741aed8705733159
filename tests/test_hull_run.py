"""The one-pass hull of a run (occplan.priors.hull_run) gives the per-step path's priors bit for bit.

The oracle is the per-step path as it was before the compiled pass (commit 17cbedd): for every
step `hull_parts` (scipy's labels, its moments, its phantom rules), the kept parts' Gaussians
repeated by area, the catch-all prior, and `_count_truth`'s phantoms, misses and merges.
"""

from __future__ import annotations

import numpy as np
import pytest

from occplan.model.room import load_room
from occplan.model.scene import Scene
from occplan.model.world import resolve_cameras, simulate_world
from occplan.priors.hull_priors import nearest_prior_rmse, visual_hull_priors
from occplan.priors.hull_run import hull_run
from occplan.priors.scanline import scan_geometry, trace_scan_lines
from occplan.priors.visual_hull import HullSettings, hull_grid, hull_parts


def _per_step_priors(grid, lines, diameter, crowd, occ=None, objects=None):
    """The pre-17cbedd `visual_hull_priors` loop: (means, covs, valid, from_hull, counts,
    phantoms per step); without `occ` (benchmarks/bench_visual_hull.py times the loop) the truth
    counts are left out (counts all 0)."""
    settings = grid.settings
    extra = (settings.size_sigma * diameter) ** 2 * np.eye(2)
    means, covs, prev = [], [], None
    counts = dict(parts=0, priors=0, phantoms=0, missed=0, merged=0, people=0, object_parts=0)
    per_step = []
    for t in range(lines.n_steps):
        parts = hull_parts(grid, lines.people(t), diameter, lines.object(t), prev)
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
        counts["parts"] += len(parts)
        counts["priors"] += int(parts.kept.sum())
        if occ is None:
            continue
        # what the hull got right (hull_priors._count_truth before the compiled pass)
        kept_label = np.concatenate(([False], parts.kept))
        idx = grid.cell_of(occ[t])
        lab = np.where(idx >= 0, parts.labels.ravel()[np.maximum(idx, 0)], 0)
        lab = np.where(kept_label[lab], lab, 0)
        holds = np.bincount(lab[lab > 0] - 1, minlength=len(parts))
        counts["people"] += int(np.isfinite(occ[t]).all(axis=1).sum())
        counts["missed"] += int((lab == 0).sum())
        phantom = parts.kept & (holds == 0)
        counts["phantoms"] += int(phantom.sum())
        counts["merged"] += int((parts.kept & (holds >= 2)).sum())
        near = np.linalg.norm(parts.centroid - objects[t][None], axis=1) < diameter
        counts["object_parts"] += int((phantom & near).sum())
        per_step.append(int(phantom.sum()))
    k_max = max(len(m) for m in means)
    t_count = lines.n_steps
    out_m = np.zeros((t_count, k_max, 2))
    out_c = np.tile(np.eye(2), (t_count, k_max, 1, 1))
    valid = np.zeros((t_count, k_max), dtype=bool)
    from_hull = np.zeros((t_count, k_max), dtype=bool)
    for t, (m, c) in enumerate(zip(means, covs, strict=True)):
        out_m[t, : len(m)] = m
        out_c[t, : len(c)] = c
        valid[t, : len(m)] = True
        from_hull[t, : len(m) - settings.catch_all] = True
    return out_m, out_c, valid, from_hull, counts, np.array(per_step)


CASES = [
    # room, cameras, people, seed, steps, settings
    ("rooms/paper-sim.toml", 4, 40, 1, 60, HullSettings()),
    ("rooms/paper-sim.toml", 8, 40, 2, 40, HullSettings(support="certain", count="one")),
    ("rooms/l-shaped.toml", 3, 10, 3, 60, HullSettings()),  # mounting heights: 2.5-D scan lines
    ("rooms/retail-store.toml", 4, 20, 4, 40, HullSettings(support="none", catch_all=2)),
    ("rooms/paper-lab.toml", 2, 5, 6, 60, HullSettings(object_blob="carve")),
]


@pytest.mark.parametrize(
    "case", CASES, ids=lambda c: f"{c[0].split('/')[-1]}-n{c[1]}-{c[5].support}"
)
def test_the_one_pass_hull_gives_the_per_step_priors_bit_for_bit(case):
    path, n, m, seed, steps, settings = case
    room = load_room(path)
    cams = resolve_cameras(room, n)
    trace = simulate_world(room, cams, m, steps, seed)
    grid = hull_grid(room, cams, trace.diameter, settings)
    lines = trace_scan_lines(trace, room, grid.geometry)
    occ, obj = trace.occluder_positions, trace.object_positions
    got = visual_hull_priors(
        grid, lines, trace.diameter, crowd=m, occluder_positions=occ, object_positions=obj
    )
    means, covs, valid, from_hull, counts, phantoms = _per_step_priors(
        grid, lines, trace.diameter, m, occ, obj
    )
    assert got.means.tobytes() == means.tobytes()
    assert got.covs.tobytes() == covs.tobytes()
    assert np.array_equal(got.valid, valid)
    assert np.array_equal(got.from_hull, from_hull)
    assert counts["priors"] > 0 and counts["phantoms"] >= 0
    for name, value in counts.items():
        assert getattr(got.stats, name) == value, name
    assert np.array_equal(got.stats.per_step["phantoms"], phantoms)


def test_steps_without_a_kept_part_keep_only_the_catch_all():
    room = load_room("rooms/paper-sim.toml")
    cams = resolve_cameras(room, 4)
    trace = simulate_world(room, cams, 0, 5, 1)  # nobody but the object: no kept part but its own
    grid = hull_grid(room, cams, trace.diameter)
    lines = trace_scan_lines(trace, room, grid.geometry)
    got = visual_hull_priors(grid, lines, trace.diameter, crowd=0)
    means, covs, valid, from_hull, _, _ = _per_step_priors(
        grid, lines, trace.diameter, 0, trace.occluder_positions, trace.object_positions
    )
    assert got.means.tobytes() == means.tobytes() and got.covs.tobytes() == covs.tobytes()
    assert np.array_equal(got.valid, valid) and np.array_equal(got.from_hull, from_hull)


def test_hull_run_holds_each_steps_kept_parts_in_label_order():
    room = load_room("rooms/paper-sim.toml")
    cams = resolve_cameras(room, 4)
    trace = simulate_world(room, cams, 40, 20, 7)
    grid = hull_grid(room, cams, trace.diameter)
    lines = trace_scan_lines(trace, room, grid.geometry)
    run = hull_run(grid, lines, trace.diameter)
    prev = None
    for t in range(lines.n_steps):
        parts = hull_parts(grid, lines.people(t), trace.diameter, lines.object(t), prev)
        prev = parts.kept_mask()
        rows = slice(run.starts[t], run.starts[t + 1])
        assert run.n_parts[t] == len(parts)
        assert np.array_equal(run.area[rows], parts.area[parts.kept])
        assert np.array_equal(run.centroid[rows], parts.centroid[parts.kept])
        assert np.array_equal(run.cov[rows], parts.cov[parts.kept])


def test_nearest_prior_rmse_is_the_numpy_formula_bit_for_bit():
    rng = np.random.default_rng(3)
    occ = rng.uniform(0, 100, (40, 12, 2))
    occ[rng.random((40, 12)) < 0.1] = np.nan  # people outside the room this step
    means = rng.uniform(0, 100, (40, 9, 2))
    valid = rng.random((40, 9)) < 0.6
    valid[5] = False  # a step without any prior: the room centre
    fallback = np.array([50.0, 50.0])
    d2 = ((occ[:, :, None, :] - means[:, None, :, :]) ** 2).sum(-1)
    best = np.where(valid[:, None, :], d2, np.inf).min(axis=2)
    best = np.where(np.isfinite(best), best, ((occ - fallback) ** 2).sum(-1))
    ok = np.isfinite(occ).all(-1)
    assert nearest_prior_rmse(means, valid, occ, fallback) == float(np.sqrt(best[ok].mean()))


def test_a_high_rooms_scan_geometry_reuses_the_scenes_visibility_map_to_the_bit():
    room = load_room("rooms/retail-store.toml")  # mounting heights: rays cut by visible polygons
    scene = Scene(room, 3)
    alone = scan_geometry(room, scene.cameras)
    shared = scan_geometry(room, scene.cameras, scene.visibility)
    assert shared.seen_lo is not None
    for name in ("widths", "ray_dirs", "wall_depth", "seen_lo", "seen_hi", "span"):
        assert getattr(shared, name).tobytes() == getattr(alone, name).tobytes(), name
    other = Scene(room, 2).visibility  # another camera set's map is not used
    assert scan_geometry(room, scene.cameras, other).seen_lo.tobytes() == alone.seen_lo.tobytes()
