"""Robust priors and the shadow-aware proposal (issue 16): RMSE_tr, recoveries and step time of
tracker variants against the plain tracker (the paper's model), per prior mode.

Variants (`--variants`, ';'-separated): `robust` (robust_priors=True), `shadow=A` (shadow_share=A),
`robust+shadow=A`, `forget=G` (robust with robust_forgetting=G), `weight=G:I:B:C` (robust with
γ = G, instant I (0/1), offset b = B, all-miss class C of `robust.PriorReliability`;
`weight=0.8:0:0:shared` is the matched model of commit 602b83a, `weight=0.5:1:-2.3:shared` the
default since 201eabc). The paper-sim N = 4 screen of docs/tracker.md ("The sceptical, instant
weight") was run with these settings by a one-off script with the same seeds (run_seed(0, r)):

    python benchmarks/bench_robust.py --room rooms/paper-sim.toml --occluders 40 --runs 5 \
        --seed 0 --priors visual-hull --variants "weight=0.8:0:0:shared;weight=0.5:1:-2.3:shared"

Every run r uses the world seed run_seed(seed, r) for every configuration (common random numbers),
so the differences are paired; each is printed with its two-sided 95% Student-t interval
(`occplan.engine.stats.t_interval(signed=True)`). Step time is CPU time of this process (the machine
is shared) of the tracker alone (world and priors excluded), each variant's over the plain
tracker's, side by side in the same process.

    python benchmarks/bench_robust.py [--room rooms/paper-sim-open.toml] [--cameras 4]
        [--occluders 40] [--runs 3] [--steps 2000] [--seed 11] [--priors visual-hull,perfect]
        [--variants robust] [--particles 1000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from occplan.engine.stats import t_interval
from occplan.model.room import load_room
from occplan.model.scene import Scene
from occplan.model.world import simulate_world
from occplan.prior_spec import PriorSpec
from occplan.priors.produce import make_priors
from occplan.seeding import run_seed, stream
from occplan.tracking import filter as filter_module
from occplan.tracking import robust
from occplan.tracking.filter import TrackerSettings, track


def variant_settings(name: str, particles: int) -> TrackerSettings:
    kw: dict = {"n_particles": particles}
    for part in filter(None, name.split("+")):
        if part.startswith("weight="):  # the reliability's options: see reliability_factory
            kw["robust_priors"] = True
            kw["robust_forgetting"] = float(part.split("=", 1)[1].split(":")[0])
        elif part == "robust":
            kw["robust_priors"] = True
        elif part.startswith("shadow="):
            kw["shadow_share"] = float(part.split("=", 1)[1])
        elif part.startswith("forget="):  # robust with another forgetting γ
            kw["robust_priors"] = True
            kw["robust_forgetting"] = float(part.split("=", 1)[1])
        elif part != "plain":
            raise SystemExit(f"unknown variant part {part!r}")
    return TrackerSettings(**kw)


def reliability_factory(name: str):
    """The `PriorReliability` the filter builds for a variant with `weight=G:I:B:C` (None: the
    default one)."""
    for part in name.split("+"):
        if part.startswith("weight="):
            _, inst, off, cls = part.split("=", 1)[1].split(":")
            return lambda g, floor: robust.PriorReliability(
                g, floor, miss_class=cls, instant=inst == "1", offset=float(off)
            )
    return None


def one(room, scene, m, prior, steps, seed, settings, factory=None):
    """RMSE_tr, recoveries, the tracker's CPU seconds alone, mean w: as `run_detailed` does it.
    `factory`: the filter's PriorReliability for this run (reliability_factory)."""
    trace = simulate_world(room, scene.cameras, m, steps, seed, scene=scene)
    pri = make_priors(trace, PriorSpec.of(prior), room, stream(seed, "priors"), scene=scene)
    c0 = time.process_time()
    default = filter_module.PriorReliability
    filter_module.PriorReliability = factory or default
    try:
        res = track(room, scene.cameras, trace, pri, settings, stream(seed, "tracker"), scene=scene)
    finally:
        filter_module.PriorReliability = default
    cpu = time.process_time() - c0
    w = res.prior_weights
    return res.rmse_tr, res.recoveries, cpu, (np.nan if w is None else float(w.mean()))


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
    ap.add_argument("--variants", default="robust")
    ap.add_argument("--particles", type=int, default=1000)
    a = ap.parse_args()
    room = load_room(a.room)
    cams = int(a.cameras) if a.cameras.isdigit() else a.cameras
    scene = Scene(room, cams)
    priors = a.priors.split(",")
    variants = ["plain", *a.variants.split(";")]
    sets = {v: variant_settings(v, a.particles) for v in variants}
    print(
        f"{a.room} cameras {a.cameras}, M = {a.occluders}, {a.runs} runs x {a.steps} steps, "
        f"seed {a.seed}, L = {a.particles}"
    )
    none = []
    res: dict[tuple[str, str], list] = {(p, v): [] for p in priors for v in variants}
    for r in range(a.runs):
        seed = run_seed(a.seed, r)
        none.append(one(room, scene, a.occluders, "none", a.steps, seed, sets["plain"]))
        for p in priors:
            for v in variants:
                fac = reliability_factory(v)
                res[(p, v)].append(one(room, scene, a.occluders, p, a.steps, seed, sets[v], fac))
    base = np.array([x[0] for x in none])
    print(f"none: RMSE_tr {base.mean():.3f} (runs {' '.join(f'{v:.2f}' for v in base)})")
    print(
        "| prior | variant | RMSE_tr | variant - plain | variant - none | recoveries "
        "| mean w | CPU time / plain's |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for p in priors:
        plain = res[(p, "plain")]
        tp = np.array([x[0] for x in plain])
        for v in variants:
            runs = res[(p, v)]
            tv = np.array([x[0] for x in runs])
            rec = sum(x[1] for x in runs)
            ratio = sum(x[2] for x in runs) / sum(x[2] for x in plain)
            wbar = np.mean([x[3] for x in runs])
            diff = interval(tv - tp) if v != "plain" else "-"
            print(
                f"| {p} | {v} | {tv.mean():.3f} | {diff} | {interval(tv - base)} | {rec} "
                f"| {wbar:.3f} | {ratio:.2f}x |"
            )


if __name__ == "__main__":
    main()
