"""Placement: Fisher information (eqs. 1-2), convex selection with its certified bound, the error map."""

from __future__ import annotations

import itertools
from functools import cache

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from occplan.model.camera import Cameras, measurement_std, project
from occplan.model.room import load_room, room_from_dict
from occplan.model.visibility import VisibilityMap
from occplan.planning import placement as pl

ROOMS = ("rooms/paper-sim.toml", "rooms/paper-sim-open.toml")


@cache
def model(path: str, m: int = 40, n_grid: int = 120) -> pl.InformationModel:
    return pl.information_model(load_room(path), m, n_grid=n_grid)


def l_room() -> dict:
    """An L-shaped room with a pillar and ten mounts of two camera models: not symmetric."""
    mounts = [
        ([0, 0], [30, 30]),
        ([60, 0], [30, 20]),
        ([60, 20], [20, 30]),
        ([30, 40], [30, 10]),
        ([30, 60], [10, 30]),
        ([0, 60], [20, 20]),
        ([0, 30], [40, 10]),
        ([45, 0], [10, 30]),
        ([15, 60], [20, 5]),
        ([60, 10], [0, 10]),
    ]
    return {
        "format": "occplan-room/1",
        "name": "L",
        "floor": {"outline": [[0, 0], [60, 0], [60, 20], [30, 20], [30, 60], [0, 60]]},
        "static_occluders": [{"name": "pillar", "center": [15, 15], "radius": 3}],
        "camera_model": {"fov_deg": 70},
        "mounts": [
            {"id": f"m{i}", "position": p, "aim_at": a, **({"fov_deg": 100} if i % 3 == 0 else {})}
            for i, (p, a) in enumerate(mounts)
        ],
        "crowd": {"count": 15, "diameter": 2.0},
    }


def test_fisher_information_is_gradient_outer_product_over_eq2_variance():
    room = load_room(ROOMS[1])
    cams = Cameras.from_mounts(room.mounts)
    rng = np.random.default_rng(1)
    pts = rng.uniform(5, 95, size=(30, 2))
    info = pl.fisher_information(cams, pts)
    eps = 1e-5
    gx = (project(cams, pts + [eps, 0]) - project(cams, pts - [eps, 0])) / (2 * eps)
    gy = (project(cams, pts + [0, eps]) - project(cams, pts - [0, eps])) / (2 * eps)
    grad = np.stack([gx, gy], axis=-1)
    expected = (
        grad[..., :, None] * grad[..., None, :] / measurement_std(cams, pts)[..., None, None] ** 2
    )
    ok = np.isfinite(expected).all(axis=(-1, -2))
    assert ok.sum() > 100
    np.testing.assert_allclose(info[ok], expected[ok], rtol=1e-5, atol=1e-12)
    # rank one, and no information about depth along the line of sight
    assert np.allclose(np.linalg.det(info), 0, atol=1e-9)
    los = pts[:, None, :] - cams.positions[None]
    along = np.einsum("gni,gnij,gnj->gn", los, info, los)
    assert np.allclose(along[ok], 0, atol=1e-6 * np.abs(info).max())


def test_fisher_information_is_zero_behind_a_camera():
    room = load_room(ROOMS[1])
    cams = Cameras.from_mounts(room.mounts[:1])  # c1 at the origin looking at the centre
    assert np.all(pl.fisher_information(cams, np.array([[-5.0, -5.0]])) == 0)


def test_clear_view_probability_walls_crowd_and_detection():
    room = load_room(ROOMS[0])  # partition from (40, 55) to (60, 60)
    cams = Cameras.from_mounts([room.mount("c2")])  # at (50, 0) looking up
    pts = np.array([[50.0, 40.0], [50.0, 80.0]])  # in front of and behind the partition
    empty = pl.clear_view_probability(room, cams, pts, 0)
    assert empty[0, 0] == 1.0 and empty[1, 0] == 0.0
    crowded = pl.clear_view_probability(room, cams, pts, 40)
    rho = 40 / room.free_floor.area
    assert crowded[0, 0] == pytest.approx(np.exp(-rho * room.crowd.diameter * 40.0))
    assert crowded[0, 0] > pl.clear_view_probability(room, cams, pts, 80)[0, 0]
    half = room_from_dict({**room.to_dict(), "camera_model": {"p_detect": 0.5}})
    assert pl.clear_view_probability(half, Cameras.from_mounts([half.mount("c2")]), pts, 0)[
        0, 0
    ] == pytest.approx(0.5)


