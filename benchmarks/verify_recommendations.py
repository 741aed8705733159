"""The recommendations hold (issue 14, "Must show"): for each facility room, plan, then re-simulate
the recommendation from DIR/deployment.toml on fresh seeds and check every requirement the plan
claims met.

- Simulated requirements (RMSE_tr, P95 error, track loss, a zone's RMSE / P95 / DORI probability):
  `occplan track DIR/deployment.toml --cameras all --runs 1 --steps T --seed S+r --json` for
  r = 0..R-1 (seeds the plan never used: it runs run_seed(0, r)), at the plan's design crowd, and
  each value judged by its one-sided 95% bound over the R runs (upper for errors, lower for
  probabilities; engine.stats.t_interval), as the planner judges it.
- Geometric ones (blind share, K-coverage, a zone's min_cameras): `occplan regions
  DIR/deployment.toml --json`, its `coverage.checks`.

    python benchmarks/verify_recommendations.py                       # 10 runs x 4000 steps
    python benchmarks/verify_recommendations.py --rooms l-shaped --runs 10 --steps 1000
    python benchmarks/verify_recommendations.py --reports /tmp/plans   # reuse options_savings' plans
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from occplan.engine.stats import t_interval

ROOMS = Path(__file__).resolve().parent.parent / "rooms"
FACILITY_ROOMS = ("retail-store", "airport-lounge", "l-shaped")
#: Fresh seeds: far from the plan's base seed 0.
FRESH_SEED = 104729
#: guarantee kind -> (track JSON value of one run, is a probability: judged by its lower bound)
SIMULATED = {
    "rmse_tr": (lambda run, zone: run["rmse_tr"], False),
    "p95_error": (lambda run, zone: run["p95_error"], False),
    "track_loss": (lambda run, zone: run["track_loss"], False),
    "zone_rmse": (lambda run, zone: run["zones"][zone]["rmse"], False),
    "zone_p95": (lambda run, zone: run["zones"][zone]["p95"], False),
    "zone_dori": (lambda run, zone: run["zones"][zone]["dori_probability"], True),
}


def occplan(*args: str) -> dict:
    res = subprocess.run(["occplan", *args], capture_output=True, text=True)
    if res.returncode not in (0, 3):
        sys.exit(f"occplan {' '.join(args)} failed ({res.returncode}): {res.stderr[-400:]}")
    return json.loads(res.stdout)


def plan_of(name: str, report: Path, fidelity: str, store: Path) -> dict:
    if (report / "plan.json").exists():
        return json.loads((report / "plan.json").read_text())
    doc = occplan(
        "plan", str(ROOMS / f"{name}.toml"), "--fidelity", fidelity, "--report", str(report),
        "--store", str(store), "--json",
    )  # fmt: skip
    (report / "plan.json").write_text(json.dumps(doc))
    return doc


def verify(name: str, report: Path, plan: dict, runs: int, steps: int) -> list[tuple]:
    """Rows (room, requirement, required, plan's judged bound, fresh bound, holds)."""
    deployment = report / "deployment.toml"
    crowd = str(max(plan["occluders"]))
    sims = [
        occplan(
            "track",
            str(deployment),
            "--cameras",
            "all",
            "--runs",
            "1",
            "--steps",
            str(steps),
            "--seed",
            str(FRESH_SEED + r),
            "-m",
            crowd,
            "--json",
        )  # fmt: skip
        for r in range(runs)
    ]
    rows = []
    for g in plan.get("guarantees", []):
        if g["required"] is None or not g["met"]:
            continue
        what = g["requirement"]
        if g["kind"] in SIMULATED:
            value, probability = SIMULATED[g["kind"]]
            vals = [value(s, g["zone"]) for s in sims]
            iv = t_interval(vals, 0.95, two_sided=False)
            bound = iv.lower if probability else iv.upper
            holds = bound >= g["required"] if probability else bound <= g["required"]
            rows.append((name, what, g["required"], g["judged"], bound, holds))
    geometric = occplan("regions", str(deployment), "--json")["coverage"]["checks"]
    for c in geometric:
        rows.append((name, c["what"] + " (regions)", c["required"], None, c["value"], c["met"]))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rooms", nargs="*", default=list(FACILITY_ROOMS))
    ap.add_argument("--fidelity", default="quick")
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--reports", type=Path, help="plan report folders <room>-options (reused)")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        base = args.reports or Path(tmp)
        for name in args.rooms:
            report = base / f"{name}-options"
            report.mkdir(parents=True, exist_ok=True)
            plan = plan_of(name, report, args.fidelity, Path(tmp) / f"{name}.sqlite")
            if not plan.get("feasible"):
                print(f"{name}: the plan met nothing; its best achievable is not checked")
                continue
            rows += verify(name, report, plan, args.runs, args.steps)
            print(f"{name}: verified", flush=True)
    print(f"\n{args.runs} runs x {args.steps} steps on fresh seeds {FRESH_SEED}+r; one-sided 95%")
    print("| room | requirement | required | plan's bound | fresh bound | holds |")
    print("|---|---|---|---|---|---|")
    for name, what, req, judged, bound, holds in rows:
        j = "" if judged is None else f"{judged:.3g}"
        print(f"| {name} | {what} | {req:.3g} | {j} | {bound:.3g} | {'yes' if holds else 'NO'} |")


if __name__ == "__main__":
    main()
