"""Visibility (paper 4.3): the fast point query against an exact line-of-sight oracle, the visible
polygons, and the regions (they tile the free floor, one camera set each)."""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest
import shapely
from numba import njit
from sightline_oracle import in_fov_3d, static_clear_3d

from occplan.errors import InputError
from occplan.model.camera import Cameras
from occplan.model.room import Room, load_room, room_from_dict, select_mounts
from occplan.model.sightline import vertical_limits
from occplan.model.visibility import (
    MAX_REGION_CAMERAS,
    VisibilityMap,
    build_visibility,
    polar_sees,
    visible,
)

ROOMS = sorted((Path(__file__).parent.parent / "rooms").glob("*.toml"))

# An L-shaped floor (reflex corner at (30, 30)) with two pillars, a shelf and a pillar against the
# wall; cameras in a corner, at the reflex corner (one looking out of it along both walls: its view
# is two lobes meeting at the camera), on walls, looking along a wall, in the open with a range
# limit and on an occluder's corner.
L_ROOM = {
    "format": "occplan-room/1",
    "name": "L with pillars",
    "floor": {"outline": [[0, 0], [60, 0], [60, 30], [30, 30], [30, 60], [0, 60]]},
    "static_occluders": [
        {"name": "pillar 1", "center": [15, 15], "radius": 2},
        {"name": "pillar 2", "center": [45, 12], "radius": 3},
        {"name": "shelf", "polygon": [[10, 40], [20, 40], [20, 42], [10, 42]]},
        {"name": "wall pillar", "polygon": [[0, 25], [3, 25], [3, 28], [0, 28]]},
    ],
    "mounts": [
        {"id": "corner", "position": [0, 0], "aim_at": [30, 30]},
        {"id": "reflex", "position": [30, 30], "aim_at": [10, 10]},
        {"id": "reflex-wide", "position": [30, 30], "heading_deg": 225, "fov_deg": 170},
        {"id": "reflex-out", "position": [30, 30], "heading_deg": 45, "fov_deg": 170},
        {"id": "east-wall", "position": [60, 15], "heading_deg": 180},
        {"id": "north-wall", "position": [15, 60], "heading_deg": -90, "fov_deg": 120},
        {"id": "open-ranged", "position": [25, 10], "heading_deg": 30, "max_range": 20},
        {"id": "along-wall", "position": [0, 10], "heading_deg": 90, "fov_deg": 60},
        {"id": "occluder-corner", "position": [3, 25], "aim_at": [20, 5]},
        {"id": "se-corner", "position": [60, 0], "heading_deg": 135},
    ],
}

# A warehouse: a 12 x 8 grid of racks (96 occluders, most hidden behind others from any camera:
# the shadows that nearer racks cover are left out) and cameras on the walls and in the aisles.
WAREHOUSE = {
    "format": "occplan-room/1",
    "name": "warehouse",
    "floor": {"outline": [[0, 0], [130, 0], [130, 90], [0, 90]]},
    "static_occluders": [
        {"name": f"rack {i}-{j}", "polygon": [[x, y], [x + 4, y], [x + 4, y + 2], [x, y + 2]]}
        for i in range(12)
        for j in range(8)
        for x, y in [(6 + 10 * i, 6 + 10 * j + (i % 2))]
    ],
    "mounts": [
        {"id": "sw", "position": [0, 0], "aim_at": [65, 45]},
        {"id": "south", "position": [65, 0], "heading_deg": 90, "fov_deg": 120},
        {"id": "east", "position": [130, 40], "heading_deg": 180},
        {"id": "aisle", "position": [50, 45], "heading_deg": 10, "fov_deg": 150},
        {"id": "ne", "position": [130, 90], "aim_at": [60, 40], "fov_deg": 60},
    ],
}

