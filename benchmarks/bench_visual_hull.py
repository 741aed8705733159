"""Visual-hull priors per step (issue 7 target: under 5 ms for 8 cameras and 40 people).

Prints, on a room for N = 2, 4, 8 cameras and M = 10, 40, 60 people: the camera nodes' scan-line
simulation and the cluster head's grid hull (parts, phantom rules, Gaussian fit) in ms per step,
what the hull got right (priors, phantoms, people missed), and, for N = 8 and M = 40, the exact
shapely hull on the same scan lines (side by side, in one run: read the ratio).

    python benchmarks/bench_visual_hull.py [--room FILE] [--steps T] [--shapely-steps S]
"""

from __future__ import annotations

import argparse
import time

from occplan.model.room import load_room
from occplan.model.world import resolve_cameras, simulate_world
from occplan.priors.hull_polygons import visual_hull_polygons
from occplan.priors.hull_priors import visual_hull_priors
from occplan.priors.scanline import scan_geometry, simulate_scan_lines
from occplan.priors.visual_hull import HullSettings, hull_grid


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--room", default="rooms/paper-sim-open.toml")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--shapely-steps", type=int, default=10)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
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


if __name__ == "__main__":
    main()
