"""The simulated world (occplan.model.world): determinism, common random numbers, eq. 1-2 measurement
statistics, NaN causes in constructed scenes, trace files, and the `simulate` command."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from occplan.errors import InputError
from occplan.model.camera import Cameras, measurement_std, project
from occplan.model.room import load_room, room_from_dict
from occplan.model.world import NaNCause, WorldTrace, measure, simulate_motion, simulate_world

ROOMS = Path(__file__).resolve().parents[1] / "rooms"


@pytest.fixture(scope="module")
def paper():
    return load_room(ROOMS / "paper-sim.toml")


def scene(p_detect=1.0, max_range=0.0):
    """A 20 x 10 room with a wall stub at x = 10 (from y = 0 to 4) and three cameras on the west,
    south and east walls; camera 'east' looks east, away from the room."""
    return room_from_dict(
        {
            "format": "occplan-room/1",
            "name": "scene",
            "floor": {"outline": [[0, 0], [20, 0], [20, 10], [0, 10]]},
            "static_occluders": [{"polygon": [[9.5, 0], [10.5, 0], [10.5, 4], [9.5, 4]]}],
            "camera_model": {"p_detect": p_detect, "max_range": max_range},
            "mounts": [
                {"id": "west", "position": [0, 2], "heading_deg": 0},
                {"id": "south", "position": [15, 0], "heading_deg": 90},
                {"id": "east", "position": [20, 5], "heading_deg": 0},
            ],
            "crowd": {"count": 1, "diameter": 1.0},
        }
    )


def causes_for(room, obj, people):
    cams = Cameras.from_mounts(room.mounts)
    obj = np.asarray(obj, dtype=float).reshape(-1, 2)
    occ = np.asarray(people, dtype=float).reshape(len(obj), -1, 2)
    z, c = measure(room, cams, obj, occ, room.crowd.diameter, seed=0)
    return z, c


def test_nan_causes_in_a_constructed_scene():
    room = scene()
    W, S, E = 0, 1, 2
    far = [[1.0, 9.5]]  # a person out of every line of sight used below
    # object at (5, 2): west sees it; outside south's 90° wedge; east looks away -> FOV
    _, c = causes_for(room, [5, 2], far)
    assert list(c[0]) == [NaNCause.SEEN, NaNCause.FOV, NaNCause.FOV]
    # object at (15, 2): west's ray along y = 2 crosses the wall stub -> STATIC
    _, c = causes_for(room, [15, 2], far)
    assert c[0, W] == NaNCause.STATIC and c[0, S] == NaNCause.SEEN
    # a person centred on south's line of sight, between camera and object -> PEOPLE
    _, c = causes_for(room, [15, 6], [[15.3, 3.0]])
    assert c[0, S] == NaNCause.PEOPLE
    # the same person just beyond D/2 of the line -> seen; beyond the object -> seen
    _, c = causes_for(room, [15, 6], [[15.51, 3.0]])
    assert c[0, S] == NaNCause.SEEN
    _, c = causes_for(room, [15, 6], [[15.0, 7.0]])
    assert c[0, S] == NaNCause.SEEN
    # precedence: walls before people (a person on west's ray behind the wall changes nothing)
    _, c = causes_for(room, [15, 2], [[12, 2]])
    assert c[0, W] == NaNCause.STATIC
    # FOV before walls: east looks away from an object that is also behind the wall from it
    _, c = causes_for(room, [5, 2], far)
    assert c[0, E] == NaNCause.FOV


def test_max_range_is_an_fov_cause():
    room = scene(max_range=8.0)
    _, c = causes_for(room, [[5, 2], [9, 2]], [[[1, 9.5]], [[1, 9.5]]])
    assert c[0, 0] == NaNCause.SEEN and c[1, 0] == NaNCause.FOV


def test_missed_detections_follow_p_detect():
    room = scene(p_detect=0.7)
    T = 4000
    obj = np.tile([5.0, 2.0], (T, 1))
    z, c = causes_for(room, obj, np.tile([1.0, 9.5], (T, 1, 1)))
    share = np.mean(c[:, 0] == NaNCause.MISSED)
    assert share == pytest.approx(0.3, abs=4 * math.sqrt(0.21 / T))
    assert np.isnan(z[c != NaNCause.SEEN]).all() and np.isfinite(z[c == NaNCause.SEEN]).all()


def test_measurement_noise_matches_eq2(paper):
    """(z - f h/d) / σ_v(x) is standard normal: eq. 1 with the noise of eq. 2 (no people, 8 cameras)."""
    tr = simulate_world(paper, None, 0, 3000, seed=11)
    cams = Cameras.from_mounts(paper.mounts)
    x = tr.object_positions
    resid = (tr.measurements - project(cams, x)) / measurement_std(cams, x)
    r = resid[tr.seen]
    assert len(r) > 10000
    assert abs(r.mean()) < 4 / math.sqrt(len(r))
    assert r.std() == pytest.approx(1.0, abs=4 / math.sqrt(2 * len(r)))
    assert stats.kstest(r, "norm").pvalue > 1e-3
    # per camera too: σ_v varies by a factor of several across the room, the z-scores do not
    for i in range(len(cams)):
        ri = resid[tr.seen[:, i], i]
        assert ri.std() == pytest.approx(1.0, abs=5 / math.sqrt(2 * len(ri)))
    sig = measurement_std(cams, x)[tr.seen]
    assert sig.max() > 2 * sig.min()


def test_same_seed_same_trace_and_other_seed_differs(paper):
    a = simulate_world(paper, "n4", 20, 300, seed=3)
    b = simulate_world(paper, "n4", 20, 300, seed=3)
    c = simulate_world(paper, "n4", 20, 300, seed=4)
    for f in ("object_positions", "occluder_positions", "measurements", "causes"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert not np.array_equal(a.object_positions, c.object_positions)


def test_common_random_numbers_across_camera_sets(paper):
    a = simulate_world(paper, "n4", 20, 300, seed=5)
    b = simulate_world(paper, "n8", 20, 300, seed=5)
    np.testing.assert_array_equal(a.object_positions, b.object_positions)
    np.testing.assert_array_equal(a.occluder_positions, b.occluder_positions)
    # a camera in both sets has the same noise and the same outcomes
    i, j = a.camera_ids.index("c3"), b.camera_ids.index("c3")
    np.testing.assert_array_equal(a.measurements[:, i], b.measurements[:, j])
    np.testing.assert_array_equal(a.causes[:, i], b.causes[:, j])


def test_people_hide_the_object_more_as_the_crowd_grows(paper):
    few = simulate_world(paper, "n8", 5, 1500, seed=6).visibility_stats()
    many = simulate_world(paper, "n8", 60, 1500, seed=6).visibility_stats()
    assert np.mean([s["people"] for s in many.values()]) > 3 * np.mean(
        [s["people"] for s in few.values()]
    )
    for s in many.values():
        assert sum(s.values()) == pytest.approx(1.0)


def test_trace_roundtrip_npz(tmp_path, paper):
    tr = simulate_world(paper, "n4", 10, 200, seed=7)
    p = tmp_path / "t.npz"
    tr.save_npz(p)
    back = WorldTrace.load_npz(p)
    np.testing.assert_array_equal(back.measurements, tr.measurements)
    np.testing.assert_array_equal(back.occluder_positions, tr.occluder_positions)
    assert back.causes.dtype == np.int8 and back.camera_ids == tr.camera_ids
    assert (back.seed, back.steps, back.diameter, back.room_hash) == (7, 200, 3.33, tr.room_hash)
    np.testing.assert_array_equal(back.seen, tr.seen)
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(InputError, match="bad.npz"):
        WorldTrace.load_npz(bad)
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    with pytest.raises(InputError, match="not an occplan trace"):
        WorldTrace.load_npz(other)


def test_motion_uses_the_rooms_speeds(paper):
    fast = paper.with_crowd(speed=2.0)
    m1 = simulate_motion(paper, 10, 400, 1)
    m2 = simulate_motion(fast, 10, 400, 1)
    s1 = np.linalg.norm(np.diff(m1.occluder_positions, axis=0), axis=-1).mean()
    s2 = np.linalg.norm(np.diff(m2.occluder_positions, axis=0), axis=-1).mean()
    assert s2 > 1.6 * s1


def test_simulate_command(tmp_path):
    from occplan.cli import main

    out = tmp_path / "trace.npz"
    with pytest.raises(SystemExit) as exc:
        main(["simulate", str(ROOMS / "paper-sim.toml"), "--cameras", "n4", "--steps", "300",
              "--occluders", "10", "--steps", "0"])  # fmt: skip
    assert exc.value.code == 2
    main(["simulate", str(ROOMS / "paper-sim.toml"), "-c", "n4", "-t", "300", "-m", "10",
          "-o", str(out), "--seed", "2"])  # fmt: skip
    tr = WorldTrace.load_npz(out)
    assert tr.steps == 300 and tr.camera_ids == ("c1", "c3", "c5", "c7") and tr.n_occluders == 10


def test_simulate_command_json_and_plot(tmp_path, capsys):
    from occplan.cli import main

    png = tmp_path / "p.png"
    main(["simulate", str(ROOMS / "paper-sim.toml"), "-c", "n2", "-t", "200", "-m", "5",
          "--json", "--plot", str(png)])  # fmt: skip
    doc = json.loads(capsys.readouterr().out)
    assert set(doc["visibility"]) == {"c1", "c3"}
    assert sum(doc["visibility"]["c1"].values()) == pytest.approx(1.0)
    assert png.stat().st_size > 10000


def test_a_shared_scene_changes_no_trace_and_must_fit(paper):
    """A run's world reuses the scene's visibility map and free floor (built once, kept by the
    scene): the trace is bit-identical to one that derives them itself; a scene of another room or
    camera set is refused, and bad sizes name the API parameter."""
    from occplan.errors import ParameterError
    from occplan.model.scene import Scene

    shared = Scene(paper, "n4")
    a = simulate_world(paper, "n4", 8, 60, seed=11, scene=shared)
    b = simulate_world(paper, "n4", 8, 60, seed=11)
    np.testing.assert_array_equal(a.occluder_positions, b.occluder_positions)
    np.testing.assert_array_equal(a.measurements, b.measurements)
    assert shared.free_space(paper.crowd.diameter / 2.0) is shared.free_space(
        paper.crowd.diameter / 2.0
    )
    with pytest.raises(ParameterError, match="^scene: "):
        simulate_world(paper, "n2", 8, 60, seed=11, scene=shared)
    with pytest.raises(ParameterError, match="^scene: "):
        simulate_motion(scene(), 1, 10, 0, scene=shared)
    with pytest.raises(ParameterError, match="^n_occluders: must not be negative"):
        simulate_motion(paper, -1, 10, 0)
