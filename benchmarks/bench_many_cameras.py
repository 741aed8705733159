"""Tracker step with many cameras that all see the floor (issue 17): a 30 m x 20 m hall built in
code, 32 cameras on the walls (every 3.1 m of the perimeter, aimed at the centre, 170° field of
view: each sees the whole floor), a crowd of 57 (D = 0.5 m), L = 1000, Gaussian priors.

Prints ms per ASIR step (CPU time of this process) for today's kernel and, side by side in the same
run on the same world, the kernel of f4e4232 (benchmarks/reference_kernel_f4e4232.py) at a smaller
particle count (its step is exponential in the cameras that miss: at L = 1000 a step takes
seconds and its subset tables 2^|Z'| x K floats), the particles' largest count of missing cameras,
and the peak resident memory of the process.

    python benchmarks/bench_many_cameras.py [--steps 20] [--prior sigma-v=8] [--today-steps 3]
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_tracker import as_today  # noqa: E402

from occplan.model.room import room_from_dict  # noqa: E402
from occplan.model.scene import Scene  # noqa: E402
from occplan.model.world import simulate_world  # noqa: E402
from occplan.priors.produce import make_priors  # noqa: E402
from occplan.seeding import stream  # noqa: E402
from occplan.tracking.filter import Tracker, TrackerSettings  # noqa: E402
from occplan.tracking.likelihood import occlusion_model_for  # noqa: E402

W, H = 30.0, 20.0


def wall_points(n: int) -> list[tuple[float, float]]:
    """n points evenly along the perimeter of the W x H rectangle, half a spacing from a corner."""
    per = 2 * (W + H)
    out = []
    for k in range(n):
        s = (k + 0.5) * per / n
        if s < W:
            out.append((s, 0.0))
        elif s < W + H:
            out.append((W, s - W))
        elif s < 2 * W + H:
            out.append((W - (s - W - H), H))
        else:
            out.append((0.0, H - (s - 2 * W - H)))
    return out


def hall(n_cams: int = 32, crowd: int = 57) -> dict:
    mounts = [
        {"id": f"c{k + 1}", "position": list(p), "aim_at": [W / 2, H / 2]}
        for k, p in enumerate(wall_points(n_cams))
    ]
    return {
        "format": "occplan-room/1",
        "name": f"Hall {W:.0f} m x {H:.0f} m, {n_cams} wall cameras",
        "units": "m",
        "time_step_s": 1.0,
        "floor": {"outline": [[0, 0], [W, 0], [W, H], [0, H]]},
        "camera_model": {
            "fov_deg": 170.0,
            "image_width_px": 1280,
            "sigma_pos": 0.05,
            "sigma_theta": 0.01,
            "sigma_read_px": 2.0,
            "max_range": 0,
            "cost": 1.0,
        },
        "mounts": mounts,
        "camera_sets": [{"id": "wall-ring", "mounts": [m["id"] for m in mounts]}],
        "crowd": {"count": crowd, "diameter": 0.5, "speed": 0.5, "motion_noise": 0.15},
        "target": {"speed": 0.5, "motion_noise": 0.15},
    }


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def timed(room, scene, trace, pri, model, particles, steps, warm, seed, today=False):
    settings = TrackerSettings(n_particles=particles)
    tr = Tracker(
        room, scene.cameras, settings, stream(seed, "tracker"), diameter=trace.diameter, scene=scene
    )
    occ = [tr.like.occlusion(model, *pri.at(t)) for t in range(warm + steps)]
    if today:
        occ = [as_today(o) for o in occ]
    nz_max = 0
    spent = 0.0
    for t in range(warm + steps):
        z = trace.measurements[t]
        if t >= warm:
            vis = tr.like.visible(tr.predicted())
            nz_max = max(nz_max, int(np.max((vis & ~np.isfinite(z)).sum(axis=1))))
        c0 = time.process_time()
        tr.step(z, occ[t])
        if t >= warm:
            spent += time.process_time() - c0
    return 1000.0 * spent / steps, nz_max


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--warm", type=int, default=5)
    ap.add_argument("--prior", default="sigma-v=8")
    ap.add_argument("--particles", type=int, default=1000)
    ap.add_argument("--today-particles", type=int, default=200)
    ap.add_argument("--today-steps", type=int, default=3, help="0: skip the f4e4232 kernel")
    ap.add_argument("--cameras", type=int, default=32)
    ap.add_argument("--crowd", type=int, default=57)
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()
    room = room_from_dict(hall(args.cameras, args.crowd), "<hall>")
    scene = Scene(room, "wall-ring")
    T = args.warm + max(args.steps, args.today_steps)
    trace = simulate_world(room, scene.cameras, args.crowd, T, args.seed, scene=scene)
    pri = make_priors(trace, args.prior, room, stream(args.seed, "priors"), scene=scene)
    model = occlusion_model_for(pri.spec)
    seen = np.isfinite(trace.measurements).sum(axis=1)
    print(
        f"hall {W:.0f} x {H:.0f} m, N = {args.cameras}, M = {args.crowd}, prior {args.prior}; "
        f"cameras detecting the target per step: median {np.median(seen):.0f}, min {seen.min()}"
    )
    ms, nz = timed(room, scene, trace, pri, model, args.particles, args.steps, args.warm, args.seed)
    print(
        f"today   L = {args.particles:5d}: {ms:9.2f} ms/step  (max missing cameras per particle "
        f"{nz}; peak RSS {peak_mb():.0f} MB)"
    )
    if args.today_steps > 0:
        ms_small, _ = timed(
            room, scene, trace, pri, model, args.today_particles, args.today_steps, args.warm,
            args.seed,
        )  # fmt: skip
        ms_t, nz_t = timed(
            room, scene, trace, pri, model, args.today_particles, args.today_steps, args.warm,
            args.seed, today=True,
        )  # fmt: skip
        print(
            f"f4e4232 L = {args.today_particles:5d}: {ms_t:9.2f} ms/step  (today at the same L: "
            f"{ms_small:.2f} ms/step, ratio {ms_t / ms_small:.0f}x; max missing {nz_t}; "
            f"peak RSS {peak_mb():.0f} MB)"
        )
    print(f"target: <= 10 ms/step at L = 1000 (N = 32, M = 57): {ms:.2f} ms")


if __name__ == "__main__":
    main()
