"""Perfect priors and the particle count (issue 16): runs and prints the table of
docs/reproduction.md's "Perfect priors and the particle count".

On paper-sim-open with the camera sets n4 and n4-mid and Fig. 10's crowd (M = 40), 5 runs x 4000
steps (the paper fidelity's protocol), it runs

- perfect priors with each tracker variant (`--variants`: plain = the paper's model, robust =
  `robust_priors`, ...) at L = 1000 and at L = 4000 (`--particles`);
- Fig. 10's Gaussian levels (sigma-v = the paper fidelity's `sigma_levels`) and none, plain, at
  L = 1000;

as one engine sweep (common random numbers: run r of every configuration is the world seed
run_seed(seed, r)), cached in `--store`, so running it again prints the table from the store
(the store's key holds the code fingerprint: after a code change the runs are recomputed).

Every figure printed is computed from the runs: the paired difference L = 1000 - L = 4000 of each
perfect variant (and relative to L = 4000's mean), the most recoveries in one run, perfect minus
each Gaussian level (paired, 95% Student-t interval), and none / perfect beside the paper's 2.35.

    nice -n 5 python benchmarks/perfect_priors_table.py --store /tmp/perfect.sqlite
        [--sets n4,n4-mid] [--runs 5] [--steps 4000] [--occluders 40] [--seed 0]
        [--variants plain,robust] [--particles 1000,4000] [--workers 2] [--levels 0.5,1,...]
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from dataclasses import replace
from typing import Any

import numpy as np

from occplan.engine.fidelity import PAPER
from occplan.engine.paper_analysis import PAPER as PAPER_NUMBERS
from occplan.engine.run import RunResult
from occplan.engine.stats import t_interval
from occplan.engine.store import ResultStore
from occplan.engine.sweep import RunConfig, Sweep, run_sweep
from occplan.model.room import load_room, select_mounts
from occplan.prior_spec import PriorSpec

# a variant's name -> its TrackerSettings fields (the sweep's tracker_options)
VARIANTS: dict[str, tuple[tuple[str, Any], ...]] = {
    "plain": (),
    "robust": (("robust_priors", True),),
    # soft edges (`perfect_softness`, occplan.tracking.perfect_kernels): set from --softness
    "soft": (("perfect_softness", 0.1),),
    "robust+soft": (("perfect_softness", 0.1), ("robust_priors", True)),
}


def interval(values: np.ndarray) -> str:
    i = t_interval(values, signed=True)
    return f"{i.mean:+.3f} [{i.lower:+.3f}, {i.upper:+.3f}]"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--room", default="rooms/paper-sim-open.toml")
    ap.add_argument("--sets", default="n4,n4-mid")
    ap.add_argument("--runs", type=int, default=PAPER.figures.runs)
    ap.add_argument("--steps", type=int, default=PAPER.figures.steps)
    ap.add_argument("--occluders", type=int, default=40)  # Fig. 10's crowd
    ap.add_argument("--seed", type=int, default=0)  # PaperExperiments' base seed
    ap.add_argument("--variants", default="plain,robust")
    ap.add_argument("--particles", default="1000,4000")
    ap.add_argument("--levels", default=",".join(f"{s:g}" for s in PAPER.figures.sigma_levels))
    ap.add_argument("--store", required=True)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--stored-only", action="store_true", help="print from the store only")
    ap.add_argument("--softness", type=float, default=0.1)  # σ_e of the soft variants
    ap.add_argument(
        "--reuse-version",
        default="",
        help="read the runs the store holds under these code versions (model_version, comma "
        "list) instead of recomputing them with the current code (say so beside the table)",
    )
    a = ap.parse_args()
    for v in ("soft", "robust+soft"):
        VARIANTS[v] = tuple(
            (k, a.softness if k == "perfect_softness" else x) for k, x in VARIANTS[v]
        )

    room = load_room(a.room)
    sets = {s: tuple(m.id for m in select_mounts(room, s)) for s in a.sets.split(",")}
    variants = a.variants.split(",")
    counts = [int(x) for x in a.particles.split(",")]
    base_l = counts[0]
    levels = [float(x) for x in a.levels.split(",") if x]  # "": none
    perfect = PriorSpec.of("perfect")
    gauss = [PriorSpec.sensors(s) for s in levels]
    none = PriorSpec.of("none")

    def sweep(priors: tuple[PriorSpec, ...], particles: int, opts: tuple) -> Sweep:
        return Sweep(
            room=room,
            camera_sets=tuple(sets.values()),
            priors=priors,
            crowd_sizes=(a.occluders,),
            runs=a.runs,
            steps=a.steps,
            particles=particles,
            base_seed=a.seed,
            tracker_options=opts,
        )

    # the long runs first, so that a pool of workers ends together
    sweeps = [sweep((perfect,), n, VARIANTS[v]) for n in sorted(counts)[::-1] for v in variants]
    sweeps.append(sweep((*gauss, none), base_l, ()))
    configs: list[RunConfig] = [c for s in sweeps for c in s.configs()]
    store = ResultStore(a.store)
    reused = 0
    for version in filter(None, a.reuse_version.split(",")):
        old = [replace(c, model_version=version) for c in configs]
        held = store.get_many(o.key() for o in old)
        reused += len(held)
        configs = [o if o.key() in held else c for c, o in zip(configs, old, strict=True)]
    if a.stored_only:  # print what the store holds, compute nothing
        held = store.get_many(c.key() for c in configs)
        records = [(c, RunResult.from_dict(held[c.key()])) for c in configs if c.key() in held]
        status = f"{len(records)} of {len(configs)} runs in {a.store} (nothing computed)"
    else:
        res = run_sweep(room, configs, store=store, workers=a.workers)
        records = [(r.config, r.result) for r in res.records]
        status = f"{res.computed} runs computed, {res.cached} from {a.store}"
    print(
        f"{a.room}, M = {a.occluders}, {a.runs} runs x {a.steps} steps, seed {a.seed}, "
        f"sigma_e {a.softness:g}; {status}"
        + (f" ({reused} of them under code versions {a.reuse_version})" if reused else "")
    )

    # (set, prior, particles, tracker options) -> run index -> (RMSE_tr, recoveries)
    runs: dict[tuple, dict[int, tuple[float, int]]] = defaultdict(dict)
    for c, result in records:
        key = (c.cameras, str(c.prior), c.particles, c.tracker_options)
        runs[key][c.run] = (result.rmse_tr, result.recoveries)

    def get(cams, prior, n, opts=()) -> dict[int, tuple[float, int]]:
        return runs[(cams, str(prior), n, opts)]

    def paired(x: dict, y: dict) -> np.ndarray:
        """RMSE_tr of x minus y on the runs both have (the same world seeds)."""
        both = sorted(set(x) & set(y))
        return np.array([x[i][0] - y[i][0] for i in both])

    def tr(d: dict) -> float:
        return float(np.mean([v[0] for v in d.values()])) if d else float("nan")

    def rec(d: dict) -> str:
        r = [v[1] for v in d.values()]
        return f"{sum(r)} ({max(r)})" if r else "-"

    def iv(x: np.ndarray) -> str:
        return interval(x) if len(x) > 1 else "-"

    n_runs = f"/{a.runs}"
    top = counts[-1]
    for name, cams in sets.items():
        print(f"\n### {name} ({', '.join(cams)})\n")
        nn = get(cams, none, base_l)
        print("| prior | variant | L | runs | RMSE_tr | recoveries (most in a run) |")
        print("|---|---|---|---|---|---|")
        for v in variants:
            for n in counts:
                d = get(cams, perfect, n, VARIANTS[v])
                print(f"| perfect | {v} | {n} | {len(d)}{n_runs} | {tr(d):.3f} | {rec(d)} |")
        for s in levels:
            d = get(cams, PriorSpec.sensors(s), base_l)
            print(
                f"| sigma-v={s:g} | plain | {base_l} | {len(d)}{n_runs} | {tr(d):.3f} | {rec(d)} |"
            )
        print(f"| none | plain | {base_l} | {len(nn)}{n_runs} | {tr(nn):.3f} | {rec(nn)} |")

        print(
            f"\nperfect, L = {base_l} against L = {top} (paired; target: within 5%; "
            f"at most 1 recovery per run):\n"
        )
        print(
            f"| variant | L{base_l} - L{top} [95%] | relative | within 5% "
            f"| most recoveries in a run, L{base_l} | at most 1 |"
        )
        print("|---|---|---|---|---|---|")
        for v in variants:
            lo, hi = get(cams, perfect, base_l, VARIANTS[v]), get(cams, perfect, top, VARIANTS[v])
            diff = paired(lo, hi)
            both = set(lo) & set(hi)
            rel = diff.mean() / np.mean([hi[i][0] for i in both]) if both else float("nan")
            most = max((x[1] for x in lo.values()), default=-1)
            print(
                f"| {v} | {iv(diff)} | {rel:+.1%} | {'yes' if abs(rel) <= 0.05 else 'no'} "
                f"| {most} | {'yes' if 0 <= most <= 1 else 'no'} |"
            )

        ratios = ", ".join(
            f"{v} {tr(nn) / tr(get(cams, perfect, base_l, VARIANTS[v])):.2f}" for v in variants
        )
        paper = PAPER_NUMBERS["fig10_ratio_none_perfect"]
        print(f"\nnone / perfect (L = {base_l}): {ratios} (paper, Fig. 10: {paper})")
        if not levels:
            continue
        print(f"\nperfect (L = {base_l}) - each Gaussian level, paired [95%]; target: below 0:\n")
        print("| sigma-v | " + " | ".join(f"perfect {v}" for v in variants) + " |")
        print("|---|" + "---|" * len(variants))
        for s in levels:
            g = get(cams, PriorSpec.sensors(s), base_l)
            cells = [iv(paired(get(cams, perfect, base_l, VARIANTS[v]), g)) for v in variants]
            print(f"| {s:g} | " + " | ".join(cells) + " |")
        for v in variants:
            p = get(cams, perfect, base_l, VARIANTS[v])
            diffs = [paired(p, get(cams, PriorSpec.sensors(s), base_l)) for s in levels]
            beats = all(len(x) and x.mean() < 0 for x in diffs)
            sure = all(len(x) > 1 and t_interval(x, signed=True).upper < 0 for x in diffs)
            print(
                f"perfect {v}: below every Gaussian level on the mean: {'yes' if beats else 'no'}; "
                f"every upper 95% bound below 0: {'yes' if sure else 'no'}"
            )


if __name__ == "__main__":
    main()
