"""Plan a room through the Python API, write the report, then check the recommendation on new seeds.

    python examples/plan_and_check.py                          # paper-sim-open, quick: ~1 minute
    python examples/plan_and_check.py rooms/retail-store.toml --target 1.0 --occluders 20
    python examples/plan_and_check.py --fidelity standard --check-steps 4000

What `occplan plan ROOM --target-rmse X --occluders M --report DIR` does, as a script: the planner
judges every (camera set, prior mode) by ASIR simulations through the experiment engine and its
results store, and recommends the cheapest whose RMSE_tr upper confidence bound meets the target.
The check re-simulates the recommendation with world seeds the planner never used (another base
seed), as an independent estimate of the error a deployment would see.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from occplan.engine.store import open_store
from occplan.engine.sweep import Sweep, run_sweep
from occplan.model.room import load_room
from occplan.output.report import write_report
from occplan.planning.evaluate import EngineEvaluator
from occplan.planning.plan import plan

ROOMS = Path(__file__).resolve().parent.parent / "rooms"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("room", nargs="?", default=str(ROOMS / "paper-sim-open.toml"))
    parser.add_argument("--target", type=float, default=4.0, help="target RMSE_tr (room units)")
    parser.add_argument("--occluders", type=int, default=20, help="crowd size M")
    parser.add_argument("--max-cameras", type=int, default=4)
    parser.add_argument("--fidelity", default="quick", help="quick, standard or paper")
    parser.add_argument("--check-runs", type=int, default=3)
    parser.add_argument("--check-steps", type=int, default=500)
    parser.add_argument("--out", type=Path, default=Path("plan-example"), help="output folder")
    args = parser.parse_args()

    room = load_room(args.room)
    out = args.out  # the results store and report/ go here; a second run reuses the store
    with open_store(out / "results.sqlite") as store:
        p = plan(
            room,
            args.target,
            args.occluders,
            max_cameras=args.max_cameras,
            fidelity=args.fidelity,
            evaluator=EngineEvaluator(store=store, workers=2),
            on_stage=print,
        )
        files = write_report(p, out / "report")
        print(f"\nreport: {files['report.html']}")
        rec = p.recommendation
        if rec is None:
            print(f"no deployment of up to {p.max_cameras} cameras meets RMSE_tr <= {args.target}")
            return
        m, samples, upper = rec.worst(p.confidence)
        print(f"recommended: {rec.label}, cost {rec.cost:g} {room.costs.currency}")
        print(
            f"  planner's estimate at M = {m}: RMSE_tr {samples.mean:.2f} "
            f"({samples.runs} runs, {p.confidence:.0%} upper bound {upper:.2f})"
        )

        check = Sweep(
            room,
            camera_sets=(rec.mounts,),
            priors=(rec.prior.spec,),
            crowd_sizes=(args.occluders,),
            runs=args.check_runs,
            steps=args.check_steps,
            particles=p.fidelity.planner.particles,
            base_seed=1,  # the planner used base seed 0: these worlds are new
        )
        (s,) = run_sweep(room, check, store=store, workers=2).summaries()
        lo, hi = s.rmse_tr_ci95
        verdict = "meets" if s.rmse_tr <= args.target else "misses"
        print(
            f"  re-simulated on {s.runs} new worlds of {args.check_steps} steps: RMSE_tr "
            f"{s.rmse_tr:.2f} (95% CI {lo:.2f} - {hi:.2f}): {verdict} the target {args.target:g}"
        )


if __name__ == "__main__":
    main()
