"""A run's set-up outside the tracker, phase by phase, this tree beside a baseline tree.

One quick-fidelity screening run (default paper-sim, N = 4, M = 40, 400 steps, 300 particles) per prior
mode: the Scene's visibility map, the world (`simulate_world`), the priors (`make_priors`), and the
whole run (`run_detailed`, tracker included) for scale. Each phase is timed in CPU seconds, the
median of `--repeat` seeds after a warm-up, in this process for this tree and in a child process
for the baseline tree (`--base DIR`, a `git worktree add DIR <commit>`, default /tmp/w_base),
alternating, so both see the same load. The priors of both trees are compared bit for bit.

    git worktree add /tmp/w_base 17cbedd
    python benchmarks/bench_run_setup.py [--base /tmp/w_base] [--room FILE] [--repeat 3] [--steps 400]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

MODES = ("none", "sigma-v=8", "visual-hull")


def phases(path: str, steps: int, particles: int, repeat: int) -> dict:
    """{mode: {phase: median CPU s}, mode + ' digest': priors checksum} for this interpreter's
    occplan."""
    from occplan.engine.run import run_detailed
    from occplan.model.room import load_room
    from occplan.model.scene import Scene
    from occplan.model.world import simulate_world
    from occplan.priors.produce import make_priors
    from occplan.seeding import stream
    from occplan.tracking.filter import TrackerSettings

    room = load_room(path)
    settings = TrackerSettings(n_particles=particles)
    clock = time.process_time
    out: dict = {}
    for mode in MODES:
        run_detailed(room, "n4", 40, mode, 50, 99, settings)  # compile and import
        rows: dict[str, list[float]] = {"scene": [], "world": [], "priors": [], "run": []}
        digest = []
        for seed in range(1, repeat + 1):
            t0 = clock()
            scene = Scene(room, "n4")
            _ = scene.visibility
            t1 = clock()
            trace = simulate_world(room, scene.cameras, 40, steps, seed, scene=scene)
            t2 = clock()
            pri = make_priors(trace, mode, room, stream(seed, "priors"), scene=scene)
            t3 = clock()
            run_detailed(room, "n4", 40, mode, steps, seed, settings)
            t4 = clock()
            for k, v in zip(rows, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), strict=True):
                rows[k].append(v)
            digest.append(float(np.sum(pri.means * 1.000001 + 1) + np.sum(pri.covs)))
            digest.append(
                float(np.sum(trace.occluder_positions[np.isfinite(trace.occluder_positions)]))
            )
        out[mode] = {k: float(np.median(v)) for k, v in rows.items()}
        out[mode + " digest"] = digest
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="/tmp/w_base")
    ap.add_argument("--room", default="rooms/paper-sim.toml")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--particles", type=int, default=300)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(phases(args.room, args.steps, args.particles, args.repeat)))
        return
    env = dict(os.environ, PYTHONPATH=os.path.abspath(args.base))
    cmd = [sys.executable, os.path.abspath(__file__), "--child", "--repeat", str(args.repeat),
           "--steps", str(args.steps), "--room", os.path.abspath(args.room), "--particles", str(args.particles)]  # fmt: skip
    base = json.loads(subprocess.run(cmd, env=env, check=True, capture_output=True, text=True,
                                     cwd=args.base).stdout)  # fmt: skip
    here = phases(args.room, args.steps, args.particles, args.repeat)
    print(f"{args.room} N = 4, M = 40, {args.steps} steps, {args.particles} particles; CPU s, median"
          f" of {args.repeat} seeds; base = {args.base}, load {os.getloadavg()[0]:.1f}")  # fmt: skip
    print(f"{'mode':12} {'phase':7} {'base':>7} {'now':>7} {'ratio':>6}")
    for mode in MODES:
        for ph in ("scene", "world", "priors", "run"):
            b, n = base[mode][ph], here[mode][ph]
            print(f"{mode:12} {ph:7} {b:7.3f} {n:7.3f} {b / max(n, 1e-9):5.1f}x")
        same = base[mode + " digest"] == here[mode + " digest"]
        print(f"{mode:12} world and priors the same as the base's: {same}")


if __name__ == "__main__":
    main()
