"""Visual-hull priors per step (issue 7 target: under 5 ms for 8 cameras and 40 people).

Prints, on a room for N = 2, 4, 8 cameras and M = 10, 40, 60 people: the camera nodes' scan-line
simulation and the cluster head's grid hull (parts, phantom rules, Gaussian fit) in ms per step,
what the hull got right (priors, phantoms, people missed), and, for N = 8 and M = 40, the exact
shapely hull on the same scan lines (side by side, in one run: read the ratio).

Then one run's priors per phase (issue 17: `--run-room`, 1000 steps, M = 40, N = 4 and 8), CPU
seconds: the scan geometry, the hull grid, the scan lines, the priors by the per-step loop of
commit 17cbedd (`_per_step_priors`, tests/test_hull_run.py's oracle) beside the one compiled pass (`hull_run`), and
RMSE_occ by the old (T, M, K) NumPy formula beside the compiled one; `same` says whether the
priors (means, covs, valid) and RMSE_occ are equal bit for bit.

    python benchmarks/bench_visual_hull.py [--room FILE] [--steps T] [--shapely-steps S]
        [--run-room FILE] [--run-steps T] [--skip-table]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from occplan.model.room import load_room
from occplan.model.world import resolve_cameras, simulate_world
from occplan.priors.hull_polygons import visual_hull_polygons
from occplan.priors.hull_priors import nearest_prior_rmse, visual_hull_priors
from occplan.priors.scanline import scan_geometry, simulate_scan_lines, trace_scan_lines
from occplan.priors.visual_hull import HullSettings, hull_grid

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_hull_run import _per_step_priors  # noqa: E402  the oracle: the loop of 17cbedd


def _old_rmse(means, valid, occ, fallback):
    """RMSE_occ by the (T, M, K) NumPy formula of commit 17cbedd."""
    d2 = ((occ[:, :, None, :] - means[:, None, :, :]) ** 2).sum(-1)
    best = np.where(valid[:, None, :], d2, np.inf).min(axis=2)
    best = np.where(np.isfinite(best), best, ((occ - np.asarray(fallback)) ** 2).sum(-1))
    ok = np.isfinite(occ).all(-1)
    return float(np.sqrt(best[ok].mean()))


def run_phases(path: str, steps: int, seed: int) -> None:
    """One run's visual-hull priors per phase, old beside new (CPU seconds)."""
    room = load_room(path)
    clock = time.process_time
    print(f"\none run's visual-hull priors, {path}, M = 40, {steps} steps, CPU s")
    print(
        f"{'N':>2} {'geometry':>8} {'grid':>6} {'scan':>6} {'priors old':>10} {'new':>6}"
        f" {'ratio':>6} {'rmse old':>8} {'new':>6} {'all old':>8} {'new':>6} {'ratio':>6} same"
    )
    for n in (4, 8):
        cams = resolve_cameras(room, n)
        trace = simulate_world(room, cams, 40, steps, seed)
        geom = scan_geometry(room, cams)
        grid = hull_grid(room, cams, trace.diameter, HullSettings(), geometry=geom)
        lines = trace_scan_lines(trace, room, geom)
        occ, fb = trace.occluder_positions, room.free_centroid
        visual_hull_priors(grid, trace_scan_lines(trace, room, geom), trace.diameter, crowd=40)
        t0 = clock()
        geom = scan_geometry(room, cams)
        t1 = clock()
        grid = hull_grid(room, cams, trace.diameter, HullSettings(), geometry=geom)
        t2 = clock()
        lines = trace_scan_lines(trace, room, geom)
        t3 = clock()
        om, oc, ov, ofh, _, _ = _per_step_priors(grid, lines, trace.diameter, 40)
        t4 = clock()
        hp = visual_hull_priors(grid, lines, trace.diameter, crowd=40)
        t5 = clock()
        r_old = _old_rmse(om, ofh, occ, fb)
        t6 = clock()
        r_new = nearest_prior_rmse(hp.means, hp.from_hull, occ, fb)
        t7 = clock()
        same = (
            om.tobytes() == hp.means.tobytes()
            and oc.tobytes() == hp.covs.tobytes()
            and np.array_equal(ov, hp.valid)
            and r_old == r_new
        )
        base = (t1 - t0) + (t2 - t1) + (t3 - t2)
        all_old, all_new = base + (t4 - t3) + (t6 - t5), base + (t5 - t4) + (t7 - t6)
        print(
            f"{n:>2} {t1 - t0:8.3f} {t2 - t1:6.3f} {t3 - t2:6.3f} {t4 - t3:10.3f} {t5 - t4:6.3f}"
            f" {(t4 - t3) / (t5 - t4):5.1f}x {t6 - t5:8.3f} {t7 - t6:6.3f} {all_old:8.3f}"
            f" {all_new:6.3f} {all_old / all_new:5.1f}x {same}"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--room", default="rooms/paper-sim-open.toml")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--shapely-steps", type=int, default=10)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--run-room", default="rooms/paper-sim.toml")
    ap.add_argument("--run-steps", type=int, default=1000)
    ap.add_argument("--skip-table", action="store_true", help="only the one-run phases")
    args = ap.parse_args()
    if args.skip_table:
        run_phases(args.run_room, args.run_steps, args.seed)
        return
    room = load_room(args.room)
    print(f"room {args.room}, {args.steps} steps, defaults {HullSettings()}")
    print("(first call compiles; each figure is timed on a second call)")
    head = (
        f"{'N':>2} {'M':>3} {'scan ms':>8} {'hull ms':>8} {'total ms':>9} {'parts':>6}"
        f" {'kept':>5} {'gauss':>6} {'phantoms':>8} {'obj ph':>6} {'missed':>7}"
    )
    print(head)
    shapely_line = ""
    for n in (2, 4, 8):
        for m in (10, 40, 60):
            cams = resolve_cameras(room, n)
            trace = simulate_world(room, cams, m, args.steps, args.seed)
            geom = scan_geometry(room, cams)
            grid = hull_grid(room, cams, trace.diameter, HullSettings(), geometry=geom)

            def scan(geom=geom, trace=trace):
                return simulate_scan_lines(
                    geom,
                    trace.object_positions,
                    trace.occluder_positions,
                    trace.diameter,
                    trace.seed,
                )

            def hull(lines, grid=grid, trace=trace, m=m):
                return visual_hull_priors(
                    grid,
                    lines,
                    trace.diameter,
                    crowd=m,
                    occluder_positions=trace.occluder_positions,
                    object_positions=trace.object_positions,
                )

            hull(scan())
            t0 = time.perf_counter()
            lines = scan()
            t_scan = (time.perf_counter() - t0) / args.steps
            hp = hull(lines)
            t_hull = hp.stats.seconds / args.steps
            s = hp.stats.summary()
            print(
                f"{n:>2} {m:>3} {1e3 * t_scan:8.2f} {1e3 * t_hull:8.2f}"
                f" {1e3 * (t_scan + t_hull):9.2f} {hp.stats.parts / args.steps:6.1f}"
                f" {s['priors_per_step']:5.1f} {s['gaussians_per_step']:6.1f}"
                f" {s['phantoms_per_step']:8.1f} {s['object_parts_per_step']:6.2f}"
                f" {100 * s['missed_share']:6.1f}%"
            )
            if n == 8 and m == 40 and args.shapely_steps > 0:
                k = min(args.shapely_steps, args.steps)
                t0 = time.perf_counter()
                for t in range(k):
                    visual_hull_polygons(room, geom, lines.people(t))
                t_shp = (time.perf_counter() - t0) / k
                shapely_line = (
                    f"exact shapely hull, N = 8, M = 40: {1e3 * t_shp:.1f} ms per step"
                    f" ({t_shp / max(t_hull, 1e-12):.0f}x the grid hull with its priors)"
                )
    if shapely_line:
        print(shapely_line)
    run_phases(args.run_room, args.run_steps, args.seed)


if __name__ == "__main__":
    main()
