"""The plan at the scale of real buildings (issue 17): generated halls of 20 / 40 / 80 / 160 / 320
candidate mounts, planned at --fidelity quick.

A hall is a 40 m x 25 m rectangle with four 1 m x 1 m columns (static occluders) and a crowd of
30 (D = 0.5 m). Mounts stand every s metres along the walls (aimed straight into the hall) and on
the columns' faces (aimed outwards), s chosen so the hall has the asked number of mounts; every
mount costs 1 and the prior modes are the paper room's (none, visual hull, three sensor levels,
perfect). The target (RMSE_tr 1.0 m by default) is one such a hall meets with a few cameras.

For each size it prints the wall time, the time of step 1 (the information model, the convex
relaxation of the first N, the candidates; later N are placed as the race reaches them), the runs simulated, the camera counts screened, the peak
memory (this process's resident set, and with its worker processes' summed, sampled by psutil), and the
recommendation with its cost.

    python benchmarks/bench_plan_scale.py                        # all sizes, the engine (slow)
    python benchmarks/bench_plan_scale.py --sizes 20,40 --profile  # + cProfile's top functions
    python benchmarks/bench_plan_scale.py --evaluator fake       # the planner alone (fake runs)
    python benchmarks/bench_plan_scale.py --dask                 # 80 mounts, Dask LocalCluster, 2 workers
"""

from __future__ import annotations

import argparse
import cProfile
import math
import pstats
import resource
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from occplan.model.room import Room, room_from_dict  # noqa: E402
from occplan.planning.plan import plan  # noqa: E402

W, H = 40.0, 25.0
COLUMNS = ((13.0, 8.0), (27.0, 8.0), (13.0, 17.0), (27.0, 17.0))  # centres, 1 m x 1 m
COLUMN_HALF = 0.5


def _wall_mounts(n: int) -> list[dict]:
    """n mounts evenly along the perimeter (half a spacing from a corner), aimed into the hall."""
    per = 2 * (W + H)
    out = []
    for k in range(n):
        s = (k + 0.5) * per / n
        if s < W:
            p, d = (s, 0.0), (0.0, 1.0)
        elif s < W + H:
            p, d = (W, s - W), (-1.0, 0.0)
        elif s < 2 * W + H:
            p, d = (W - (s - W - H), H), (0.0, -1.0)
        else:
            p, d = (0.0, H - (s - 2 * W - H)), (1.0, 0.0)
        out.append({"position": list(p), "aim_at": [p[0] + d[0], p[1] + d[1]]})
    return out


