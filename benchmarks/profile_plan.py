"""Where the README plan's time goes: per stage its wall, the runs it simulates (how many, of which
length, and per prior mode: count/CPU seconds), the CPU the runs took against what the workers
could give (idle cores), then the report's parts one by one.

    python benchmarks/profile_plan.py                       # the README plan, fresh store
    python benchmarks/profile_plan.py --store s.sqlite      # again with the store (repeat)
    python benchmarks/profile_plan.py --fidelity quick

Each run's own `seconds` (in the store) is its CPU-bound work in a worker; a stage's idle share is
1 - sum(run seconds) / (workers x stage wall): the cores waiting on the planner process, on the
pool's start-up or on the last run of a batch.
"""

from __future__ import annotations

import argparse
import os
import sqlite3
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--room", default="rooms/paper-sim.toml")
    ap.add_argument("--target", type=float, default=3.0)
    ap.add_argument("--occluders", default="40")
    ap.add_argument("--fidelity", default="standard")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--store", type=Path, default=None, help="default: a fresh temporary store")
    ap.add_argument("--no-report", action="store_true")
    ap.add_argument(
        "--fake", action="store_true", help="the tests' FakeEvaluator (times only the report)"
    )
    args = ap.parse_args()

    t_start = time.perf_counter()
    from occplan.cli.words import CLI_WORDING
    from occplan.engine.executors import LocalExecutor
    from occplan.engine.store import open_store
    from occplan.model.room import load_room
    from occplan.planning.evaluate import EngineEvaluator
    from occplan.planning.plan import parse_occluders
    from occplan.planning.plan import plan as make_plan

    t_import = time.perf_counter() - t_start
    tmp = tempfile.mkdtemp()
    store_path = args.store or Path(tmp) / "results.sqlite"
    room = load_room(args.room)
    levels = parse_occluders(args.occluders, room)
    stages: list[tuple[float, str]] = []

    def say(msg: str) -> None:
        stages.append((time.time(), msg))

    ex = LocalExecutor(args.workers)
    t0w = time.time()
    t0 = time.perf_counter()
    with open_store(store_path) as st, ex:
        ev = EngineEvaluator(store=st, executor=ex)
        if args.fake:
            sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
            from planner_fakes import FakeEvaluator

            ev = FakeEvaluator()
        result = make_plan(
            room, args.target, levels, fidelity=args.fidelity, evaluator=ev, on_stage=say
        )
    t_plan = time.perf_counter() - t0
    t_end_w = time.time()
    rec = result.recommendation or result.best_achievable
    print(f"load {os.getloadavg()[0]:.2f}; {ex.workers} workers; imports {t_import:.2f} s")
    print(
        f"plan {t_plan:.1f} s: {result.runs_computed} runs simulated, {result.runs_cached} stored"
    )
    if rec is not None:
        print(f"  chosen {','.join(rec.mounts)} + {rec.prior.spec}, cost {rec.cost:g}")

    con = sqlite3.connect(store_path)
    rows = con.execute(
        "SELECT created, steps, particles, n_occluders, seconds, prior FROM runs WHERE created >= ?",
        (t0w - 1,),
    ).fetchall()
    con.close()
    bounds = [t for t, _ in stages] + [t_end_w]
    by_stage: dict[int, list] = defaultdict(list)
    for row in rows:
        k = max((i for i, t in enumerate(bounds[:-1]) if t <= row[0]), default=0)
        by_stage[k].append(row)
    print(f"\n{'stage':72s} {'wall':>6s} {'runs':>5s} {'cpu':>6s} {'idle':>5s}  lengths")
    pre = stages[0][0] - t0w if stages else 0.0
    print(f"{'(start, placement set-up)':72s} {pre:6.1f}")
    for i, (t, msg) in enumerate(stages):
        wall = bounds[i + 1] - t
        rs = by_stage.get(i, [])
        cpu = sum(r[4] for r in rs)
        lengths: dict[tuple, int] = defaultdict(int)
        for r in rs:
            lengths[(r[1], r[2], r[3])] += 1
        what = ", ".join(f"{n}x{s}st L{p} M{m}" for (s, p, m), n in sorted(lengths.items()))
        modes: dict[str, list[float]] = defaultdict(list)
        for r in rs:
            modes[_mode(r[5])].append(r[4])
        what += "; " * bool(modes) + ", ".join(
            f"{k} {len(v)}/{sum(v):.1f}s" for k, v in sorted(modes.items())
        )
        idle = 1 - cpu / (ex.workers * wall) if rs and wall > 0 else float("nan")
        print(f"{msg[:72]:72s} {wall:6.1f} {len(rs):5d} {cpu:6.1f} {idle:5.0%}  {what}")
    total_cpu = sum(r[4] for r in rows)
    print(
        f"{'all':72s} {t_plan:6.1f} {len(rows):5d} {total_cpu:6.1f} "
        f"{1 - total_cpu / (ex.workers * t_plan) if t_plan else 0:5.0%}"
    )
    if args.no_report:
        return
    out = Path(tmp) / "report"
    report_parts(result, out, CLI_WORDING)


def _mode(prior: str) -> str:
    """A stored run's prior mode (its spec's name without the level: sigma-v=8 -> sigma-v)."""
    return str(prior).split("=")[0]


def report_parts(result, out: Path, wording) -> None:
    """The report's parts, each timed on its own (the same calls as `write_report`)."""
    import json

    from occplan.output import report as rp
    from occplan.output.exports import write_exports
    from occplan.output.figures import save_figures
    from occplan.output.pdf_report import write_pdf
    from occplan.output.serialise import _json_clean

    out.mkdir(parents=True, exist_ok=True)
    times: list[tuple[str, float]] = []

    def timed(name, fn):
        t = time.perf_counter()
        v = fn()
        times.append((name, time.perf_counter() - t))
        return v

    figs = timed("figures (png + svg)", lambda: save_figures(result, out / "figures"))
    items = timed("blocks", lambda: rp.blocks(result, wording))
    timed("markdown", lambda: rp.render_markdown(items, {k: "x.png" for k in figs}))
    images = {k: v["png"].read_bytes() for k, v in figs.items()}
    timed("html", lambda: rp.render_html(items, images, "t"))
    timed("json", lambda: json.dumps(_json_clean(rp.report_dict(result, wording))))
    timed("placement.csv", lambda: rp.write_placement_csv(result, out / "placement.csv"))
    timed("pdf", lambda: write_pdf(result, out, wording=wording))
    if result.chosen is not None:
        dep = timed("deployment", lambda: rp.deployment_of(result))
        timed("dxf + geojson", lambda: write_exports(dep, dep.mount_ids, out))
    total = sum(t for _, t in times)
    print(f"\nreport {total:.1f} s:")
    for name, t in times:
        print(f"  {name:24s} {t:6.2f} s")


if __name__ == "__main__":
    sys.exit(main())
