"""Wall time of `occplan plan` at the default fidelity, and of the same plan again with the store in place.

The issue's case: rooms/paper-sim.toml, --target-rmse 3, --occluders 40, default fidelity (standard).
Targets on this 2-core machine: under 5 minutes, and under 10 seconds for the repeat. Both are run as
separate processes (`python -m occplan plan ...`), as a user would, so the repeat includes start-up,
the placement solves and reading every run back from the store.

    python benchmarks/bench_plan.py
    python benchmarks/bench_plan.py --fidelity quick --room rooms/paper-sim-open.toml --target 4
    python benchmarks/bench_plan.py --store plan.sqlite --report plan-report
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run(args: list[str]) -> tuple[float, dict, int]:
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "occplan", "plan", *args, "--json"],
        capture_output=True,
        text=True,
        check=False,
    )
    seconds = time.perf_counter() - t0
    if proc.returncode not in (0, 3):
        sys.stderr.write(proc.stderr)
        raise SystemExit(f"occplan plan failed with exit code {proc.returncode}")
    return seconds, json.loads(proc.stdout), proc.returncode


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--room", default="rooms/paper-sim.toml")
    ap.add_argument("--target", type=float, default=3.0)
    ap.add_argument("--occluders", default="40")
    ap.add_argument("--fidelity", default="standard")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--store", type=Path, default=None, help="default: a fresh temporary store")
    ap.add_argument("--report", type=Path, default=None, help="also write the report (2nd run)")
    args = ap.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        store = args.store or Path(tmp) / "results.sqlite"
        base = [
            args.room,
            "--target-rmse",
            str(args.target),
            "--occluders",
            args.occluders,
            "--fidelity",
            args.fidelity,
            "--store",
            str(store),
        ]
        if args.workers:
            base += ["--workers", str(args.workers)]
        first, doc, code = run(base)
        second, doc2, _ = run(base + (["--report", str(args.report)] if args.report else []))

    rec = doc["recommendation"] or doc["best_achievable"]
    print(f"occplan plan {' '.join(base[:-2])}")
    print(
        f"  first run:  {first:7.1f} s  ({doc['runs_computed']} runs simulated, "
        f"{doc['runs_cached']} from the store)   target: < 300 s"
    )
    print(
        f"  repeat:     {second:7.1f} s  ({doc2['runs_computed']} runs simulated, "
        f"{doc2['runs_cached']} from the store)   target: < 10 s"
    )
    what = "recommendation" if code == 0 else "best achievable (target not met)"
    print(
        f"  {what}: {rec['cameras']} cameras {','.join(rec['mounts'])} + {rec['prior_mode']}, "
        f"cost {rec['cost']:g}, RMSE_tr {rec['rmse_tr']:.3f} (95% CI {rec['rmse_tr_ci95'][0]:.3f} - "
        f"{rec['rmse_tr_ci95'][1]:.3f}, {rec['runs']} runs)"
    )
    same = doc2["recommendation"] == doc["recommendation"]
    print(f"  repeat gives the same recommendation: {same}")


if __name__ == "__main__":
    main()
