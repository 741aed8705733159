"""Visual-hull priors per step (issue 7 target: under 5 ms for 8 cameras and 40 people).

Prints, for the paper room with N cameras and M people: the scan-line simulation (camera nodes) and
the cluster head (grid hull, parts, phantom rules, Gaussian fit) in ms per step, and the exact shapely
hull on the same scan lines for comparison (measured side by side in one run).

    python benchmarks/bench_visual_hull.py [--steps T] [--room FILE] [--shapely-steps S]
"""

from __future__ import annotations

import argparse
import time

from occplan.room import load_room
from occplan.scanline import scan_geometry, simulate_scan_lines
from occplan.visual_hull import (
    HullSettings,
    hull_grid,
    visual_hull_polygons,
    visual_hull_priors,
)
from occplan.world import resolve_cameras, simulate_world


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--room", default="rooms/paper-sim-open.toml")
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--shapely-steps", type=int, default=40)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    room = load_room(args.room)
    print(f"room {args.room}, {args.steps} steps (first call compiles; timed on a second call)")
    print(
        f"{'N':>2} {'M':>3} {'scan ms':>8} {'hull ms':>8} {'total ms':>9} {'shapely ms':>11} ratio"
    )
    for n, m in ((2, 40), (4, 40), (8, 10), (8, 40), (8, 60)):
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

        lines = scan()
        visual_hull_priors(grid, lines, trace.diameter)
        t0 = time.perf_counter()
        lines = scan()
        t_scan = (time.perf_counter() - t0) / args.steps
        t0 = time.perf_counter()
        visual_hull_priors(grid, lines, trace.diameter)
        t_hull = (time.perf_counter() - t0) / args.steps
        s = min(args.shapely_steps, args.steps)
        t0 = time.perf_counter()
        for t in range(s):
            visual_hull_polygons(room, geom, lines.people(t) | lines.object(t))
        t_shp = (time.perf_counter() - t0) / max(s, 1)
        print(
            f"{n:>2} {m:>3} {1e3 * t_scan:8.2f} {1e3 * t_hull:8.2f} {1e3 * (t_scan + t_hull):9.2f}"
            f" {1e3 * t_shp:11.2f} {t_shp / max(t_hull, 1e-12):5.1f}x"
        )


if __name__ == "__main__":
    main()
