"""Robust priors (issue 16): RMSE_tr, recoveries and step time with `robust_priors` off and on.

Every run r uses the world seed run_seed(seed, r) for every configuration (common random numbers),
so the differences are paired; each is printed with its two-sided 95% Student-t interval
(`occplan.engine.stats.t_interval(signed=True)`). Step time is CPU time of this process (the machine
is shared), the robust run's over the plain run's, side by side in the same process.

    python benchmarks/bench_robust.py [--room rooms/paper-sim-open.toml] [--cameras 4]
        [--occluders 40] [--runs 3] [--steps 2000] [--seed 11] [--priors visual-hull,perfect]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from occplan.engine.run import run_detailed
from occplan.engine.stats import t_interval
from occplan.model.room import load_room
from occplan.model.scene import Scene
from occplan.seeding import run_seed
from occplan.tracking.filter import TrackerSettings


def one(room, scene, m, prior, steps, seed, robust):
    settings = TrackerSettings(robust_priors=robust)
    c0 = time.process_time()
    d = run_detailed(room, scene.cameras, m, prior, steps, seed, settings, scene=scene)
    cpu = time.process_time() - c0
    w = d.track.prior_weights
    return d.result.rmse_tr, d.result.recoveries, cpu, (np.nan if w is None else float(w.mean()))


def interval(values) -> str:
    i = t_interval(values, signed=True)
    return f"{i.mean:+.3f} [{i.lower:+.3f}, {i.upper:+.3f}]"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--room", default="rooms/paper-sim-open.toml")
    ap.add_argument("--cameras", default="4")
    ap.add_argument("--occluders", type=int, default=40)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--priors", default="visual-hull,perfect")
    a = ap.parse_args()
    room = load_room(a.room)
    cams = int(a.cameras) if a.cameras.isdigit() else a.cameras
    scene = Scene(room, cams)
    priors = a.priors.split(",")
    print(
        f"{a.room} cameras {a.cameras}, M = {a.occluders}, {a.runs} runs x {a.steps} steps, "
        f"seed {a.seed}, L = {TrackerSettings().n_particles}"
    )
    none = []
    res: dict[tuple[str, bool], list] = {(p, r): [] for p in priors for r in (False, True)}
    for r in range(a.runs):
        seed = run_seed(a.seed, r)
        none.append(one(room, scene, a.occluders, "none", a.steps, seed, False))
        for p in priors:
            for robust in (False, True):
                res[(p, robust)].append(one(room, scene, a.occluders, p, a.steps, seed, robust))
    base = np.array([x[0] for x in none])
    print(f"none: RMSE_tr {base.mean():.3f} (runs {' '.join(f'{v:.2f}' for v in base)})")
    print(
        "| prior | RMSE_tr plain | RMSE_tr robust | robust - plain | robust - none | plain - none "
        "| recoveries plain/robust | mean w | CPU time robust/plain |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for p in priors:
        plain, rob = res[(p, False)], res[(p, True)]
        tp, tr = np.array([x[0] for x in plain]), np.array([x[0] for x in rob])
        rp, rr = sum(x[1] for x in plain), sum(x[1] for x in rob)
        ratio = sum(x[2] for x in rob) / sum(x[2] for x in plain)
        wbar = np.mean([x[3] for x in rob])
        print(
            f"| {p} | {tp.mean():.3f} | {tr.mean():.3f} | {interval(tr - tp)} "
            f"| {interval(tr - base)} | {interval(tp - base)} | {rp}/{rr} | {wbar:.3f} "
            f"| {ratio:.2f}x |"
        )


if __name__ == "__main__":
    main()