# Found by the reliability property test: every shadow chain of camera m1 (on a wall, looking out
# of the floor) lies outside its FOV wedge.
WALL_OUT = {
    "format": "occplan-room/1",
    "name": "star 3179",
    "floor": {
        "outline": [
            [0.008800375199939372, 0.00035314268249915954],
            [0.008133923182342007, 0.0025678663692139726],
            [0.004450545546557415, 0.004151429724742883],
            [0.0019449162358337363, 0.0033984704092605983],
            [0.0011316113607834635, 0.006931331810303116],
            [-0.0012726512371914712, 0.00866018839932102],
            [-0.005501156322985614, 0.008199685621486598],
            [-0.0036964465845237206, 0.002706307804429444],
            [-0.0037736368052055064, 0.00131446283222856],
            [-0.0032725874319039358, 2.9847035349181265e-05],
            [-0.007327802797560602, -0.002399452560857141],
            [-0.0024196137872021096, -0.0022585055069497197],
            [-0.0031436689390700683, -0.005076816426523808],
            [-0.0019026913317704691, -0.00861521083861262],
            [0.0007660147830025127, -0.0036015432323163376],
            [0.0026147430068560206, -0.003972396551894178],
            [0.0038140076886752695, -0.0030035048994610266],
            [0.004925601064483757, -0.0020605536520491093],
        ]
    },
    "static_occluders": [
        {
            "name": "occluder 0",
            "polygon": [
                [-0.0017292584681156268, 0.0032417871314578124],
                [-0.0019232592931393586, 0.0013607248476928196],
                [-0.0002015681497411055, 0.0021429084848631937],
            ],
        }
    ],
    "mounts": [
        {
            "id": "m0",
            "position": [-0.005501156322985614, 0.008199685621486598],
            "aim_at": [-0.0018998271454037552, 0.0011268724171263867],
            "fov_deg": 166.4270876844769,
        },
        {
            "id": "m1",
            "position": [-0.006906304791590195, -0.0023873485236972024],
            "heading_deg": -109.90761473855922,
            "fov_deg": 66.54907733172985,
        },
        {
            "id": "m2",
            "position": [0.0019449162358337363, 0.0033984704092605983],
            "aim_at": [0.003367418150145333, 0.002517512861658251],
            "fov_deg": 170.9688886493719,
            "max_range": 0.015194999255340654,
        },
        {
            "id": "m3",
            "position": [-0.0036964465845237206, 0.002706307804429444],
            "heading_deg": -70.30610590912859,
        },
    ],
}
TEST_ROOMS = {"l-pillars": L_ROOM, "warehouse": WAREHOUSE, "wall-out": WALL_OUT}


@cache
def room_named(name: str) -> Room:
    if name in TEST_ROOMS:
        return room_from_dict(TEST_ROOMS[name], source=f"<{name}>")
    return load_room(next(p for p in ROOMS if p.stem == name))


@cache
def vis_of(name: str, spec: str | None = None) -> VisibilityMap:
    room = room_named(name)
    return build_visibility(room, Cameras.from_mounts(select_mounts(room, spec)))


ROOM_NAMES = [*TEST_ROOMS, *(p.stem for p in ROOMS)]


def size_of(room: Room) -> float:
    minx, miny, maxx, maxy = room.outline.bounds
    return math.hypot(maxx - minx, maxy - miny)


def line_of_sight(room: Room, cameras: Cameras, points: np.ndarray) -> np.ndarray:
    """The oracle (tests/sightline_oracle.py): in the FOV (horizontal, range, vertical) and the 3-D
    segment camera -> point stays inside the walls and out of every prism (touching is allowed)."""
    mounts = [room.mount(i) for i in cameras.ids]
    return in_fov_3d(room, mounts, points) & static_clear_3d(room, mounts, points)


def circle_distance(vis: VisibilityMap, ci: int, p: np.ndarray) -> float:
    """How far p is from the nearest circle bounding camera ci's view (range, vertical FOV)."""
    near, far = vertical_limits(vis.cameras, vis.room.visible_height)
    d = float(np.hypot(*(p - vis.cameras.positions[ci])))
    radii = [r for r in (vis.cameras.max_range[ci], near[ci], far[ci]) if np.isfinite(r)]
    return min((abs(d - r) for r in radii), default=math.inf)


