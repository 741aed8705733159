"""Cost of static coverage (issue 14, `occplan.model.coverage`): the grid, the visibility map, the
(P, N) point query and densities, and subset queries as a planner asks them; for the retail store's
mounts and a synthetic candidate set of ~300 cameras (each retail mount at 19 headings, +-45 deg).

    python benchmarks/bench_coverage.py [--headings 19] [--repeats 3]
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from occplan.model.camera import Cameras
from occplan.model.coverage import coverage_grid, coverage_map
from occplan.model.room import load_room
from occplan.model.visibility import build_visibility

ROOMS = Path(__file__).resolve().parent.parent / "rooms"


def best_of(repeats: int, fn):
    best, out = math.inf, None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--headings", type=int, default=19)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    room = load_room(ROOMS / "retail-store.toml")
    spread = np.radians(np.linspace(-45.0, 45.0, args.headings))
    many = tuple(
        replace(m, id=f"{m.id}@{k}", heading=m.heading + float(d))
        for m in room.mounts
        for k, d in enumerate(spread)
    )
    coverage_map(room, room.mounts[:2])  # numba kernels loaded from their cache
    measure(room, "retail-store, all mounts", room.mounts, args.repeats)
    measure(room, "synthetic", many, args.repeats)


def measure(room, label: str, mounts, repeats: int) -> None:
    cams = Cameras.from_mounts(mounts)
    t_grid, grid = best_of(repeats, lambda: coverage_grid(room))
    t_vis, vis = best_of(repeats, lambda: build_visibility(room, cams))
    t_map, cov = best_of(repeats, lambda: coverage_map(room, cams, grid, visibility=vis))
    t_all, _ = best_of(repeats, lambda: coverage_map(room, mounts))
    rng = np.random.default_rng(0)
    subsets = [rng.choice(len(cams), size=min(10, len(cams)), replace=False) for _ in range(100)]
    t_sub, _ = best_of(repeats, lambda: [cov.summary(s) for s in subsets])
    print(
        f"{label}: {len(cams)} cameras x {len(grid)} points: coverage_map {t_all:.3f} s "
        f"(grid {t_grid:.3f} s, visibility map {t_vis:.3f} s, query + density {t_map:.3f} s); "
        f"summary of a 10-camera subset {1e3 * t_sub / len(subsets):.2f} ms"
    )


if __name__ == "__main__":
    main()
