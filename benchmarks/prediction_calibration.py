"""How well the predicted error map predicts: predicted RMSE (`placement.predict`) against the
simulated RMSE_tr on every sample room, for docs/planner.md ("The predicted error map, calibrated").

    python benchmarks/prediction_calibration.py                 # a few minutes on 2 cores
    python benchmarks/prediction_calibration.py --runs 2 --steps 300

Per room, at the room's crowd: the planner's camera candidates (optimised and evenly spaced sets)
for three camera counts N, each simulated `--runs` times (`occplan.engine.run.run_once`, seeds
1..R, short runs) with prior modes none and perfect. Per room and mode, and pooled over the rooms
per mode: Spearman's rank correlation of predicted and simulated RMSE_tr, the calibration scale
(geometric mean of simulated / predicted, `tradeoffs.quality_of`) and its geometric spread, and
the power law simulated = c x predicted^exponent fitted in logs with its residuals' spread.
Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from occplan.engine.run import run_once
from occplan.model.options import option_room
from occplan.model.requirements import Requirements
from occplan.model.room import load_room
from occplan.planning import candidates
from occplan.planning.tradeoffs import quality_of
from occplan.tracking.filter import TrackerSettings

ROOMS = Path(__file__).resolve().parent.parent / "rooms"
MODES = ("none", "perfect")


def camera_counts(k: int) -> list[int]:
    """Three camera counts spread over 2..K-1 (fewer for a small room)."""
    top = max(2, k - 1)
    return sorted({2, max(2, round((2 + top) / 2)), top})


def room_points(path: Path, runs: int, steps: int, particles: int) -> dict[str, list]:
    """(predicted, simulated mean) per camera set, by prior mode."""
    # the prediction does not depend on the requirements: every candidate, none filtered
    room = replace(option_room(load_room(path)), requirements=Requirements(), zones=())
    m = room.crowd.count
    geometry = candidates.placements(room, m, camera_counts(len({x.site_id for x in room.mounts})))
    settings = TrackerSettings(n_particles=particles)
    out: dict[str, list] = {mode: [] for mode in MODES}
    for cand in geometry.candidates:
        mounts = [room.mount(i) for i in cand.mounts]
        for mode in MODES:
            sims = [
                run_once(room, mounts, m, mode, steps, seed, settings).rmse_tr
                for seed in range(1, runs + 1)
            ]
            out[mode].append((cand.predicted_rmse, float(np.mean(sims))))
    return out


def fmt(q) -> str:
    return (
        f"{q.spearman:.2f} | {q.ratio:.2f} | {q.spread:.2f} | {q.exponent:.2f} | {q.fit_spread:.2f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--particles", type=int, default=500)
    args = ap.parse_args()
    t0 = time.perf_counter()
    pooled: dict[str, list] = {mode: [] for mode in MODES}
    head = " | ".join(f"{m}: ρ | sim/pred | spread | exponent | fit spread" for m in MODES)
    print(f"| room | camera sets | {head} |")
    print("|---|---|" + "---|" * 5 * len(MODES))
    for path in sorted(ROOMS.glob("*.toml")):
        pts = room_points(path, args.runs, args.steps, args.particles)
        cells = []
        for mode in MODES:
            pred, sim = np.array(pts[mode]).T
            cells.append(fmt(quality_of(pred, sim)))
            pooled[mode] += pts[mode]
        print(f"| {path.stem} | {len(pts[MODES[0]])} | " + " | ".join(cells) + " |")
    cells = []
    for mode in MODES:
        pred, sim = np.array(pooled[mode]).T
        cells.append(fmt(quality_of(pred, sim)))
    print(f"| all rooms | {len(pooled[MODES[0]])} | " + " | ".join(cells) + " |")
    print(
        f"\n{args.runs} runs of {args.steps} steps, {args.particles} particles per camera set and "
        f"mode; {time.perf_counter() - t0:.0f} s"
    )


if __name__ == "__main__":
    main()
