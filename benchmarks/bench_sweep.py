"""Wall time of the full Fig. 10 protocol, and of the same sweep again with the store in place.

Protocol (issue 5): paper-sim-open.toml, N = 4 (camera set n4), M = 40, L = 1000, T = 4000, 5 runs,
priors perfect and none plus the reproduction's σ_v levels (at least six). Targets on this 2-core
machine: under 5 minutes, and under 5 seconds for the repeat.

    python benchmarks/bench_sweep.py                # the full protocol (minutes; use an idle machine)
    python benchmarks/bench_sweep.py --steps 200 --particles 200 --runs 2   # a smoke run
    python benchmarks/bench_sweep.py --executor dask --workers 2
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from occplan.engine.executors import default_workers, make_executor
from occplan.engine.fidelity import FIDELITIES
from occplan.engine.store import ResultStore
from occplan.engine.sweep import Sweep, run_sweep
from occplan.model.bundled import rooms_dir
from occplan.model.room import load_room, select_mounts
from occplan.output.progress import RichProgress


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--particles", type=int, default=1000)
    ap.add_argument("--executor", default="local", choices=("local", "dask"))
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--store", type=Path, default=None, help="default: a fresh temporary store")
    args = ap.parse_args()

    room = load_room(rooms_dir() / "paper-sim-open.toml")
    levels = FIDELITIES["paper"].figures.sigma_levels
    priors = ("perfect", *(f"sigma-v={s:g}" for s in levels), "none")
    sweep = Sweep(
        room=room,
        camera_sets=(tuple(m.id for m in select_mounts(room, 4)),),
        priors=priors,
        crowd_sizes=(40,),
        runs=args.runs,
        steps=args.steps,
        particles=args.particles,
    )
    n = len(sweep.configs())
    workers = args.workers or default_workers()
    print(
        f"Fig. 10 protocol: N = 4 {sweep.camera_sets[0]}, M = 40, L = {args.particles}, "
        f"T = {args.steps}, {args.runs} runs, {len(priors)} priors ({len(levels)} σ_v levels) "
        f"= {n} runs on {args.executor} x {workers} workers"
    )
    with tempfile.TemporaryDirectory() as tmp:
        path = args.store or Path(tmp) / "bench.sqlite"
        with ResultStore(path) as store, make_executor(args.executor, workers) as ex:
            t0 = time.perf_counter()
            first = run_sweep(room, sweep, store=store, executor=ex, progress=RichProgress())
            t_first = time.perf_counter() - t0
        with ResultStore(path) as store:
            t0 = time.perf_counter()
            again = run_sweep(room, sweep, store=store)
            t_again = time.perf_counter() - t0
    steps_total = first.computed * args.steps
    print(
        f"first sweep:  {t_first:8.1f} s wall ({first.computed} computed, {first.cached} from the "
        f"store; {1e3 * t_first * workers / max(steps_total, 1):.2f} ms per step per worker)  "
        f"target < 300 s"
    )
    print(
        f"repeat sweep: {t_again:8.2f} s wall ({again.computed} computed, {again.cached} from the "
        f"store)  target < 5 s"
    )
    for s in first.summaries():
        lo, hi = s.rmse_tr_ci95
        print(
            f"  {s.prior!s:>12}  RMSE_occ {s.rmse_occ:6.2f}  RMSE_tr {s.rmse_tr:6.2f}  "
            f"[{lo:6.2f}, {hi:6.2f}]"
        )


if __name__ == "__main__":
    main()
