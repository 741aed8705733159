"""The 2.5-D line of sight (issue 13, docs/geometry.md): the point query and the world's NaN causes
against an independent 3-D oracle (tests/sightline_oracle.py: segment against prisms and
cylinders) on random and grazing (camera, point, crowd) cases; heights that reduce the rule to the
paper's flat model give the 2-D room's numbers exactly."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import shapely
from sightline_oracle import in_fov_3d, people_block_3d, static_clear_3d

from occplan.model.camera import Cameras
from occplan.model.room import Room, load_room, room_from_dict
from occplan.model.sightline import people_block_from, people_block_span
from occplan.model.visibility import build_visibility
from occplan.model.world import NaNCause, measure, simulate_world

# A 20 m x 12 m hall with an L-shaped wall, a counter, a shelf, a low table, a round pillar with a
# top and a full-height column; random cameras are placed in it.
OCCLUDERS = [
    {"name": "wall", "polygon": [[12, 0], [13, 0], [13, 4], [15, 4], [15, 5], [12, 5]]},
    {"name": "counter", "polygon": [[3, 3], [7, 3], [7, 4], [3, 4]], "height": 1.0},
    {"name": "shelf", "polygon": [[4, 7], [9, 8], [8.6, 9], [3.6, 8]], "height": 2.0},
    {"name": "table", "polygon": [[15, 8], [17, 8], [16, 10]], "height": 0.8},
    {"name": "drum", "center": [10, 6], "radius": 0.6, "height": 1.5},
    {"name": "column", "center": [17, 3], "radius": 0.4},
]


def random_room(rng: np.random.Generator, n_cameras: int = 8) -> Room:
    """The hall with random cameras (position, heading, FOV, height, tilt, range, image height),
    a random crowd height and diameter and target reference."""
    crowd_h = float(rng.uniform(1.4, 2.0))
    doc = {
        "format": "occplan-room/1",
        "name": "hall",
        "floor": {"outline": [[0, 0], [20, 0], [20, 12], [0, 12]]},
        "static_occluders": copy.deepcopy(OCCLUDERS),
        "camera_model": {"fov_deg": 90.0, "image_width_px": 1280, "height": 3.0},
        "mounts": [],
        "crowd": {"count": 3, "diameter": float(rng.uniform(0.4, 0.9)), "height": crowd_h},
        "target": {"height": crowd_h, "visible_height": float(rng.uniform(0.3, 1.0) * crowd_h)},
    }
    free = room_from_dict({**doc, "mounts": [{"id": "x", "position": [1, 1], "heading_deg": 0}]})
    shapely.prepare(free.outline)
    while len(doc["mounts"]) < n_cameras:
        p = rng.uniform([0, 0], [20, 12])
        if any(shapely.Point(p).distance(o.polygon) < 1e-3 for o in free.static_occluders):
            continue  # keep cameras off the occluders (on top of a counter is tested elsewhere)
        m = {
            "id": f"c{len(doc['mounts'])}",
            "position": p.tolist(),
            "heading_deg": float(rng.uniform(-180, 180)),
            "fov_deg": float(rng.uniform(40, 150)),
            "height": float(rng.choice([rng.uniform(0.5, 1.6), rng.uniform(1.8, 6.0)])),
            "tilt_deg": float(rng.uniform(-20, 60)),
        }
        if rng.random() < 0.3:
            m["max_range"] = float(rng.uniform(5, 15))
        if rng.random() < 0.3:
            m["image_height_px"] = float(rng.uniform(300, 1280))
        doc["mounts"].append(m)
    return room_from_dict(doc)


def grazing_points(room: Room, rng: np.random.Generator, n: int) -> np.ndarray:
    """Points whose sight line from a random camera passes just over or just under an occluder's
    top edge, or just beside a vertex (relative offsets of 1e-7)."""
    out = []
    finite = [o for o in room.static_occluders if o.height is not None]
    vh = room.visible_height
    while len(out) < n:
        m = room.mounts[rng.integers(len(room.mounts))]
        o = finite[rng.integers(len(finite))]
        c, H = np.asarray(m.position), m.model.height
        edge = shapely.LineString(o.polygon.exterior.coords)
        p = np.asarray(edge.interpolate(rng.random(), normalized=True).coords[0])
        if H > o.height > vh:  # over the top: the line is at the top height above p
            t = (H - o.height) / (H - vh)
        elif H < o.height and vh > o.height:
            t = (o.height - H) / (vh - H)
        else:
            t = float(rng.uniform(0.3, 0.9))
        x = c + (p - c) / t * (1 + rng.choice([-1, 1]) * 1e-7)
        if rng.random() < 0.3:  # beside a vertex instead
            v = np.asarray(o.polygon.exterior.coords)[rng.integers(len(o.polygon.exterior.coords))]
            u = (v - c) / np.hypot(*(v - c))
            x = (
                c
                + u * np.hypot(*(v - c)) * rng.uniform(1.1, 3)
                + rng.choice([-1, 1]) * 1e-7 * u[::-1] * [-1, 1]
            )
        out.append(x)
    return np.array(out)


def crowd_near_lines(room: Room, x: np.ndarray, rng: np.random.Generator, m: int) -> np.ndarray:
    """(L, m, 2) people near the sight line of a random camera to each point: at random along it,
    grazing its side (distance r (1 +- 1e-7)) or grazing the top (leaving the cylinder at the
    crowd height +- 1e-7 of the segment)."""
    r = room.crowd.diameter / 2
    vh, hc = room.visible_height, room.crowd_height
    people = np.empty((len(x), m, 2))
    for li, p in enumerate(x):
        mount = room.mounts[rng.integers(len(room.mounts))]
        c, H = np.asarray(mount.position), mount.model.height
        v = p - c
        L = max(float(np.hypot(*v)), 1e-9)
        u, nrm = v / L, np.array([-v[1], v[0]]) / L
        for k in range(m):
            kind = rng.integers(3)
            t = rng.uniform(0, 1)
            side = rng.uniform(-2, 2) * r
            if kind == 1:
                side = rng.choice([-1, 1]) * r * (1 + rng.choice([-1, 1]) * 1e-7)
            elif kind == 2 and H > hc > vh:
                t0 = (H - hc) / (H - vh)
                t = t0 - r / L * (1 + rng.choice([-1, 1]) * 1e-7)
                side = 0.0
            people[li, k] = c + t * L * u + side * nrm
    return people


def expected_causes(room: Room, x: np.ndarray, people: np.ndarray) -> np.ndarray:
    mounts = list(room.mounts)
    fov = in_fov_3d(room, mounts, x)
    static = static_clear_3d(room, mounts, x)
    blocked = people_block_3d(room, mounts, x, people)
    out = np.full(fov.shape, NaNCause.SEEN, dtype=np.int8)
    out[blocked] = NaNCause.PEOPLE
    out[~static] = NaNCause.STATIC
    out[~fov] = NaNCause.FOV
    return out


def check_rooms(n_rooms: int, n_points: int, seed: int) -> int:
    """Point query and world causes against the oracle; returns the number of cases checked."""
    rng = np.random.default_rng(seed)
    cases = 0
    for _ in range(n_rooms):
        room = random_room(rng)
        cams = Cameras.from_mounts(room.mounts)
        vis = build_visibility(room, cams)
        free = room.free_floor
        uni = rng.uniform([0, 0], [20, 12], (n_points, 2))
        x = np.vstack([uni[shapely.contains_xy(free, *uni.T)], grazing_points(room, rng, n_points)])
        x = x[shapely.contains_xy(free, *x.T)]
        mounts = list(room.mounts)
        want = in_fov_3d(room, mounts, x) & static_clear_3d(room, mounts, x)
        got = vis.sees(x)
        bad = np.argwhere(got != want)
        assert not len(bad), [(room.mounts[i].id, x[li].tolist(), got[li, i]) for li, i in bad[:5]]
        people = crowd_near_lines(room, x, rng, 3)
        _, causes = measure(room, cams, x, people, room.crowd.diameter, 0, vis)
        want_causes = expected_causes(room, x, people)
        bad = np.argwhere(causes != want_causes)
        assert not len(bad), [
            (room.mounts[i].id, x[li].tolist(), causes[li, i], want_causes[li, i])
            for li, i in bad[:5]
        ]
        cases += x.shape[0] * len(cams)
    return cases


def test_point_query_and_world_causes_agree_with_the_3d_oracle() -> None:
    assert check_rooms(n_rooms=3, n_points=150, seed=1) >= 5000


@pytest.mark.slow
def test_point_query_and_world_causes_agree_with_the_3d_oracle_at_scale() -> None:
    assert check_rooms(n_rooms=40, n_points=250, seed=2) >= 100_000


def test_the_oracle_sees_each_kind_of_case() -> None:
    """The random cases are not trivial: every cause occurs often, and the heights matter (the
    flat rule would call many of them otherwise)."""
    rng = np.random.default_rng(3)
    room = random_room(rng)
    x = np.vstack([rng.uniform([0, 0], [20, 12], (400, 2)), grazing_points(room, rng, 200)])
    x = x[shapely.contains_xy(room.free_floor, *x.T)]
    causes = expected_causes(room, x, crowd_near_lines(room, x, rng, 3))
    counts = np.bincount(causes.ravel(), minlength=4)
    assert (counts[:4] > 0.03 * causes.size).all(), counts
    mounts = list(room.mounts)
    clear = static_clear_3d(room, mounts, x)
    for i, m in enumerate(mounts):
        segs = shapely.linestrings(np.stack([np.broadcast_to(m.position, x.shape), x], axis=1))
        clear[:, i] ^= shapely.covers(room.free_floor, segs)  # every occluder a wall
    assert clear.mean() > 0.02  # the share the tops change


def test_people_block_from_is_the_issues_t0() -> None:
    room = load_room("retail-store")
    cams = Cameras.from_mounts(room.mounts)
    t0 = people_block_from(cams, room.crowd_height, room.visible_height)
    H, hc, vh = cams.heights, room.crowd_height, room.visible_height
    np.testing.assert_allclose(t0, (H - hc) / (H - vh))
    # a camera no higher than the people: all of the segment; a visible point above them: none
    low = Cameras.from_mounts([room.mounts[0]])
    object.__setattr__(low, "heights", np.array([1.5]))
    assert people_block_from(low, 1.75, 1.0)[0] == 0.0
    lo, hi = people_block_span(low, 1.75, 1.9)  # camera below them, P above: the first part
    assert lo[0] == 0.0 and hi[0] == pytest.approx((1.75 - 1.5) / (1.9 - 1.5))
    lo, hi = people_block_span(cams, 1.75, 1.8)
    assert (lo >= hi).all()


def _reduced(room: Room, h: float) -> Room:
    """The room with cameras, people and the target reference at one height h, occluders without
    a top and a vertical FOV that clips nothing (tilt 0)."""
    d = room.to_dict()
    d["camera_model"]["height"] = h
    d["crowd"]["height"] = h
    d["target"]["height"] = h
    d["target"]["visible_height"] = h
    return room_from_dict(d)


@pytest.mark.parametrize("name", ["paper-sim", "retail-store"])
def test_heights_that_reduce_to_2d_give_the_2d_numbers(name: str) -> None:
    flat = load_room(name)
    if not flat.is_2d:  # a facility room: its flat form
        d = flat.to_dict()
        for part in ("crowd", "target"):
            for k in ("height", "visible_height"):
                d[part].pop(k, None)
        for k in ("height", "tilt_deg"):
            d["camera_model"].pop(k, None)
        for o in d["static_occluders"]:
            o.pop("height", None)
        for m in d["mounts"]:  # mount height options (issue 14)
            m.pop("heights", None)
        flat = room_from_dict(d)
    high = _reduced(flat, 1.7)
    assert flat.is_2d and not high.is_2d
    cams_flat = Cameras.from_mounts(flat.mounts)
    cams_high = Cameras.from_mounts(high.mounts)
    vf, vh = build_visibility(flat, cams_flat), build_visibility(high, cams_high)
    for a, b in zip(vf.visible_polygons, vh.visible_polygons, strict=True):
        assert shapely.equals_exact(a, b, 0.0)
    ra, rb = vf.regions, vh.regions
    assert [r.cameras for r in ra] == [r.cameras for r in rb]
    assert all(shapely.equals_exact(a.polygon, b.polygon, 0.0) for a, b in zip(ra, rb, strict=True))
    ta = simulate_world(flat, None, 10, 60, seed=4)
    tb = simulate_world(high, None, 10, 60, seed=4)
    np.testing.assert_array_equal(ta.causes, tb.causes)
    np.testing.assert_array_equal(ta.measurements, tb.measurements)
    assert (ta.causes == NaNCause.PEOPLE).any()


def test_heights_change_what_is_seen() -> None:
    """The retail store's cameras at 3 m see over the 1 m checkouts and 0.9 m produce tables, and
    over the people near the camera; its flat form does not."""
    room = load_room("retail-store")
    t = simulate_world(room, None, room.crowd.count, 200, seed=5)
    stats = t.visibility_stats()
    people = np.mean([s["people"] for s in stats.values()])
    d = room.to_dict()
    for part in ("crowd", "target"):
        d[part].pop("height", None)
    for k in ("height", "tilt_deg"):
        d["camera_model"].pop(k, None)
    for o in d["static_occluders"]:
        o.pop("height", None)
    for m in d["mounts"]:  # mount height options (issue 14)
        m.pop("heights", None)
    flat = room_from_dict(d)
    tf = simulate_world(flat, None, flat.crowd.count, 200, seed=5)
    people_flat = np.mean([s["people"] for s in tf.visibility_stats().values()])
    assert people < 0.75 * people_flat  # 3 m cameras: only the last third of the line is low enough
    assert t.seen.mean() > tf.seen.mean()
