"""Wall time of one simulated world (issue 3 target: < 1 s for 4000 steps x 40 people x 8 cameras on
one core), split into motion, visibility map and measurements. Best of --repeat runs after a warm-up
(numba compiles or loads its cache on the warm-up).

    python benchmarks/bench_world.py [--steps 4000] [--people 40] [--cameras 8] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from occplan.model.room import load_room
from occplan.model.scene import Scene
from occplan.model.visibility import build_visibility
from occplan.model.world import measure, resolve_cameras, simulate_motion, simulate_world

ROOMS = Path(__file__).resolve().parents[1] / "rooms"
NAMES = ("paper-sim", "paper-sim-open", "retail-store", "l-shaped", "airport-lounge")


def best(fn, repeat: int) -> tuple[float, object]:
    out, times = None, []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--people", type=int, default=40)
    ap.add_argument("--cameras", default="8")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    T, M = args.steps, args.people
    print(f"world: {T} steps, {M} people, cameras {args.cameras}; best of {args.repeat} (seconds)")
    print(f"{'room':<16}{'total':>8}{'motion':>8}{'vis map':>9}{'measure':>9}  µs/person-step")
    for name in NAMES:
        path = ROOMS / f"{name}.toml"
        if path.exists():
            room = load_room(path)
            row = bench_room(
                room, resolve_cameras(room, args.cameras), T, M, args.seed, args.repeat
            )
            print(
                f"{name:<16}"
                + "".join(f"{v:{w}.3f}" for v, w in zip(row, (8, 8, 9, 9), strict=True)),
                end="",
            )
            print(f"  {1e6 * row[1] / (T * (M + 1)):8.2f}")


def bench_room(room, cams, T: int, M: int, seed: int, repeat: int) -> tuple[float, ...]:
    """(total, motion, visibility map, measurements) seconds for one room. The total derives the
    room's geometry (visibility map, free floor) as a run does; motion walks a scene's free floor
    built before (the walk alone)."""
    simulate_world(room, cams, M, 50, seed)  # warm-up
    total, _ = best(lambda: simulate_world(room, cams, M, T, seed), repeat)
    scene = Scene(room, cams)
    t_motion, motion = best(lambda: simulate_motion(room, M, T, seed, scene=scene), repeat)
    t_vis, vis = best(lambda: build_visibility(room, cams), repeat)
    x, occ, D = motion.object_positions, motion.occluder_positions, motion.diameter
    t_meas, _ = best(lambda: measure(room, cams, x, occ, D, seed, vis), repeat)
    return total, t_motion, t_vis, t_meas


if __name__ == "__main__":
    main()