def _column_mounts(n: int) -> list[dict]:
    """n mounts on the columns' faces (round robin over columns and faces), aimed outwards."""
    faces = ((0.0, -1.0), (1.0, 0.0), (0.0, 1.0), (-1.0, 0.0))
    out = []
    for k in range(n):
        cx, cy = COLUMNS[k % len(COLUMNS)]
        dx, dy = faces[(k // len(COLUMNS)) % 4]
        slot = k // (4 * len(COLUMNS))  # several mounts on one face: spread along it
        off = (slot % 3 - 1) * 0.3
        p = (cx + dx * COLUMN_HALF + dy * off, cy + dy * COLUMN_HALF + dx * off)
        out.append({"position": list(p), "aim_at": [p[0] + dx, p[1] + dy]})
    return out


def hall(n_mounts: int, crowd: int = 30) -> Room:
    """The generated hall with `n_mounts` candidate mounts (an eighth of them on the columns)."""
    n_col = max(4, n_mounts // 8)
    mounts = _wall_mounts(n_mounts - n_col) + _column_mounts(n_col)
    for k, m in enumerate(mounts):
        m["id"] = f"m{k + 1}"
    occluders = [
        {
            "name": f"column {k + 1}",
            "polygon": [
                [cx - COLUMN_HALF, cy - COLUMN_HALF],
                [cx + COLUMN_HALF, cy - COLUMN_HALF],
                [cx + COLUMN_HALF, cy + COLUMN_HALF],
                [cx - COLUMN_HALF, cy + COLUMN_HALF],
            ],
        }
        for k, (cx, cy) in enumerate(COLUMNS)
    ]
    doc = {
        "format": "occplan-room/1",
        "name": f"Hall {W:.0f} m x {H:.0f} m, {n_mounts} mounts",
        "units": "m",
        "time_step_s": 1.0,
        "floor": {"outline": [[0, 0], [W, 0], [W, H], [0, H]]},
        "static_occluders": occluders,
        "camera_model": {
            "fov_deg": 100.0,
            "image_width_px": 1280,
            "sigma_pos": 0.05,
            "sigma_theta": 0.01,
            "sigma_read_px": 2.0,
            "max_range": 0,
            "cost": 1.0,
        },
        "mounts": mounts,
        "crowd": {"count": crowd, "diameter": 0.5, "speed": 0.5, "motion_noise": 0.15},
        "target": {"speed": 0.5, "motion_noise": 0.15},
        "costs": {
            "currency": "unit",
            "prior_modes": [
                {"mode": "none", "cost": 0.0},
                {"mode": "visual-hull", "cost": 0.0, "cost_per_camera": 0.05},
                {"mode": "sensors", "cost": 1.0, "sigma_v": 4.0},
                {"mode": "sensors", "cost": 2.0, "sigma_v": 2.0},
                {"mode": "sensors", "cost": 4.0, "sigma_v": 1.0},
                {"mode": "perfect", "cost": 20.0},
            ],
        },
    }
    return room_from_dict(doc, f"<hall {n_mounts}>")


def peak_mb() -> tuple[float, float]:
    """Peak resident memory of this process and of its largest finished child, MB."""
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    return own, kids


class PeakMemory:
    """The largest resident set of this process plus all its children (worker processes), sampled
    every 0.2 s with psutil while a plan runs (MB; NaN without psutil)."""

    def __init__(self) -> None:
        self.peak = math.nan
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._poll, daemon=True)

    def _poll(self) -> None:
        try:
            import psutil
        except ImportError:
            return
        me = psutil.Process()
        self.peak = 0.0
        while not self._stop.is_set():
            total = 0
            for p in [me, *me.children(recursive=True)]:
                try:
                    total += p.memory_info().rss
                except psutil.Error:
                    pass
            self.peak = max(self.peak, total / 2**20)
            self._stop.wait(0.2)

    def __enter__(self) -> PeakMemory:
        self._thread.start()
        return self

    def __exit__(self, *_: object) -> None:
        self._stop.set()
        self._thread.join()


def evaluator_of(kind: str, workers: int | None, dask: bool):
    if kind == "fake":
        from planner_fakes import FakeEvaluator

        return FakeEvaluator(), None
    from occplan.planning.evaluate import EngineEvaluator

    if not dask:
        return EngineEvaluator(workers=workers), None
    from occplan.engine.executors import DaskExecutor

    ex = DaskExecutor(workers=2)
    return EngineEvaluator(executor=ex), (ex,)


def one(n: int, args, dask: bool = False) -> dict:
    room = hall(n)
    ev, closer = evaluator_of(args.evaluator, args.workers, dask)
    t0 = time.perf_counter()
    stages: dict[str, float] = {}

    def on_stage(msg: str) -> None:  # step 1 ends when the first screening starts
        if msg.startswith("screening") and "step1" not in stages:
            stages["step1"] = time.perf_counter() - t0
        if args.verbose:
            print(f"      {time.perf_counter() - t0:7.1f} s  {msg}", flush=True)

    with PeakMemory() as mem:
        p = plan(
            room,
            args.target,
            room.crowd.count,
            fidelity="quick",
            evaluator=ev,
            max_cameras=args.max_cameras,
            on_stage=on_stage,
        )
    seconds = time.perf_counter() - t0
    if closer is not None:
        for c in closer:
            c.close()
    screened = sorted({c.n_cameras for c in p.configurations if c.screen})
    rec = p.chosen
    own, kids = peak_mb()
    return {
        "mounts": n,
        "seconds": seconds,
        "step1": stages.get("step1", math.nan),
        "runs": p.runs_computed,
        "screened": screened,
        "own_mb": own,
        "kids_mb": kids,
        "total_mb": mem.peak,
        "rec": rec,
        "feasible": p.feasible,
    }


def show(r: dict) -> None:
    rec = r["rec"]
    what = "recommendation" if r["feasible"] else "best achievable"
    desc = (
        f"{what}: {rec.n_cameras} cameras {','.join(rec.mounts)} + {rec.prior.spec}, "
        f"cost {rec.cost:g}, RMSE_tr {rec.worst_mean():.3f}"
        if rec is not None
        else "no configuration"
    )
    ns = r["screened"]
    print(
        f"{r['mounts']:4d} mounts  {r['seconds']:8.1f} s (step 1 {r['step1']:6.1f} s)  "
        f"{r['runs']:5d} runs  N screened {ns[0] if ns else '-'}..{ns[-1] if ns else '-'}  "
        f"peak RSS {r['own_mb']:6.0f} MB, with workers {r['total_mb']:6.0f} MB\n      {desc}",
        flush=True,
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--sizes", default="20,40,80,160,320")
    ap.add_argument("--target", type=float, default=1.0)
    ap.add_argument("--evaluator", choices=("engine", "fake"), default="engine")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--max-cameras", type=int, default=None)
    ap.add_argument("--dask", action="store_true", help="also the 80-mount hall on Dask, 2 workers")
    ap.add_argument("--verbose", action="store_true", help="print the plan's stages")
    ap.add_argument("--profile", action="store_true", help="cProfile each size: top 25 by cumtime")
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",") if s]
    results = []
    for n in sizes:
        if args.profile:
            prof = cProfile.Profile()
            r = prof.runcall(one, n, args)
            show(r)
            pstats.Stats(prof).sort_stats("cumulative").print_stats(25)
        else:
            r = one(n, args)
            show(r)
        results.append(r)
    if len(results) >= 2:
        a, b = results[0], results[-1]
        growth = (b["seconds"] / a["seconds"]) / (b["mounts"] / a["mounts"])
        print(
            f"time grows {b['seconds'] / a['seconds']:.2f}x for {b['mounts'] / a['mounts']:.0f}x the "
            f"mounts ({growth:.2f} of linear)"
        )
    if args.dask:
        local = next((r for r in results if r["mounts"] == 80), None) or one(80, args)
        far = one(80, args, dask=True)
        show(far)
        same = (
            local["rec"] is not None
            and far["rec"] is not None
            and local["rec"].key == far["rec"].key
            and math.isclose(local["rec"].cost, far["rec"].cost)
        )
        print(f"80 mounts on Dask (2 workers) gives the same recommendation: {same}")


if __name__ == "__main__":
    main()
