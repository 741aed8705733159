"""What mounting height buys in the retail store: the table of docs/geometry.md, computed.

    python benchmarks/height_table.py                       # geometry, world and RMSE_tr (a few minutes)
    python benchmarks/height_table.py --plan 1.0            # and the plan's recommendation per height

The same mounts at 1.8 m (tilt 0), 3 m (15°, the sample room) and 4.5 m (25°); the camera set `n8`
for the fixed-set columns; M = 20 and 40 people; prior mode none. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import tomllib

import numpy as np

from occplan.engine.store import open_store
from occplan.engine.track import track_runs
from occplan.model.bundled import bundled_rooms
from occplan.model.room import room_from_dict
from occplan.model.scene import Scene
from occplan.model.sightline import vertical_limits
from occplan.model.world import simulate_world
from occplan.output.format import format_interval
from occplan.planning.evaluate import EngineEvaluator
from occplan.planning.plan import plan
from occplan.tracking.filter import TrackerSettings

HEIGHTS = ((1.8, 0.0), (3.0, 15.0), (4.5, 25.0))  # (mount height m, tilt deg)
CROWDS = (20, 40)
SET = "n8"


def room_at(height: float, tilt: float):
    path = bundled_rooms()["retail-store"]
    doc = tomllib.loads(path.read_text())
    doc["camera_model"]["height"] = height
    doc["camera_model"]["tilt_deg"] = tilt
    return room_from_dict(doc, source=f"{path} (cameras at {height:g} m, tilt {tilt:g} deg)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--particles", type=int, default=500)
    ap.add_argument("--plan", type=float, default=None, help="also plan to this target RMSE_tr (m)")
    ap.add_argument("--plan-occluders", type=int, default=20)
    args = ap.parse_args()

    rows = []
    for height, tilt in HEIGHTS:
        room = room_at(height, tilt)
        scene = Scene(room, SET)
        cams, vis = scene.cameras, scene.visibility
        near, _ = vertical_limits(cams, room.visible_height)
        blind = float(vis.coverage_areas()[0])
        row = {
            "height": f"{height:g} m",
            "tilt": f"{tilt:g}°",
            "blind radius": f"{np.mean(near):.1f} m",
            "floor seen by no camera": f"{blind:.0f} m² ({100 * blind / vis.free_floor.area:.0f}%)",
        }
        settings = TrackerSettings(n_particles=args.particles)
        for m in CROWDS:
            trace = simulate_world(room, cams, m, args.steps, 1, scene=scene)
            stats = trace.visibility_stats()
            people = np.mean([s["people"] for s in stats.values()])
            row[f"hidden by people, M={m}"] = f"{100 * people:.1f}%"
            s = track_runs(room, SET, m, "none", args.steps, args.runs, 0, settings)
            row[f"RMSE_tr, M={m}"] = (
                f"{s.rmse_tr.mean:.2f} ({format_interval(s.rmse_tr.lower, s.rmse_tr.upper, 3)})"
            )
        if args.plan is not None:
            with open_store() as store:
                p = plan(
                    room,
                    args.plan,
                    args.plan_occluders,
                    fidelity="quick",
                    evaluator=EngineEvaluator(store=store, workers=2),
                )
            rec = p.recommendation
            row[f"plan, {args.plan:g} m at M={args.plan_occluders}"] = (
                f"{rec.label}, cost {rec.cost:g}" if rec else "none meets it"
            )
        rows.append(row)
        print(f"done: {height:g} m", flush=True)

    cols = list(rows[0])
    print("| " + " | ".join(cols) + " |")
    print("|" + "|".join("---" for _ in cols) + "|")
    for r in rows:
        print("| " + " | ".join(r[c] for c in cols) + " |")


if __name__ == "__main__":
    main()
