"""The occlusion region and the tail-accurate erf (issue 16): speed side by side, and RMSE_tr.

Speed: one tracker per variant (occlusion_region x erf: rectangle/fast is today's default) on
rooms/paper-sim-open.toml, N = 4 (n4), M = 40, sigma-v=8, L = 1000, the same world and seed; the
variants' steps are interleaved in rounds so that they share the machine's load, and the CPU time
per step (time.process_time) is printed with its ratio to rectangle/fast and to f4e4232 (the same
filter on the kernel of f4e4232, benchmarks/reference_kernel_f4e4232.py: "today's" step of issue
16, whose step with all of its settings must be at most 1.2x it). The "+ robust" rows add robust
priors (the mixture with the no-prior model, `robust_priors=True`).

RMSE_tr (--runs R --track-steps T): `run_once` with each region (erf fast) on Fig. 10's N = 4
sets (n4 and n4-mid), M = 40, prior sigma-v=8 (--priors: more; the region changes only the
Gaussian-prior model), seeds 0..R-1: the same worlds for both regions, a paired difference.

    python benchmarks/bench_capsule.py [--steps 150] [--rounds 5] [--runs 3 --track-steps 1000]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from occplan.engine.run import run_once
from occplan.engine.stats import t_interval
from occplan.model.room import load_room
from occplan.model.scene import Scene
from occplan.model.world import simulate_world
from occplan.priors.produce import make_priors
from occplan.seeding import stream
from occplan.tracking.filter import Tracker, TrackerSettings
from occplan.tracking.likelihood import occlusion_model_for

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = [("rectangle", "fast"), ("rectangle", "tail"), ("capsule", "fast"), ("capsule", "tail")]
# (region, erf, robust priors): issue 16's settings together, beside the four above
ALL_ON = [("capsule", "fast", True), ("capsule", "tail", True)]
F4E = ("f4e4232", "fast")  # the rectangle on f4e4232's kernel (bench_tracker's TodayGaussian)


def speed(room, steps: int, warm: int, rounds: int, seed: int) -> dict:
    scene = Scene(room, "n4")
    T = warm + steps * rounds
    trace = simulate_world(room, scene.cameras, 40, T, seed, scene=scene)
    pri = make_priors(trace, "sigma-v=8", room, stream(seed, "priors"), scene=scene)
    model = occlusion_model_for(pri.spec)
    sys.path.insert(0, str(ROOT / "benchmarks"))
    sys.path.insert(0, str(ROOT / "tests"))
    from bench_tracker import as_today

    trackers, occ = {}, {}
    keys = [*VARIANTS, F4E, *ALL_ON]
    for key in keys:
        region, erf = ("rectangle", "fast") if key == F4E else key[:2]
        robust = len(key) == 3 and key[2]
        settings = TrackerSettings(erf=erf, occlusion_region=region, robust_priors=robust)
        tr = Tracker(
            room,
            scene.cameras,
            settings,
            stream(seed, "tracker"),
            diameter=trace.diameter,
            scene=scene,
        )
        trackers[key] = tr
        occ[key] = as_today if key == F4E else (lambda o: o)
    cpu = {v: 0.0 for v in keys}
    lik = {v: 0.0 for v in keys}
    for t in range(warm):
        for v, tr in trackers.items():
            tr.step(trace.measurements[t], occ[v](tr.like.occlusion(model, *pri.at(t))))
    for r in range(rounds):
        for v, tr in trackers.items():
            lik0 = tr.likelihood_seconds
            c0 = time.process_time()
            for t in range(warm + r * steps, warm + (r + 1) * steps):
                tr.step(trace.measurements[t], occ[v](tr.like.occlusion(model, *pri.at(t))))
            cpu[v] += time.process_time() - c0
            lik[v] += tr.likelihood_seconds - lik0
    n = steps * rounds
    return {v: (1000.0 * cpu[v] / n, 1000.0 * lik[v] / n) for v in keys}


def accuracy(room, camsets, priors, runs: int, steps: int) -> list[dict]:
    rows = []
    for camset in camsets:
        scene = Scene(room, camset)
        for prior in priors:
            res = {}
            for region in ("rectangle", "capsule"):
                settings = TrackerSettings(occlusion_region=region)
                res[region] = [
                    run_once(room, camset, 40, prior, steps, seed=s, settings=settings, scene=scene)
                    for s in range(runs)
                ]
            rect = np.array([r.rmse_tr for r in res["rectangle"]])
            caps = np.array([r.rmse_tr for r in res["capsule"]])
            diff = caps - rect
            ci = t_interval(diff, signed=True) if runs > 1 else None
            lo, hi = (ci.lower, ci.upper) if ci else (np.nan, np.nan)
            rows.append(
                {
                    "cameras": camset,
                    "prior": prior,
                    "rect": rect.mean(),
                    "caps": caps.mean(),
                    "diff": diff.mean(),
                    "ci": (lo, hi),
                    "rec_rect": sum(r.recoveries for r in res["rectangle"]),
                    "rec_caps": sum(r.recoveries for r in res["capsule"]),
                }
            )
            print(rows[-1], flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=100, help="steps per variant per round")
    ap.add_argument("--warm", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--runs", type=int, default=0, help="RMSE runs per set (0: speed only)")
    ap.add_argument("--track-steps", type=int, default=1000)
    ap.add_argument("--priors", default="sigma-v=8")
    ap.add_argument("--sets", default="n4,n4-mid")
    args = ap.parse_args()
    room = load_room(ROOT / "rooms" / "paper-sim-open.toml")
    if args.rounds > 0:
        sp = speed(room, args.steps, args.warm, args.rounds, args.seed)
        base, f4e = sp[("rectangle", "fast")][0], sp[F4E][0]
        load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
        print(f"n4, M = 40, sigma-v=8, L = 1000: {args.rounds} rounds x {args.steps} steps")
        print(f"load average at the end (1, 5, 15 min): {load}")
        print("| region | erf | ms / step | lik ms / step | x rectangle/fast | x f4e4232 |")
        print("|---|---|---|---|---|---|")
        for key, (ms, lk) in sp.items():
            name = "rectangle, f4e4232's kernel" if key == F4E else key[0]
            erf = key[1] + (" + robust" if len(key) == 3 and key[2] else "")
            print(f"| {name} | {erf} | {ms:.2f} | {lk:.2f} | {ms / base:.2f} | {ms / f4e:.2f} |")
    if args.runs > 0:
        rows = accuracy(
            room, args.sets.split(","), args.priors.split(","), args.runs, args.track_steps
        )
        print(f"RMSE_tr, M = 40, {args.runs} runs x {args.track_steps} steps, seeds 0..")
        print(
            "| cameras | prior | rectangle | capsule | capsule - rectangle (95% CI) | recoveries |"
        )
        print("|---|---|---|---|---|---|")
        for r in rows:
            lo, hi = r["ci"]
            print(
                f"| {r['cameras']} | {r['prior']} | {r['rect']:.3f} | {r['caps']:.3f} | "
                f"{r['diff']:+.3f} ({lo:+.3f}, {hi:+.3f}) | {r['rec_rect']} / {r['rec_caps']} |"
            )


if __name__ == "__main__":
    main()