def test_floor_grid_covers_only_free_floor():
    room = room_from_dict(l_room())
    pts = pl.floor_grid(room, 150)
    assert 100 <= len(pts) <= 200
    import shapely

    assert shapely.contains_xy(room.free_floor, pts[:, 0], pts[:, 1]).all()
    # the grid reaches both arms of the L
    assert (pts[:, 0] > 40).any() and (pts[:, 1] > 40).any()


@pytest.mark.parametrize("path", ROOMS)
def test_selection_is_certified_and_at_least_as_good_as_every_named_set(path):
    m = model(path)
    room = m.room
    for n in (2, 3, 4, 6):
        sel = pl.select_cameras(m, n)
        assert len(sel.mount_ids) == n == len(set(sel.mount_ids))
        assert sel.rounded_value <= sel.value + 1e-12  # swaps never make it worse
        assert sel.value <= sel.bound + 1e-9  # the bound is never below the chosen set's value
        assert sel.gap >= -1e-9
        best = max(m.objective(c) for c in itertools.combinations(range(len(m.mounts)), n))
        assert best <= sel.bound + 1e-9  # it bounds every N-camera set (brute force)
        assert sel.value == pytest.approx(best, abs=1e-9)  # and here the optimum is found
        for ids in room.camera_sets.values():
            if len(ids) == n:
                assert sel.value >= m.objective(m.index(ids)) - 1e-12


def test_selection_on_an_asymmetric_room_against_brute_force():
    m = pl.information_model(room_from_dict(l_room()), n_grid=120)
    for n in (2, 4, 7):
        sel = pl.select_cameras(m, n)
        values = [m.objective(c) for c in itertools.combinations(range(len(m.mounts)), n)]
        assert sel.rounded_value <= sel.value <= sel.bound + 1e-9
        assert max(values) <= sel.bound + 1e-9
        # swaps reach at least the 90th percentile of all N-camera sets
        assert sel.value >= np.quantile(values, 0.9)


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 7), st.integers(0, 10_000))
def test_swaps_never_worsen_and_bound_holds_for_any_feasible_point(n, seed):
    m = model(ROOMS[0])
    k = len(m.mounts)
    rng = np.random.default_rng(seed)
    start = rng.choice(k, size=n, replace=False)
    improved, swaps = pl.improve_by_swaps(m, start)
    assert len(set(improved.tolist())) == n
    assert m.objective(improved) >= m.objective(start) - 1e-12
    assert swaps >= 0
    # Frank-Wolfe bound from an arbitrary feasible fractional z is above every integer set
    z = pl._project(rng.uniform(0, 1, size=k), n)
    assert z.sum() == pytest.approx(n) and (z >= 0).all() and (z <= 1).all()
    bound = pl.relaxation_bound(m, z, n)
    best = max(m.objective(c) for c in itertools.combinations(range(k), n))
    assert best <= bound + 1e-9


def test_gradient_matches_finite_differences():
    m = model(ROOMS[1])
    z = np.full(len(m.mounts), 0.5)
    eps = 1e-6
    fd = [
        (m.relaxed_objective(z + eps * e) - m.relaxed_objective(z - eps * e)) / (2 * eps)
        for e in np.eye(len(z))
    ]
    np.testing.assert_allclose(m.gradient(z), fd, rtol=1e-5)


def test_error_map_unseen_points_predict_rmse_max_and_cameras_only_help():
    m = model(ROOMS[0])
    none_seen = m.error_map([])
    np.testing.assert_allclose(none_seen, m.rmse_max)
    one = m.error_map([0])
    four = m.error_map(m.index(["c1", "c3", "c5", "c7"]))
    allc = m.error_map(range(len(m.mounts)))
    assert (one <= none_seen + 1e-9).all() and (four <= one + 1e-9).all()
    assert (allc <= four + 1e-9).all()
    assert m.predicted_rmse(range(8)) < m.predicted_rmse([0, 2, 4, 6]) < m.predicted_rmse([0])


def test_error_map_rises_with_the_crowd():
    room = load_room(ROOMS[1])
    ids = ["c1", "c3", "c5", "c7"]
    light = pl.information_model(room, 5, n_grid=100)
    heavy = pl.information_model(room, 80, n_grid=100)
    assert pl.predict(heavy, ids).rmse > pl.predict(light, ids).rmse


def test_predict_names_unknown_mounts():
    from occplan.errors import InputError

    with pytest.raises(InputError, match="nope"):
        pl.predict(model(ROOMS[0]), ["c1", "nope"])


