"""Random-waypoint motion and the free-space geometry (occplan.model.motion), against shapely oracles."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely

from occplan.model.motion import FreeSpace, MotionParams, Regime, sample_free_points, walk
from occplan.model.room import load_room, room_from_dict

ROOMS = Path(__file__).resolve().parents[1] / "rooms"


def square_room(occluders=(), size=20.0, crowd=None):
    doc = {
        "format": "occplan-room/1",
        "name": "test square",
        "floor": {"outline": [[0, 0], [size, 0], [size, size], [0, size]]},
        "static_occluders": [{"name": f"o{i}", "polygon": p} for i, p in enumerate(occluders)],
        "mounts": [{"id": "c1", "position": [0, 0], "aim_at": [size / 2, size / 2]}],
    }
    if crowd:
        doc["crowd"] = crowd
    return room_from_dict(doc)


def u_room():
    """A U-shaped floor: a long wall from the south splits the room into two legs joined at the north."""
    return room_from_dict(
        {
            "format": "occplan-room/1",
            "name": "U",
            "floor": {"outline": [[0, 0], [30, 0], [30, 20], [0, 20]]},
            "static_occluders": [{"polygon": [[14, 0], [16, 0], [16, 15], [14, 15]]}],
            "mounts": [{"id": "c1", "position": [0, 0], "aim_at": [5, 5]}],
            "crowd": {"count": 5, "diameter": 1.0, "speed": 0.8, "motion_noise": 0.25},
        }
    )


@pytest.fixture(scope="module", params=["u", "retail-store", "l-shaped"])
def room(request):
    if request.param == "u":
        return u_room()
    return load_room(ROOMS / f"{request.param}.toml")


def test_motion_params_are_the_papers_and_regime_probabilities_sum_to_one():
    p = MotionParams()
    assert (p.beta1, p.lambda1, p.beta2, p.lambda2, p.phi) == (0.05, 0.9, 0.9, 0.05, 0.7)
    probs = p.regime_probabilities(np.array([True, False]))
    np.testing.assert_allclose(probs.sum(axis=1), 1.0)
    assert probs[0, Regime.CT] == 0.9 and probs[1, Regime.MTT] == 0.9
    assert probs[0, Regime.W] == pytest.approx(0.05)


@pytest.mark.parametrize("clearance", [0.0, 0.4])
def test_contains_and_segments_agree_with_shapely(room, clearance):
    fs = FreeSpace(room, clearance)
    x0, y0, x1, y1 = room.outline.bounds
    rng = np.random.default_rng(1)
    pts = rng.uniform((x0 - 1, y0 - 1), (x1 + 1, y1 + 1), (20000, 2))
    inside = shapely.contains_xy(fs.geometry, pts[:, 0], pts[:, 1])
    np.testing.assert_array_equal(fs.contains(pts), inside)
    a = pts[:5000]
    b = a + rng.normal(0, (x1 - x0) / 4, a.shape)
    ref = shapely.covers(fs.geometry, shapely.linestrings(np.stack([a, b], axis=1)))
    got = fs.segment_is_free(a, b)
    np.testing.assert_array_equal(got, ref)
    assert 0.05 < got.mean() < 0.9  # the test exercises both outcomes


def test_sample_free_points_uniform_in_free_floor():
    room = square_room([[[5, 5], [15, 5], [15, 10], [5, 10]]])
    rng = np.random.default_rng(2)
    pts = sample_free_points(room, 20000, rng)
    assert pts.shape == (20000, 2)
    assert shapely.contains_xy(room.free_floor, pts[:, 0], pts[:, 1]).all()
    # uniform: share in the lower strip y < 5 equals its share of the free area (100 / 350)
    share = np.mean(pts[:, 1] < 5)
    assert share == pytest.approx(100 / 350, abs=4 * np.sqrt(0.29 * 0.71 / 20000))
    np.testing.assert_allclose(pts.mean(axis=0), room.free_centroid, atol=0.15)


def test_targets_are_in_line_of_sight_and_uniform_in_a_convex_room(room):
    fs = FreeSpace(room, 0.25)
    rng = np.random.default_rng(3)
    origins = fs.sample(2000, rng)
    targets = fs.draw_targets(origins, rng)
    lines = shapely.linestrings(np.stack([origins, targets], axis=1))
    assert shapely.covers(fs.geometry, lines).all()
    # in a convex room, a line-of-sight target is uniform over the whole floor
    sq = FreeSpace(square_room(), 0.0)
    t = sq.draw_targets(np.full((20000, 2), 3.0), np.random.default_rng(4))
    np.testing.assert_allclose(t.mean(axis=0), [10, 10], atol=0.15)
    np.testing.assert_allclose(t.var(axis=0), [400 / 12] * 2, rtol=0.05)


def test_boxed_in_walker_gets_its_own_position_as_target():
    fs = FreeSpace(square_room(), 0.0)
    o = np.array([[3.0, 4.0]])
    np.testing.assert_array_equal(fs.draw_targets(o, np.random.default_rng(0), max_tries=0), o)


def _walk(room, m, steps, seed):
    D = room.crowd.diameter
    spaces = (FreeSpace(room, 0.0), FreeSpace(room, D / 2))
    space_of = np.r_[0, np.ones(m, dtype=int)]
    radius = np.r_[0.0, np.full(m, D / 2)]
    speed = np.r_[room.target.speed, np.full(m, room.crowd.speed)]
    noise = np.r_[room.target.motion_noise, np.full(m, room.crowd.motion_noise)]
    rngs = (np.random.default_rng(seed), np.random.default_rng(seed + 1000))
    return walk(spaces, space_of, radius, speed, noise, steps, rngs)


def test_walkers_never_overlap_and_never_cross_walls(room):
    D = room.crowd.diameter
    m = 25
    pos, events = _walk(room, m, 600, 5)
    # no two cylinders overlap; the object keeps out of every cylinder
    d = np.linalg.norm(pos[:, :, None] - pos[:, None], axis=-1)
    need = np.full((m + 1, m + 1), D)
    need[0, :] = need[:, 0] = D / 2
    iu = np.triu_indices(m + 1, 1)
    assert (d[:, iu[0], iu[1]] >= need[iu] - 1e-9).all()
    # every step of every walker stays in its free space (people: floor eroded by D/2)
    people = room.free_floor.buffer(-D / 2, quad_segs=4)
    seg = np.stack([pos[:-1], pos[1:]], axis=2)  # (T-1, A, 2, 2)
    assert shapely.covers(room.free_floor, shapely.linestrings(seg[:, 0])).all()
    assert shapely.covers(people, shapely.linestrings(seg[:, 1:].reshape(-1, 2, 2))).all()
    assert events["deflections"] > 0  # people did meet and go around each other


def test_step_length_follows_the_rooms_speed():
    room = square_room(size=200, crowd={"count": 1, "speed": 2.0, "motion_noise": 0.1})
    pos, _ = _walk(room, 1, 3000, 6)
    steps = np.linalg.norm(np.diff(pos[:, 1], axis=0), axis=1)
    moving = steps > 0
    # |s u + ν| for ν ~ N(0, σ² I): mean close to sqrt(s² + σ²) for σ << s
    assert steps[moving].mean() == pytest.approx(np.hypot(2.0, 0.1), rel=0.02)


def test_start_positions_uniform_without_overlap():
    room = square_room(crowd={"count": 60, "diameter": 1.0})
    starts = np.vstack([_walk(room, 60, 1, s)[0][0, 1:] for s in range(20)])
    # uniform over the floor eroded by D/2: mean at the centre, variance of U(0.5, 19.5)
    np.testing.assert_allclose(starts.mean(axis=0), [10, 10], atol=0.3)
    np.testing.assert_allclose(starts.var(axis=0), [19**2 / 12] * 2, rtol=0.08)


def test_too_dense_a_crowd_is_refused_in_one_line():
    from occplan.errors import RoomError

    room = square_room(size=5, crowd={"count": 40, "diameter": 1.0})
    with pytest.raises(RoomError, match="cannot place 40 people"):
        _walk(room, 40, 10, 0)


def _unvisited(room, pos, cell):
    """Cells of side `cell` lying wholly inside the people's free space that no walker entered."""
    D = room.crowd.diameter
    free = room.free_floor.buffer(-D / 2, quad_segs=4)
    x0, y0, x1, y1 = free.bounds
    nx, ny = int((x1 - x0) // cell), int((y1 - y0) // cell)
    ii, jj = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    boxes = shapely.box(x0 + ii * cell, y0 + jj * cell, x0 + (ii + 1) * cell, y0 + (jj + 1) * cell)
    inside = shapely.contains(free, boxes)
    p = pos[:, 1:].reshape(-1, 2)
    hi = np.floor((p - (x0, y0)) / cell).astype(int)
    ok = (hi[:, 0] >= 0) & (hi[:, 0] < nx) & (hi[:, 1] >= 0) & (hi[:, 1] < ny)
    hist = np.zeros((nx, ny), dtype=int)
    np.add.at(hist, (hi[ok, 0], hi[ok, 1]), 1)
    return int(np.sum(inside & (hist == 0))), int(inside.sum()), hist[inside]


@pytest.mark.parametrize("name", ["l-shaped", "retail-store"])
def test_crowd_covers_the_whole_free_floor(name):
    room = load_room(ROOMS / f"{name}.toml")
    pos, _ = _walk(room, room.crowd.count, 3000, 7)
    missing, total, _ = _unvisited(room, pos, 1.0)
    assert total > 20
    assert missing == 0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["l-shaped", "retail-store", "airport-lounge"])
def test_long_run_occupancy_has_no_holes(name):
    """A long run visits every 0.5 m cell of the free floor. (Occupancy is not flat: random waypoints
    thin out towards walls and corners, density ~ x (1 - x) across a room, which is why the test
    asks for no unvisited cell rather than for an even histogram.)"""
    room = load_room(ROOMS / f"{name}.toml")
    pos, _ = _walk(room, room.crowd.count, 40000, 8)
    missing, total, hist = _unvisited(room, pos, 0.5)
    assert total > 200
    assert missing == 0


def test_free_space_sample_is_the_per_point_rejection_stream(room):
    """FreeSpace.sample (one compiled call) draws exactly what one `_uniform_point` call per point
    draws, and leaves the Generator at the same place: re-seeding and the tracker's start depend on
    the stream, not only on the distribution."""
    from occplan.model import motion

    space = FreeSpace(room)
    g1, g2 = np.random.default_rng(7), np.random.default_rng(7)
    got = space.sample(500, g1)
    want = np.array(
        [motion._uniform_point(space.kernel_space, g2, 1_000_000)[:2] for _ in range(500)]
    )
    assert np.array_equal(got, want)
    assert g1.random() == g2.random()
    assert space.contains(got).all()