def stress_points(room: Room, cameras: Cameras, rng: np.random.Generator) -> np.ndarray:
    """Uniform points over the outline's bounding box (a margin outside it too), points close to
    every camera, and points just either side of every shadow ray (camera through a vertex)."""
    s = size_of(room)
    minx, miny, maxx, maxy = room.outline.bounds
    uniform = rng.uniform(
        [minx - 0.02 * s, miny - 0.02 * s], [maxx + 0.02 * s, maxy + 0.02 * s], (4000, 2)
    )
    near = []
    for c in cameras.positions:
        r = s * 10 ** rng.uniform(-6, -1.5, 100)
        a = rng.uniform(0, 2 * math.pi, 100)
        near.append(c + np.column_stack([r * np.cos(a), r * np.sin(a)]))
    vertices = np.vstack(
        [np.asarray(room.outline.exterior.coords)]
        + [np.asarray(o.polygon.exterior.coords) for o in room.static_occluders]
    )
    rays = []
    for c in cameras.positions:
        v = vertices[rng.choice(len(vertices), min(len(vertices), 60), replace=False)]
        d = v - c
        dist = np.hypot(*d.T)[:, None]
        ok = dist[:, 0] > 1e-6 * s
        u, dist = d[ok] / dist[ok], dist[ok]
        t = dist * rng.uniform(0.5, 3.0, (len(u), 1))
        side = rng.choice([-1.0, 1.0], (len(u), 1)) * 1e-6 * s
        rays.append(c + u * t + side * np.column_stack([-u[:, 1], u[:, 0]]))
    return np.vstack([uniform, *near, *rays])


@pytest.mark.parametrize("name", ROOM_NAMES)
def test_query_agrees_with_exact_line_of_sight(name: str) -> None:
    vis = vis_of(name)
    room, cams = vis.room, vis.cameras
    pts = stress_points(room, cams, np.random.default_rng(11))
    fast = vis.sees(pts)
    exact = line_of_sight(room, cams, pts)
    assert fast.shape == exact.shape == (len(pts), len(cams))
    tol = 1e-9 * size_of(room)
    for li, ci in np.argwhere(fast != exact):  # allowed only on a shadow / wedge / range edge
        p = shapely.Point(pts[li])
        near_edge = vis.visible_polygons[ci].boundary.distance(p) <= tol
        near_range = circle_distance(vis, ci, pts[li]) <= tol
        assert near_edge or near_range, (cams.ids[ci], pts[li].tolist(), fast[li, ci])
    assert fast.any() and not fast.all()


def test_reflex_corner_and_pillar_shadows() -> None:
    vis = vis_of("l-pillars")
    ids = vis.cameras.ids

    def seen(camera: str, *points: tuple[float, float]) -> list[bool]:
        return vis.sees(np.array(points))[:, ids.index(camera)].tolist()

    # Corner camera at (0, 0): pillar 1 (centre (15, 15), radius 2) lies on the line of sight to
    # (25, 25); the line to (25, 21) passes |25*15 - 21*15| / |(25, 21)| = 1.84 from the centre
    # (hidden); the line to (25, 18) passes 105 / |(25, 18)| = 3.41 from it (seen).
    assert seen("corner", (25, 25), (25, 21), (25, 18)) == [False, False, True]
    # North-wall camera at (15, 60) looking down: the segment to (55, 20) crosses x = 30 at
    # y = 45, outside the L (shadow of the reflex corner (30, 30)); the one to (40, 5) crosses it
    # at y = 27, inside, and clears pillar 2 (7.4 from its centre) and the shelf.
    assert seen("north-wall", (55, 20), (40, 5)) == [False, True]
    # A wide camera in the reflex corner, looking into the L, sees down both arms, but not (5, 50)
    # behind the shelf: the segment crosses y = 41 at x = 16.25, inside the shelf (10..20).
    assert seen("reflex-wide", (5, 35), (45, 5), (5, 50)) == [True, True, False]
    # Looking out of the reflex corner (FOV 170° centred on the missing quadrant): both arms, along
    # the walls, are seen; the missing quadrant is not.
    assert seen("reflex-out", (55, 25), (35, 29), (25, 55), (29, 35), (40, 40)) == [True] * 4 + [
        False
    ]
    assert len(shapely.get_parts(vis.visible_polygons[ids.index("reflex-out")])) == 2
    # Points inside an occluder or outside the floor are never seen.
    assert not vis.sees(np.array([[15.0, 15.0], [45.0, 45.0], [-1.0, 5.0]])).any()


