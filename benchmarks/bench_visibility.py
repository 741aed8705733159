"""Cost of the visibility point query (paper 4.3): ns per point-camera query, 1000 points x 8 cameras,
fast polar query (`VisibilityMap.sees`) against a shapely line-of-sight reference measured in the
same run. Target: under 200 ns per query.

    python benchmarks/bench_visibility.py [--points 1000] [--repeats 50]
"""

from __future__ import annotations

import argparse
import time
import tomllib
from pathlib import Path

import numpy as np
import shapely

from occplan.model.camera import Cameras, in_field_of_view
from occplan.model.room import Room, load_room, room_from_dict, select_mounts
from occplan.model.visibility import build_visibility

ROOMS = Path(__file__).resolve().parent.parent / "rooms"


def shapely_reference(room: Room, cameras: Cameras, points: np.ndarray) -> np.ndarray:
    """Exact reference: FOV test, then one shapely segment-in-free-floor test per candidate pair."""
    ok = in_field_of_view(cameras, points)
    li, ci = np.nonzero(ok)
    if len(li):
        lines = shapely.linestrings(np.stack([cameras.positions[ci], points[li]], axis=1))
        ok[li, ci] = shapely.covers(room.free_floor, lines)
    return ok


def flat(path: Path) -> Room:
    """The room of `path` as the paper's 2-D model (its mounting-height keys dropped), the model the
    shapely reference checks."""
    doc = tomllib.loads(path.read_text())
    for table in (doc.get("camera_model", {}), doc.get("crowd", {}), doc.get("target", {})):
        for key in ("height", "tilt_deg", "image_height_px", "visible_height"):
            table.pop(key, None)
    for item in doc.get("mounts", []) + doc.get("static_occluders", []):
        for key in ("height", "tilt_deg", "image_height_px"):
            item.pop(key, None)
    return room_from_dict(doc, source=str(path))


def best_of(fn, repeats: int) -> float:
    """Minimum wall time of `repeats` calls (the least disturbed one on a shared machine)."""
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=1000)
    ap.add_argument("--cameras", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=50)
    args = ap.parse_args()
    rng = np.random.default_rng(2007)
    print(
        f"{'room':<22} {'N':>2} {'build ms':>9} {'fast ns':>8} {'shapely ns':>11} {'ratio':>7}  agree"
    )
    for name in ("paper-sim", "retail-store", "airport-lounge", "l-shaped"):
        path = ROOMS / f"{name}.toml"
        if not path.exists():
            print(f"{name:<22} (rooms/{name}.toml not present)")
            continue
        given = load_room(path)
        if not given.is_2d:  # 2.5-D: timed here, checked against the 3-D oracle in the tests
            cams = Cameras.from_mounts(select_mounts(given, args.cameras))
            vis = build_visibility(given, cams)
            pts = rng.uniform(*np.reshape(given.free_floor.bounds, (2, 2)), (args.points, 2))
            vis.sees(pts)
            fast = best_of(lambda: vis.sees(pts), args.repeats)  # noqa: B023
            q = args.points * len(cams)
            print(
                f"{name + ' 2.5-D':<22} {len(cams):>2} {'':>9} {1e9 * fast / q:>8.1f} "
                f"{'':>11} {'':>7}  (tests/test_sightline.py)"
            )
        room = flat(path) if not given.is_2d else given
        cams = Cameras.from_mounts(select_mounts(room, args.cameras))
        t = time.perf_counter()
        vis = build_visibility(room, cams)
        build_ms = 1e3 * (time.perf_counter() - t)
        pts = rng.uniform(*np.reshape(room.free_floor.bounds, (2, 2)), (args.points, 2))
        vis.sees(pts)  # compile / load the numba kernel
        fast = best_of(lambda: vis.sees(pts), args.repeats)  # noqa: B023
        ref = best_of(lambda: shapely_reference(room, cams, pts), max(3, args.repeats // 10))  # noqa: B023
        agree = np.array_equal(vis.sees(pts), shapely_reference(room, cams, pts))
        q = args.points * len(cams)
        label = name if given.is_2d else f"{name} as 2-D"
        print(
            f"{label:<22} {len(cams):>2} {build_ms:>9.1f} {1e9 * fast / q:>8.1f} "
            f"{1e9 * ref / q:>11.1f} {ref / fast:>6.0f}x  {agree}"
        )


if __name__ == "__main__":
    main()
