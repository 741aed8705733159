"""Cluster head: scan lines -> visual hull -> priors (paper 4.4), phantoms, q_s^m(x) for uniform priors."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from occplan.errors import ParameterError
from occplan.model.camera import Cameras
from occplan.model.room import load_room
from occplan.model.scene import Scene
from occplan.model.world import resolve_cameras, simulate_world
from occplan.prior_spec import PriorMode, PriorSpec
from occplan.priors.hull_polygons import (
    occlusion_probability_cells,
    occlusion_probability_uniform,
    polygon_moments,
    visual_hull_polygons,
)
from occplan.priors.hull_priors import visual_hull_mode, visual_hull_priors
from occplan.priors.produce import make_priors
from occplan.priors.scanline import render_scan_lines, scan_geometry, simulate_scan_lines
from occplan.priors.visual_hull import HullSettings, hull_grid, hull_occupancy, hull_parts

D = 3.33
EXACT = HullSettings(margin_sigmas=0.0, support="none")


@pytest.fixture(scope="module")
def room():
    return load_room("rooms/paper-sim.toml")


@pytest.fixture(scope="module")
def open_room():
    return load_room("rooms/paper-sim-open.toml")


def _scene(room, camset, people, obj=None, settings=EXACT):
    if isinstance(camset, list):
        camset = Cameras.from_mounts([room.mount(c) for c in camset])
    cams = resolve_cameras(room, camset)
    geom = scan_geometry(room, cams)
    grid = hull_grid(room, cams, D, settings, geometry=geom)
    ppl, ob = render_scan_lines(geom, np.asarray(people, float), D, obj)
    return cams, geom, grid, ppl, ob


def _disc(p):
    return shapely.Point(p).buffer(D / 2, quad_segs=32)


# --- the hull ----------------------------------------------------------------------------------


def test_grid_hull_matches_the_exact_polygon_hull(room):
    rng = np.random.default_rng(0)
    people = rng.uniform(10, 90, (7, 2))
    _, geom, grid, ppl, _ = _scene(room, "n4", people)
    occ = hull_occupancy(grid, ppl).ravel()[grid.cells]
    exact = shapely.union_all(visual_hull_polygons(room, geom, ppl))
    inside = shapely.contains_xy(exact, grid.centres[:, 0], grid.centres[:, 1])
    iou = (occ & inside).sum() / (occ | inside).sum()
    assert iou > 0.95
    assert inside.sum() > 100  # not a trivially empty scene


def test_the_hull_contains_every_person_and_bounds_occupancy(room):
    """VH ⊇ occupancy (paper 4.4): noise-free, every disc lies in the exact hull, up to the half
    column at each tangent (a column is foreground when its centre ray meets the person)."""
    rng = np.random.default_rng(1)
    people = rng.uniform(10, 90, (10, 2))
    _, geom, _, ppl, _ = _scene(room, "n8", people)
    hull = shapely.union_all(visual_hull_polygons(room, geom, ppl))
    for p in people:
        disc = shapely.intersection(_disc(p), room.free_floor)
        assert shapely.area(shapely.difference(disc, hull)) < 0.05 * disc.area


def test_one_person_seen_by_four_cameras_is_one_small_part_at_the_right_place(open_room):
    p = np.array([[37.0, 58.0]])
    _, _, grid, ppl, _ = _scene(open_room, "n4", p)
    parts = hull_parts(grid, ppl, D)
    assert len(parts) == 1 and parts.kept.all()
    footprint = np.pi * D**2 / 4
    assert footprint * 0.9 < parts.area[0] < footprint * 1.6
    np.testing.assert_allclose(parts.centroid[0], p[0], atol=0.25)


def test_the_objects_own_blob_leaves_no_prior(open_room):
    obj = np.array([61.0, 44.0])
    for mode in ("depth", "unknown", "carve"):
        s = HullSettings(margin_sigmas=1.0, support="none", object_blob=mode)
        _, _, grid, ppl, ob = _scene(open_room, "n8", np.zeros((0, 2)), obj, s)
        assert ob.any() and not ppl.any()
        parts = hull_parts(grid, ppl, D, ob)
        assert not parts.kept.any()
    # without the rule (the object's columns counted as people) the object makes a prior
    parts = hull_parts(grid, ppl | ob, D)
    assert parts.kept.sum() == 1


def test_subtracting_the_objects_hull_keeps_a_person_hidden_behind_it(open_room):
    cams = Cameras.from_mounts([open_room.mount(c) for c in ("c1", "c3", "c5", "c7")])
    person = np.array([[70.0, 70.0]])
    obj = np.array([60.0, 60.0])  # on the diagonal c1 -> person: hides him from c1
    geom = scan_geometry(open_room, cams)
    ppl, ob = render_scan_lines(geom, person, D, obj)
    assert not ppl[0].any()  # c1 sees only the object
    for mode, expect in (("depth", True), ("unknown", True), ("carve", False)):
        s = HullSettings(margin_sigmas=0.0, support="none", object_blob=mode)
        grid = hull_grid(open_room, cams, D, s, geometry=geom)
        parts = hull_parts(grid, ppl, D, ob)
        cell = grid.cell_of(person)[0]
        held = parts.kept_mask().ravel()[cell]
        assert held == expect


def test_depth_mode_clears_the_line_of_sight_but_not_what_lies_behind_the_object(open_room):
    person = np.array([[72.0, 72.0]])  # behind the object from c1 (0, 0)
    obj = np.array([50.0, 50.0])
    s = HullSettings(margin_sigmas=0.0, support="none", object_blob="depth")
    _, _, grid, ppl, ob = _scene(open_room, "n4", person, obj, s)
    occ = hull_occupancy(grid, ppl, ob).ravel()
    on_sight = np.array([[30.0, 30.0], [40.0, 40.0], [50.0, 50.0]])
    assert not occ[grid.cell_of(on_sight)].any()
    assert occ[grid.cell_of(person)].all()
    parts = hull_parts(grid, ppl, D, ob)
    assert parts.kept.sum() == 1
    assert np.linalg.norm(parts.centroid[parts.kept][0] - person[0]) < 1.0


def test_the_crowd_is_shared_over_the_parts_by_area(open_room):
    cams = resolve_cameras(open_room, "n4")
    trace = simulate_world(open_room, cams, 40, 20, seed=8)
    geom = scan_geometry(open_room, cams)
    lines = simulate_scan_lines(
        geom, trace.object_positions, trace.occluder_positions, D, trace.seed
    )
    grid = hull_grid(open_room, cams, D, HullSettings(), geom)
    one = visual_hull_priors(grid, lines, D)
    shared = visual_hull_priors(grid, lines, D, crowd=40)
    kept = one.valid.sum(axis=1) - 1  # less the catch-all prior
    g = shared.valid.sum(axis=1) - 1
    assert (g >= kept).all()
    assert (np.abs(g - 40) <= kept).all()  # rounding and at least one per part
    assert (g > kept).any()  # merged parts stand for several people


def test_two_people_and_two_cameras_make_two_phantoms_and_certainty_sees_through_them(open_room):
    """The classic ambiguity: two cameras, two people -> four parts, none certain; a third camera
    removes the phantoms from the hull itself."""
    cams2 = Cameras.from_mounts([open_room.mount("c1"), open_room.mount("c3")])  # orthogonal
    people = np.array([[30.0, 50.0], [70.0, 50.0]])  # phantoms near (50, 83) and (50, 36)
    geom = scan_geometry(open_room, cams2)
    ppl, _ = render_scan_lines(geom, people, D)
    grid = hull_grid(open_room, cams2, D, HullSettings(margin_sigmas=0, support="certain"), geom)
    parts = hull_parts(grid, ppl, D)
    assert parts.big.sum() == 4
    assert not parts.certain.any() and not parts.kept.any()
    # a third camera removes the phantoms from the hull, and each real part is then certain
    _, _, grid3, ppl_all, _ = _scene(
        open_room,
        ["c1", "c3", "c2"],
        people,
        settings=HullSettings(margin_sigmas=0, support="certain"),
    )
    parts3 = hull_parts(grid3, ppl_all, D)
    assert parts3.big.sum() == 2 and parts3.kept.sum() == 2


def test_phantom_and_miss_counts_agree_with_an_independent_count(open_room):
    cams = resolve_cameras(open_room, "n4")
    trace = simulate_world(open_room, cams, 25, 30, seed=5)
    geom = scan_geometry(open_room, cams)
    lines = simulate_scan_lines(
        geom, trace.object_positions, trace.occluder_positions, D, trace.seed
    )
    grid = hull_grid(open_room, cams, trace.diameter, HullSettings(support="none"), geom)
    hp = visual_hull_priors(
        grid,
        lines,
        trace.diameter,
        occluder_positions=trace.occluder_positions,
        object_positions=trace.object_positions,
    )
    phantoms = missed = 0
    for t in range(30):
        parts = hull_parts(grid, lines.people(t), trace.diameter, lines.object(t))
        kept_cells = parts.kept_mask().ravel()
        labels = parts.labels.ravel()
        holders = set()
        for p in trace.occluder_positions[t]:
            c = grid.cell_of(p[None])[0]
            if kept_cells[c]:
                holders.add(labels[c])
            else:
                missed += 1
        phantoms += sum(1 for k in np.flatnonzero(parts.kept) if k + 1 not in holders)
    assert hp.stats.phantoms == phantoms and hp.stats.missed == missed
    assert hp.stats.priors + 30 * grid.settings.catch_all == hp.valid.sum()


def test_noise_margins_keep_people_inside_the_hull(open_room):
    cams = resolve_cameras(open_room, "n8")
    trace = simulate_world(open_room, cams, 20, 60, seed=2)
    geom = scan_geometry(open_room, cams)
    lines = simulate_scan_lines(
        geom, trace.object_positions, trace.occluder_positions, D, trace.seed
    )
    share = {}
    for k in (0.0, 2.0):
        s = HullSettings(margin_sigmas=k, support="none", min_area_fraction=0.0)
        grid = hull_grid(open_room, cams, D, s, geom)
        inside = []
        for t in range(60):
            occ = hull_occupancy(grid, lines.people(t), lines.object(t)).ravel()
            inside.append(occ[grid.cell_of(trace.occluder_positions[t])])
        share[k] = np.mean(inside)
    assert share[2.0] > 0.97
    assert share[0.0] < 0.8  # the noise of eq. 2 alone loses people from a tight hull


# --- priors ------------------------------------------------------------------------------------


def test_visual_hull_prior_mode_through_make_priors(room):
    trace = simulate_world(room, "n4", 15, 40, seed=9)
    a = make_priors(trace, "visual-hull", room, np.random.default_rng(0))
    b = make_priors(trace, "visual-hull", room, np.random.default_rng(99))
    assert a.spec == PriorSpec(PriorMode.VISUAL_HULL)
    T, K = a.valid.shape
    assert T == 40 and a.means.shape == (T, K, 2) and a.covs.shape == (T, K, 2, 2)
    np.testing.assert_array_equal(a.means, b.means)  # scan-line noise has its own stream
    m, c = a.at(10)
    assert len(m) == a.valid[10].sum() > 0
    assert (np.linalg.eigvalsh(c) > 0).all()
    assert room.free_floor.contains(shapely.points(m)).mean() > 0.9
    assert 0 < a.rmse_occ < a.rmse_max
    # one diffuse catch-all prior per step, for people the hull missed: p(η_i = 0 | x) > 0 anywhere
    wide = np.linalg.eigvalsh(c).min(axis=1) > 100.0
    assert wide.sum() == 1 and np.linalg.norm(m[wide][0] - room.free_centroid) < 1.0
    assert {"phantoms_per_step", "missed_share", "ms_per_step"} <= set(a.stats)


def test_a_hull_grid_built_by_the_caller_is_reused_and_checked(room):
    """No hidden cache: a caller running many worlds in one room passes its own grid; the priors
    are those of a grid built per call, and a grid or scene of other cameras is refused."""
    trace = simulate_world(room, "n4", 10, 20, seed=3)
    scene = Scene(room, "n4")
    grid = hull_grid(room, scene.cameras, trace.diameter, HullSettings())
    a = visual_hull_mode(trace, scene, grid=grid)
    b = make_priors(trace, "visual-hull", room, np.random.default_rng(0), scene=scene)
    np.testing.assert_array_equal(a.means, b.means)
    np.testing.assert_array_equal(a.valid, b.valid)
    other = hull_grid(room, resolve_cameras(room, "n2"), trace.diameter, HullSettings())
    with pytest.raises(ParameterError, match="^grid: "):
        visual_hull_mode(trace, scene, grid=other)
    with pytest.raises(ParameterError, match="^scene: "):
        visual_hull_mode(trace, Scene(room, "n2"))
    with pytest.raises(ParameterError, match="^support: "):
        HullSettings(support="sometimes")


# --- polygon moments and the uniform prior's q_s^m(x) ------------------------------------------


def test_polygon_moments_match_closed_forms_and_sampling():
    rect = shapely.box(2, 1, 8, 3)  # 6 x 2: variances 36/12 and 4/12
    ring = shapely.Polygon(
        [(0, 0), (10, 0), (10, 4), (4, 4), (4, 10), (0, 10)], [[(1, 1), (2, 1), (2, 2), (1, 2)]]
    )
    area, cen, cov = polygon_moments(np.array([rect, ring]))
    np.testing.assert_allclose(area, [12.0, ring.area])
    np.testing.assert_allclose(cen[0], [5, 2])
    np.testing.assert_allclose(cov[0], [[3.0, 0.0], [0.0, 1.0 / 3.0]], atol=1e-12)
    np.testing.assert_allclose(cen[1], [ring.centroid.x, ring.centroid.y])
    rng = np.random.default_rng(3)
    pts = rng.uniform(0, 10, (400_000, 2))
    pts = pts[shapely.contains_xy(ring, pts[:, 0], pts[:, 1])]
    np.testing.assert_allclose(cov[1], np.cov(pts.T), atol=0.05)


def _mc_q(poly, cam, x, rng, n=60_000, caps="round"):
    minx, miny, maxx, maxy = poly.bounds
    pts = rng.uniform([minx, miny], [maxx, maxy], (n, 2))
    pts = pts[shapely.contains_xy(poly, pts[:, 0], pts[:, 1])]
    v = x - cam
    s = ((pts - cam) @ v) / (v @ v)
    if caps == "flat":
        inside = (s >= 0) & (s <= 1)
    else:
        inside = np.ones(len(pts), bool)
        s = np.clip(s, 0, 1)
    dist = np.linalg.norm(pts - cam - s[:, None] * v, axis=1)
    hit = inside & (dist < D / 2)
    return hit.mean(), np.sqrt(hit.mean() * (1 - hit.mean()) / len(pts))


def test_uniform_polygon_q_matches_monte_carlo():
    rng = np.random.default_rng(4)
    polys = np.array(
        [
            shapely.Polygon([(40, 40), (48, 42), (44, 49)]),
            shapely.box(20, 55, 26, 58),
            shapely.Point(60, 60).buffer(3.0),
        ]
    )
    cams = np.array([[0.0, 0.0], [100.0, 50.0]])
    pts = np.array([[50.0, 50.0], [30.0, 60.0], [65.0, 62.0], [10.0, 90.0]])
    for caps in ("round", "flat"):
        q = occlusion_probability_uniform(polys, cams, pts, D, caps=caps)
        assert q.shape == (4, 2, 3)
        assert q.max() > 0.2 and (q == 0).sum() > 5  # informative cases, both hits and misses
        for l, i, k in np.ndindex(q.shape):  # noqa: E741
            mc, se = _mc_q(polys[k], cams[i], pts[l], rng, caps=caps)
            assert abs(q[l, i, k] - mc) < 4 * se + 2e-3


def test_grid_uniform_q_agrees_with_the_polygon_form(open_room):
    people = np.array([[40.0, 40.0], [60.0, 62.0], [35.0, 70.0]])
    cams, geom, grid, ppl, _ = _scene(open_room, "n4", people)
    parts = hull_parts(grid, ppl, D)
    polys = visual_hull_polygons(open_room, geom, ppl)
    polys = polys[shapely.area(polys) > 0.5 * np.pi * D**2 / 4]
    # match grid parts to polygons by centroid
    _, cen, _ = polygon_moments(polys)
    kept = parts.centroid[parts.kept]
    order = [int(np.argmin(np.linalg.norm(cen - c, axis=1))) for c in kept]
    pts = np.array([[50.0, 50.0], [70.0, 75.0], [20.0, 80.0], [45.0, 38.0]])
    qg = occlusion_probability_cells(grid, parts, cams.positions, pts, D)
    qp = occlusion_probability_uniform(polys[order], cams.positions, pts, D)
    assert qp.max() > 0.3
    np.testing.assert_allclose(qg, qp, atol=0.08)


def test_a_high_cameras_object_columns_keep_the_people_it_sees_over():
    """With mounting heights a person near camera a, on its sight line to the object but before
    t_lo (the part above the heads), does not hide the object: a's object columns must not empty
    that person's cell (the flat rule empties everything up to the object's far side)."""
    from occplan.model.room import room_from_dict

    room = room_from_dict(
        {
            "format": "occplan-room/1",
            "name": "two high cameras",
            "units": "m",
            "floor": {"outline": [[0, 0], [20, 0], [20, 20], [0, 20]]},
            "camera_model": {"fov_deg": 90.0, "image_width_px": 640, "height": 3.0, "tilt_deg": 20},
            "mounts": [
                {"id": "a", "position": [0, 10], "heading_deg": 0},
                {"id": "b", "position": [10, 0], "heading_deg": 90},
            ],
            "crowd": {"count": 1, "diameter": 0.5, "height": 1.75},
        }
    )
    cams = resolve_cameras(room, None)
    geom = scan_geometry(room, cams)
    grid = hull_grid(room, cams, 0.5, EXACT, geometry=geom)
    person, obj = np.array([[4.0, 10.0]]), np.array([12.0, 10.0])
    ppl, ob = render_scan_lines(geom, person, 0.5, obj)
    assert ob[0].any() and ob[1].any()  # both cameras see the object, a over the person's head
    col = geom.column_of(person)[0, 0]
    assert ob[0, col] and not ppl[0, col]  # the person's centre column in a shows the object
    occ = hull_occupancy(grid, ppl, ob).ravel()
    assert occ[grid.cell_of(person)[0]]
