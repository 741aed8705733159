"""Load a room through the Python API and print its visibility regions (paper section 4.3).

    python examples/room_regions.py                       # the bundled paper-sim, all mounts
    python examples/room_regions.py retail-store --cameras aisles
    python examples/room_regions.py my-room.toml --cameras 4

A region is a maximal part of the free floor seen by exactly the same set of cameras; the tracker
assigns each particle the cameras of its region. The paper notes there are at most O(N^2) of them.
"""

from __future__ import annotations

import argparse

import numpy as np
import shapely

from occplan.model.camera import Cameras
from occplan.model.room import load_room, room_summary, select_mounts
from occplan.model.visibility import build_visibility


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("room", nargs="?", default="paper-sim", help="room file or bundled name")
    parser.add_argument("--cameras", default=None, help="camera-set id, count N or id,id,...")
    args = parser.parse_args()

    room = load_room(args.room)  # a file or a bundled room's name; RoomError: file, field, reason
    mounts = select_mounts(room, args.cameras)
    cameras = Cameras.from_mounts(mounts)
    vis = build_visibility(room, cameras)
    u = room.units
    print(room_summary(room))
    print(f"cameras: {', '.join(cameras.ids)}")

    print(f"\n{'region':>6}  {'area':>10}  {'centroid':>18}  cameras")
    for r in sorted(vis.regions, key=lambda r: -r.area):
        names = ", ".join(cameras.ids[i] for i in r.cameras) or "(none)"
        cx, cy = r.centroid
        print(f"{r.id:>6}  {r.area:>10.3g}  ({cx:>7.2f}, {cy:>7.2f})  {names}")
    print(f"\n{len(vis.regions)} regions over {room.free_floor.area:.2f} {u}² of free floor")

    # Cross-check with the point query the tracker uses: sample the free floor on a grid.
    minx, miny, maxx, maxy = room.free_floor.bounds
    xs, ys = np.meshgrid(np.linspace(minx, maxx, 200), np.linspace(miny, maxy, 200))
    pts = np.column_stack([xs.ravel(), ys.ravel()])
    pts = pts[shapely.contains_xy(room.free_floor, pts[:, 0], pts[:, 1])]
    seen = vis.sees(pts)  # (L, N) bool
    for i, cid in enumerate(cameras.ids):
        print(
            f"{cid:>8} sees {seen[:, i].mean():6.1%} of the free floor (grid of {len(pts)} points)"
        )

    by_count = vis.coverage_areas()  # area seen by exactly k cameras, k = 0..N
    shares = [by_count[0], by_count[1], by_count[2], by_count[3:].sum()]
    total = max(by_count.sum(), 1e-300)
    print(
        "seen by 0 / 1 / 2 / 3+ cameras: "
        + " / ".join(f"{a:.2f} {u}² ({a / total:.0%})" for a in shares)
    )


if __name__ == "__main__":
    main()