def log_det_relaxation(m: pl.InformationModel, n: int) -> tuple[np.ndarray, float]:
    """Oracle: the relaxation written with one cvxpy.log_det per grid point (slow to compile)."""
    import cvxpy as cp

    scale = 1.0 / m.prior[0, 0]
    w, p0 = m.weighted * scale, m.prior * scale
    z = cp.Variable(len(m.mounts))
    terms = [
        cp.log_det(p0 + sum(z[i] * w[g, i] for i in range(len(m.mounts))))
        for g in range(len(m.points))
    ]
    prob = cp.Problem(cp.Maximize(cp.sum(terms) / len(terms)), [cp.sum(z) == n, z >= 0, z <= 1])
    prob.solve(solver="CLARABEL")
    return np.asarray(z.value), float(prob.value) - 2 * np.log(scale)


def test_cone_form_solves_the_same_relaxation_as_log_det():
    m = pl.information_model(load_room(ROOMS[0]), 40, n_grid=40)
    for n in (2, 5):
        z_ref, value_ref = log_det_relaxation(m, n)
        z, _, _ = pl.relaxed_selection(m, n)
        assert m.relaxed_objective(z) == pytest.approx(value_ref, abs=1e-5)
        assert m.relaxed_objective(z) >= m.relaxed_objective(pl._project(z_ref, n)) - 1e-5
        np.testing.assert_allclose(z, z_ref, atol=2e-3)


def hall(count: int = 30) -> dict:
    """A 20 m square with two mounts at the same spot on the west wall, 2.5-D (issue 13): one high
    and tilted down, one at the people's height looking level."""
    return {
        "format": "occplan-room/1",
        "name": "hall",
        "floor": {"outline": [[0, 0], [20, 0], [20, 20], [0, 20]]},
        "camera_model": {"fov_deg": 90, "max_range": 40},
        "mounts": [
            {"id": "high", "position": [0, 10], "aim_at": [20, 10], "height": 4.5, "tilt_deg": 20},
            {"id": "low", "position": [0, 10], "aim_at": [20, 10], "height": 1.75},
        ],
        "crowd": {"count": count, "diameter": 0.5, "height": 1.75},
    }


def test_a_high_camera_predicts_a_lower_error_behind_the_crowd():
    room = room_from_dict(hall())
    m = pl.information_model(room, n_grid=200)
    both = (m.visible > 0).all(axis=1)  # outside the high camera's blind zone
    assert both.sum() > 100
    high, low = (pl.predict(m, [i]).error[both] for i in ("high", "low"))
    assert np.all(high < low)  # the same plan-view J, a better chance of seeing over the people
    # the chance itself: the crowd blocks only the part of the sight line below their heads
    dist = np.hypot(*(m.points[both] - [0, 10]).T)
    rho_d = room.crowd.count / room.free_floor.area * room.crowd.diameter
    t0 = (4.5 - 1.75) / (4.5 - room.visible_height)
    np.testing.assert_allclose(m.visible[both, 0], np.exp(-rho_d * (1 - t0) * dist), rtol=1e-12)
    np.testing.assert_allclose(m.visible[both, 1], np.exp(-rho_d * dist), rtol=1e-12)
    # without people the two mounts are alike where both see
    empty = pl.information_model(room, 0, n_grid=200)
    np.testing.assert_array_equal(empty.visible[both, 0], empty.visible[both, 1])


def test_the_blind_zone_below_a_camera_gets_no_information_from_it():
    room = room_from_dict(hall())
    m = pl.information_model(room, n_grid=400)
    # 4.5 m up, tilted 20 deg, half vertical FOV atan(9/16): blind within (4.5 - 7/6) / tan(49.4 deg)
    near = (4.5 - room.visible_height) / np.tan(np.radians(20) + np.arctan(9 / 16))
    dist = np.hypot(*(m.points - [0, 10]).T)
    blind = dist < near - 1e-9
    assert blind.sum() >= 3
    assert np.all(m.visible[blind, 0] == 0) and np.all(m.weighted[blind, 0] == 0)
    assert np.all(pl.predict(m, ["high"]).error[blind] == pytest.approx(m.rmse_max))
    in_fov = blind & (np.abs(m.points[:, 1] - 10) < m.points[:, 0])  # inside the 90 deg FOV
    assert in_fov.sum() >= 2 and np.all(m.visible[in_fov, 1] > 0)  # the level camera sees them


def test_clear_view_probability_in_a_2d_room_is_the_papers_formula_bit_for_bit():
    for path in ROOMS:
        room = load_room(path)
        cams = Cameras.from_mounts(room.mounts)
        pts = pl.floor_grid(room, 150)
        dist = np.linalg.norm(pts[:, None, :] - cams.positions[None, :, :], axis=-1)
        sees = VisibilityMap(room, cams).sees(pts)
        density = 40 / room.free_floor.area
        paper = sees * cams.p_detect * np.exp(-density * room.crowd.diameter * dist)
        assert np.array_equal(pl.clear_view_probability(room, cams, pts, 40), paper)