def test_wall_and_corner_cameras_in_an_empty_square() -> None:
    room = room_from_dict(
        {
            "format": "occplan-room/1",
            "name": "square",
            "floor": {"outline": [[0, 0], [100, 0], [100, 100], [0, 100]]},
            "mounts": [
                {"id": "corner", "position": [0, 0], "aim_at": [50, 50]},
                {"id": "wall", "position": [50, 0], "aim_at": [50, 50]},
                {"id": "facing-wall", "position": [50, 0], "heading_deg": -90},
            ],
        }
    )
    vis = build_visibility(room, Cameras.from_mounts(room.mounts))
    areas = [p.area for p in vis.visible_polygons]
    # Corner camera, FOV 90° along both walls: the whole square. Wall camera, FOV 90° upward: the
    # square minus the two triangles below the 45° rays, 10000 - 2 * (50 * 50 / 2) = 7500.
    assert areas[0] == pytest.approx(10000.0, rel=1e-9)
    assert areas[1] == pytest.approx(7500.0, rel=1e-9)
    assert areas[2] == 0.0
    pts = np.random.default_rng(2).uniform(0, 100, (2000, 2))
    seen = vis.sees(pts)
    assert seen[:, 0].all()
    np.testing.assert_array_equal(seen[:, 1], pts[:, 1] > np.abs(pts[:, 0] - 50))
    assert not seen[:, 2].any()


def test_range_limit() -> None:
    vis = vis_of("l-pillars")
    i = vis.cameras.ids.index("open-ranged")
    c, r = vis.cameras.positions[i], vis.cameras.max_range[i]
    a = vis.cameras.headings[i]
    u = np.array([math.cos(a), math.sin(a)])
    got = vis.sees(np.array([c + 0.999 * r * u, c + 1.001 * r * u]))[:, i]
    np.testing.assert_array_equal(got, [True, False])
    assert vis.visible_polygons[i].area <= math.radians(90) / 2 * r**2 + 1e-9


def test_numba_callable_form_matches_sees() -> None:
    vis = vis_of("l-pillars")
    pv = vis.polar

    @njit
    def count_seen(points, pv):
        out = np.zeros(pv.origin.shape[0], dtype=np.int64)
        for l in range(points.shape[0]):  # noqa: E741
            for i in range(pv.origin.shape[0]):
                if polar_sees(pv, points[l, 0], points[l, 1], i):
                    out[i] += 1
        return out

    pts = np.random.default_rng(5).uniform(-1, 61, (3000, 2))
    np.testing.assert_array_equal(count_seen(pts, pv), vis.sees(pts).sum(axis=0))
    x, y = 20.0, 20.0
    assert visible(x, y, 0, *pv) == vis.sees(np.array([[x, y]]))[0, 0]


def test_no_cameras_and_empty_input() -> None:
    room = room_named("paper-sim")
    vis = build_visibility(room, Cameras.from_mounts([]))
    assert vis.sees(np.zeros((3, 2))).shape == (3, 0)
    assert len(vis.regions) == 1 and vis.regions[0].cameras == ()
    assert vis.regions[0].area == pytest.approx(room.free_floor.area)
    assert vis_of("paper-sim").sees(np.zeros((0, 2))).shape == (0, 8)
    assert vis_of("paper-sim").region_of(np.zeros((0, 2))).shape == (0,)


