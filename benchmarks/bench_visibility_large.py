"""Visibility in large rooms: seconds to build the visible polygons (per camera) and the regions,
in the very large room of the reliability tests and in a 400-vertex room with many cameras.
`--against OLD.py` times another single-file version of the visibility module side by side (one
whose imports resolve in this tree: the last single file, before the split into
occplan/model/{visibility,visible_polygons,regions,visibility_query}.py, is ed05e44~1), e.g.

    git show ed05e44~1:occplan/model/visibility.py > /tmp/visibility_old.py
    python benchmarks/bench_visibility_large.py --against /tmp/visibility_old.py
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import sys
import time
from types import ModuleType

import numpy as np

import occplan.model.visibility
from occplan.model.camera import Cameras
from occplan.model.room import room_from_dict


def big_room(n_vertices: int, n_occluders: int, n_mounts: int) -> dict:
    """A wavy disc of radius ~1000 with a grid of 5 x 5 boxes and mounts spread on the outline
    (the same room as tests/test_reliability_rooms.py::big_room)."""
    ang = np.linspace(0, 2 * math.pi, n_vertices, endpoint=False)
    r = 1000 + 20 * np.sin(7 * ang)
    outline = np.column_stack([r * np.cos(ang), r * np.sin(ang)])
    k = math.ceil(math.sqrt(max(n_occluders, 1)))
    occ = []
    for i in range(n_occluders):
        x, y = -500 + 1000 * (i % k) / k, -500 + 1000 * (i // k) / k
        occ.append({"name": f"o{i}", "polygon": [[x, y], [x + 5, y], [x + 5, y + 5], [x, y + 5]]})
    mounts = [
        {
            "id": f"m{j}",
            "position": outline[(j * n_vertices) // n_mounts].tolist(),
            "aim_at": [0, 0],
        }
        for j in range(n_mounts)
    ]
    return {
        "format": "occplan-room/1",
        "name": "big",
        "floor": {"outline": outline.tolist()},
        "static_occluders": occ,
        "mounts": mounts,
    }


def load_version(path: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location("visibility_other", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["visibility_other"] = module
    spec.loader.exec_module(module)
    return module


def timed(module: ModuleType, room, cams: Cameras) -> tuple[float, float, int]:
    kwargs = {}
    if "max_region_cameras" in module.VisibilityMap.__init__.__code__.co_varnames:
        kwargs = {"max_region_cameras": None, "max_region_crossings": None}
    t = time.perf_counter()
    vis = module.VisibilityMap(room, cams, **kwargs)
    build = time.perf_counter() - t
    t = time.perf_counter()
    n = len(vis.regions)
    return build, time.perf_counter() - t, n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", help="another visibility.py to time side by side")
    ap.add_argument(
        "--all-mounts", action="store_true", help="also build all 200 mounts of the large room"
    )
    args = ap.parse_args()
    versions = [("this", occplan.model.visibility)]
    if args.against:
        versions.append(("against", load_version(args.against)))
    cases = [((10_000, 1_000, 200), 4), ((400, 0, 64), 16), ((400, 0, 64), 32), ((400, 0, 64), 64)]
    print(
        f"{'room (vertices, occluders)':<27} {'N':>3}  {'version':<8} {'build s':>8} "
        f"{'s/camera':>9} {'regions s':>10} {'regions':>8}"
    )
    rooms: dict = {}
    for spec, n in cases:
        room = rooms.setdefault(spec, room_from_dict(big_room(*spec)))
        cams = Cameras.from_mounts(room.mounts[:: spec[2] // n][:n])
        for label, module in versions:
            build, regions, count = timed(module, room, cams)
            print(
                f"{str(spec[:2]):<27} {n:>3}  {label:<8} {build:>8.2f} {build / n:>9.3f} "
                f"{regions:>10.2f} {count:>8}",
                flush=True,
            )
    if args.all_mounts:  # the visible polygons only: regions of 200 cameras are refused
        room = rooms[(10_000, 1_000, 200)]
        cams = Cameras.from_mounts(room.mounts)
        for label, module in versions:
            t = time.perf_counter()
            module.VisibilityMap(room, cams)
            build = time.perf_counter() - t
            print(f"{'(10000, 1000)':<27} {200:>3}  {label:<8} {build:>8.2f} {build / 200:>9.3f}")


if __name__ == "__main__":
    main()