@pytest.mark.parametrize("name", ROOM_NAMES)
def test_regions_tile_the_free_floor(name: str) -> None:
    vis = vis_of(name)
    free = vis.room.free_floor
    regions = vis.regions
    polys = np.array([r.polygon for r in regions], dtype=object)
    assert [r.id for r in regions] == list(range(len(regions)))
    # Areas add up to the free floor and nothing lies outside it.
    assert sum(r.area for r in regions) == pytest.approx(free.area, rel=1e-9)
    assert shapely.difference(shapely.union_all(polys), free).area <= 1e-9 * free.area
    # Pairwise overlaps have zero area; neighbours sharing an edge differ in camera set (maximal).
    tree = shapely.STRtree(polys)
    a, b = tree.query(polys, predicate="intersects")
    pairs = a < b
    a, b = a[pairs], b[pairs]
    overlap = shapely.area(shapely.intersection(polys[a], polys[b]))
    assert overlap.max(initial=0.0) <= 1e-9 * free.area
    shared = shapely.length(
        shapely.intersection(shapely.boundary(polys[a]), shapely.boundary(polys[b]))
    )
    for i, j in zip(
        a[shared > 1e-6 * size_of(vis.room)], b[shared > 1e-6 * size_of(vis.room)], strict=True
    ):
        assert regions[i].cameras != regions[j].cameras
    # Each region is labelled with the cameras that see it (checked at an inner point).
    inner = shapely.point_on_surface(polys)
    coords = shapely.get_coordinates(inner)
    seen = vis.sees(coords)
    tol = 1e-7 * size_of(vis.room)
    chord = 1 - math.cos(math.pi / (4 * 64))  # the polygons' 64-gon circles (range, vertical FOV)
    for r, pt, row in zip(regions, inner, seen, strict=True):
        if r.polygon.boundary.distance(pt) > tol:
            odd = set(np.flatnonzero(row).tolist()) ^ set(r.cameras)
            xy = np.array([pt.x, pt.y])
            assert all(circle_distance(vis, i, xy) <= chord * size_of(vis.room) for i in odd), (
                r.cameras,
                odd,
            )


@pytest.mark.parametrize("name", ["l-pillars", "paper-sim", "retail-store"])
def test_region_of_locates_points(name: str) -> None:
    if name != "l-pillars" and name not in ROOM_NAMES:
        pytest.skip(f"rooms/{name}.toml not present")
    vis = vis_of(name)
    room = vis.room
    minx, miny, maxx, maxy = room.outline.bounds
    pts = np.random.default_rng(9).uniform([minx - 1, miny - 1], [maxx + 1, maxy + 1], (3000, 2))
    rid = vis.region_of(pts)
    on_floor = shapely.intersects_xy(room.free_floor, *pts.T)
    np.testing.assert_array_equal(rid >= 0, on_floor)
    for k in np.unique(rid[rid >= 0]):
        assert shapely.intersects_xy(vis.regions[k].polygon, *pts[rid == k].T).all()
    seen = vis.sees(pts)
    for l in np.flatnonzero(rid >= 0)[:500]:  # noqa: E741
        assert tuple(np.flatnonzero(seen[l])) == vis.regions[rid[l]].cameras


@pytest.mark.parametrize("n", range(1, 9))
def test_region_count_bounded_by_line_arrangement(n: int) -> None:
    # Open convex room, no static occluders: the regions are faces of the arrangement of the 2N
    # wedge rays, at most 1 + 2N + C(2N, 2) of them (quadratic in N, paper 4.3); no slivers.
    vis = vis_of("paper-sim-open", str(n))
    assert len(vis.regions) <= 1 + 2 * n + math.comb(2 * n, 2)


def test_visible_polygons_are_star_shaped_from_the_camera() -> None:
    vis = vis_of("l-pillars")
    free = vis.room.free_floor
    for i, poly in [
        (i, p) for i, g in enumerate(vis.visible_polygons) for p in shapely.get_parts(g)
    ]:
        if poly.is_empty:
            continue
        ring = np.asarray(poly.exterior.coords)
        c = vis.cameras.positions[i]
        segs = shapely.linestrings(np.stack([np.broadcast_to(c, ring.shape), ring], axis=1))
        buffered = free.buffer(1e-7)
        assert shapely.covers(buffered, segs[np.hypot(*(ring - c).T) > 1e-6]).all()


def partition_room(with_partition: bool = True) -> Room:
    """100 x 100 square, cameras c1 (0, 0) and c3 (100, 0) aimed at the centre (FOV 90°), and
    optionally the partition [40, 60] x [55, 60]."""
    return room_from_dict(
        {
            "format": "occplan-room/1",
            "name": "square with a partition",
            "floor": {"outline": [[0, 0], [100, 0], [100, 100], [0, 100]]},
            "static_occluders": (
                [{"name": "partition", "polygon": [[40, 55], [60, 55], [60, 60], [40, 60]]}]
                if with_partition
                else []
            ),
            "mounts": [
                {"id": "c1", "position": [0, 0], "aim_at": [50, 50]},
                {"id": "c3", "position": [100, 0], "aim_at": [50, 50]},
            ],
        }
    )


def test_two_corner_cameras_hand_worked_regions() -> None:
    # Cameras c1 (0, 0) and c3 (100, 0), FOV 90° aimed at the centre: each sees the whole square
    # except the shadow of the partition [40, 60] x [55, 60]. c1's shadow lies between the rays
    # through (60, 55) and (40, 60) (y = 11x/12, y = 1.5x); c3's is the mirror image. Both
    # shadows overlap above the partition where y/1.5 <= x <= 100 - y/1.5, 60 <= y <= 75:
    #   area = integral_60^75 (100 - 4y/3) dy = 150.
    # Regions: unseen (that triangle), c1 only, c3 only, and c1+c3 in two parts (below the
    # partition, and the strip above it between the overlapping shadows' outer rays): 5 in all.
    room = partition_room()
    vis = build_visibility(room, Cameras.from_mounts(room.mounts))
    areas = vis.coverage_areas()
    assert areas[0] == pytest.approx(150.0, rel=1e-9)
    assert sorted(len(r.cameras) for r in vis.regions) == [0, 1, 1, 2, 2]
    # Without the partition, both corner cameras see everything: a single region, no slivers
    # along the walls their FOV edges run on.
    room = partition_room(False)
    open_vis = build_visibility(room, Cameras.from_mounts(room.mounts))
    assert [r.cameras for r in open_vis.regions] == [(0, 1)]
    assert open_vis.regions[0].area == pytest.approx(10000.0, rel=1e-12)


def test_regions_are_computed_only_when_asked_and_refused_above_the_limits() -> None:
    room = room_named("warehouse")
    cams = Cameras.from_mounts(room.mounts)
    vis = build_visibility(room, cams, max_region_cameras=4)
    # The point query and the visible polygons need no regions.
    assert vis.sees(np.array([[65.0, 3.0]])).shape == (1, 5)
    assert all(p.area > 0 for p in vis.visible_polygons)
    assert "regions" not in vis.__dict__
    with pytest.raises(InputError, match=r"regions of 5 cameras: refused above 4 cameras"):
        vis.coverage_areas()
    with pytest.raises(InputError, match=r"cross more than 10 times"):
        build_visibility(room, cams, max_region_crossings=10).coverage_areas()
    # Asked for explicitly: no limit.
    free = room.free_floor.area
    unlimited = build_visibility(room, cams, max_region_cameras=None, max_region_crossings=None)
    assert sum(r.area for r in unlimited.regions) == pytest.approx(free, rel=1e-9)
    assert len(unlimited.regions) == len(vis_of("warehouse").regions)


def test_default_limits_refuse_many_cameras_in_one_line() -> None:
    # 65 mounts on the walls of an empty square: one camera past the default limit.
    side = [[x, 0.0] for x in np.linspace(5, 95, 33)] + [[x, 100.0] for x in np.linspace(5, 95, 32)]
    room = room_from_dict(
        {
            "format": "occplan-room/1",
            "name": "many",
            "floor": {"outline": [[0, 0], [100, 0], [100, 100], [0, 100]]},
            "mounts": [
                {"id": f"m{k}", "position": p, "aim_at": [50, 50]} for k, p in enumerate(side)
            ],
        }
    )
    vis = build_visibility(room, Cameras.from_mounts(room.mounts))
    assert len(vis.cameras) == MAX_REGION_CAMERAS + 1
    with pytest.raises(InputError) as err:
        vis.region_of(np.array([[50.0, 50.0]]))
    message = str(err.value)
    assert "\n" not in message and "65 cameras" in message and f"{MAX_REGION_CAMERAS}" in message
    # The limit is about the cameras chosen; the advice names no command-line flag.
    assert err.value.parameter == "cameras" and "--" not in message
