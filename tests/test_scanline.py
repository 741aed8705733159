"""Camera node: frames -> scan lines -> blobs (section 3, Fig. 2), and the simulated scan lines."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from occplan.errors import ParameterError
from occplan.model.camera import Cameras, measurement_std, project
from occplan.model.room import load_room, room_from_dict
from occplan.model.sightline import people_block_span
from occplan.model.visibility import build_visibility
from occplan.model.world import resolve_cameras
from occplan.priors.scanline import (
    column_to_z,
    find_blobs,
    render_scan_lines,
    scan_geometry,
    scan_line,
    simulate_scan_lines,
    z_to_column,
)

ROOMS = "rooms"

# --- frames made in code ---------------------------------------------------------------------


def _background(h: int, w: int, rng: np.random.Generator) -> np.ndarray:
    """A textured wall: smooth stripes plus fixed speckle."""
    x = np.arange(w)[None, :, None]
    y = np.arange(h)[:, None, None]
    base = 110 + 40 * np.sin(x / 7.0 + np.array([0.0, 1.0, 2.0])) + 20 * np.cos(y / 5.0)
    return np.clip(base + rng.integers(-15, 16, (h, w, 3)), 0, 255).astype(np.uint8)


def _frame(background: np.ndarray, people, rng: np.random.Generator, noise: float = 4.0):
    """People as coloured rectangles (columns [a, b), rows [top, bottom)), drawn far to near."""
    f = background.astype(float).copy()
    for a, b, top, bottom, colour in people:
        f[top:bottom, a:b] = colour
    f += rng.normal(0.0, noise, f.shape)
    return np.clip(f, 0, 255).astype(np.uint8)


def test_blobs_of_rectangles_over_texture_are_found_to_the_column():
    rng = np.random.default_rng(1)
    bg = _background(120, 320, rng)
    people = [(40, 62, 20, 118, (200, 30, 30)), (150, 171, 35, 119, (20, 180, 40))]
    blobs = find_blobs(scan_line(_frame(bg, people, rng), bg))
    assert len(blobs) == 2
    np.testing.assert_array_equal(blobs.start, [40, 150])
    np.testing.assert_array_equal(blobs.stop, [62, 171])
    np.testing.assert_allclose(blobs.centre, [50.5, 160.0])


def test_overlapping_people_make_one_blob_and_a_gap_makes_two():
    rng = np.random.default_rng(2)
    bg = _background(100, 200, rng)
    near_far = [(60, 90, 10, 100, (30, 30, 200)), (80, 110, 5, 100, (220, 220, 40))]
    blobs = find_blobs(scan_line(_frame(bg, near_far, rng), bg))
    assert (len(blobs), blobs.start[0], blobs.stop[0]) == (1, 60, 110)
    apart = [(20, 40, 10, 100, (30, 30, 200)), (50, 70, 5, 100, (220, 220, 40))]
    assert len(find_blobs(scan_line(_frame(bg, apart, rng), bg))) == 2


def test_a_shirt_the_colour_of_the_wall_does_not_split_the_person():
    rng = np.random.default_rng(3)
    bg = _background(100, 200, rng)
    frame = _frame(bg, [(50, 80, 10, 100, (250, 10, 10))], rng).astype(float)
    frame[:, 64:66] = bg[:, 64:66]  # two columns where the person matches the background
    frame = frame.astype(np.uint8)
    assert len(find_blobs(scan_line(frame, bg, close_gaps=0))) == 2
    assert len(find_blobs(scan_line(frame, bg))) == 1


def test_noise_alone_and_a_short_object_give_no_blob():
    rng = np.random.default_rng(4)
    bg = _background(100, 200, rng)
    assert not scan_line(_frame(bg, [], rng, noise=6.0), bg).any()
    short = [(30, 50, 90, 100, (250, 250, 250))]  # 10 rows of 100: below column_fraction
    assert not scan_line(_frame(bg, short, rng), bg).any()


def test_mismatched_images_are_refused():
    with pytest.raises(ParameterError, match="^frame: "):
        scan_line(np.zeros((10, 20, 3)), np.zeros((10, 21, 3)))


def test_column_and_z_follow_eq1_convention():
    room = load_room(f"{ROOMS}/paper-sim-open.toml")
    cams = resolve_cameras(room, "n8")
    w = 640
    np.testing.assert_allclose(z_to_column(column_to_z(np.arange(w), w), w), np.arange(w))
    # a point left of the optical axis (h > 0, z > 0) is in the left half of the image
    geom = scan_geometry(room, cams)
    pts = np.array([[30.0, 60.0], [70.0, 45.0]])
    col = geom.column_of(pts)
    z = project(cams, pts)
    np.testing.assert_allclose(col, np.rint(z_to_column(z, w)), atol=0)


# --- simulated scan lines ---------------------------------------------------------------------


def _ray_hits(geom, centres: np.ndarray, radius: float) -> np.ndarray:
    """Oracle: (N, W, K) bool, column ray u of camera i meets disc k (before the wall)."""
    cams = geom.cameras
    p = centres[None, None, :, :] - cams.positions[:, None, None, :]
    d = geom.ray_dirs[:, :, None, :]
    t = (p * d).sum(-1)
    perp2 = (p * p).sum(-1) - t**2
    near = t - np.sqrt(np.clip(radius**2 - perp2, 0, None))
    return (perp2 < radius**2) & (t > 0) & (near < geom.wall_depth[:, :, None])


def test_noise_free_blobs_are_the_columns_whose_rays_meet_the_cylinders():
    room = load_room(f"{ROOMS}/paper-sim.toml")
    cams = resolve_cameras(room, "n8")
    geom = scan_geometry(room, cams)
    rng = np.random.default_rng(5)
    people = rng.uniform(5, 95, (12, 2))
    obj = np.array([52.0, 30.0])
    ppl, ob = render_scan_lines(geom, people, 3.33, obj)
    hits = _ray_hits(geom, np.vstack([people, obj]), 3.33 / 2)
    anything = hits.any(axis=2)
    # a column is foreground (people or object) exactly when its ray meets someone before the wall
    # (up to columns whose ray grazes a cylinder within 1e-9)
    np.testing.assert_array_equal(ppl | ob, anything)
    assert not (ppl & ob).any()
    # object columns are those where the object is the nearest hit
    assert ob.any() and (ob <= hits[:, :, -1]).all()


def test_people_behind_the_partition_are_hidden_and_a_nearer_person_hides_a_farther_one():
    room = load_room(f"{ROOMS}/paper-sim.toml")
    cams = Cameras.from_mounts([room.mount("c6")])  # at (50, 100) looking down at the partition
    geom = scan_geometry(room, cams)
    behind = np.array([[50.0, 30.0]])
    ppl, _ = render_scan_lines(geom, behind, 3.33)
    assert not ppl.any()
    front = np.array([[50.0, 80.0]])
    ppl_front, _ = render_scan_lines(geom, front, 3.33)
    assert ppl_front.any()
    # a person hidden behind the object leaves only object columns in that camera
    ppl2, ob2 = render_scan_lines(geom, np.array([[50.0, 70.0]]), 3.33, np.array([50.0, 85.0]))
    assert ob2.any() and not ppl2.any()


def test_wall_depth_agrees_with_the_visibility_query():
    room = load_room(f"{ROOMS}/l-shaped.toml")  # 2.5-D: blind disks, far limits, bounded shadows
    assert not room.is_2d
    cams = resolve_cameras(room, None)
    geom = scan_geometry(room, cams)
    vis = build_visibility(room, cams)
    rng = np.random.default_rng(6)
    lo, hi = np.array(room.outline.bounds[:2]), np.array(room.outline.bounds[2:])
    pts = lo + rng.uniform(0, 1, (4000, 2)) * (hi - lo)
    pts = pts[shapely.contains_xy(room.free_floor, pts[:, 0], pts[:, 1])]
    col = geom.column_of(pts)
    seen = vis.sees(pts)
    agree = (col >= 0) == seen
    assert agree.mean() > 0.995  # disagreements only within a column of a shadow edge


def _counter_room():
    """A 20 m square, one camera at (0, 10) 3 m up, tilted 20 deg down, looking along +x, and a
    1.5 m counter at x in [5, 6]: its shadow at the visible height (7/6 m) ends at 6 / t_lo =
    7.33 m; the blind disk below the camera reaches 1.57 m; people block the last 40 % of a
    sight line."""
    d = {
        "format": "occplan-room/1",
        "name": "counter",
        "units": "m",
        "floor": {"outline": [[0, 0], [20, 0], [20, 20], [0, 20]]},
        "camera_model": {"fov_deg": 90.0, "image_width_px": 640, "height": 3.0, "tilt_deg": 20},
        "mounts": [{"id": "a", "position": [0, 10], "heading_deg": 0}],
        "static_occluders": [
            {"name": "counter", "height": 1.5, "polygon": [[5, 8], [6, 8], [6, 12], [5, 12]]}
        ],
        "crowd": {"count": 3, "diameter": 0.5, "height": 1.75},
    }
    room = room_from_dict(d)
    cams = resolve_cameras(room, None)
    return room, cams, scan_geometry(room, cams)


def test_a_high_camera_does_not_see_its_blind_disk_and_sees_past_a_counters_bounded_shadow():
    room, cams, geom = _counter_room()
    vis = build_visibility(room, cams)
    blind = np.array([[1.2, 10.0]])  # plan distance 0.95 < 1.57, in the horizontal FOV
    assert not vis.sees(blind)[0, 0]
    ppl, _ = render_scan_lines(geom, blind, 0.5)
    assert not ppl.any()
    in_shadow = np.array([[7.0, 10.0]])  # nearest point 6.75 m < 7.33 m
    assert not render_scan_lines(geom, in_shadow, 0.5)[0].any()
    past = np.array([[9.0, 10.0]])  # behind the counter, past its shadow: seen over it
    assert vis.sees(past)[0, 0]
    ppl, _ = render_scan_lines(geom, past, 0.5)
    assert ppl.any()
    cols = np.flatnonzero(ppl[0])
    assert geom.column_of(past)[0, 0] in cols


def test_a_person_hides_another_only_where_the_sight_line_is_below_the_heads():
    room, cams, geom = _counter_room()
    obj = np.array([12.0, 10.0])
    t_lo = people_block_span(cams, room.crowd_height, room.visible_height)[0][0]
    assert t_lo == pytest.approx((3 - 1.75) / (3 - 1.75 * 2 / 3))
    near_camera = np.array(
        [[3.0, 10.0]]
    )  # on the sight line, but before t_lo: the camera sees over
    ppl, ob = render_scan_lines(geom, near_camera, 0.5, obj)
    assert ob.any() and ppl.any()
    near_object = np.array(
        [[11.0, 10.0]]
    )  # inside [t_lo, 1] of the sight line: it hides the object
    ppl, ob = render_scan_lines(geom, near_object, 0.5, obj)
    assert not ob.any() and ppl.any()


def test_blob_centre_and_width_noise_follow_eq2():
    room = load_room(f"{ROOMS}/paper-sim-open.toml")
    cams = resolve_cameras(room, "n4")
    geom = scan_geometry(room, cams)
    p = np.array([[40.0, 55.0]])
    T = 2000
    lines = simulate_scan_lines(
        geom, np.full((T, 2), np.nan), np.broadcast_to(p, (T, 1, 2)), 3.33, seed=11
    )
    sv = measurement_std(cams, p)[0]
    rel = p - cams.positions  # (N, 2)
    beta = np.arctan2(
        -np.sin(cams.headings) * rel[:, 0] + np.cos(cams.headings) * rel[:, 1],
        np.cos(cams.headings) * rel[:, 0] + np.sin(cams.headings) * rel[:, 1],
    )
    alpha = np.arcsin(3.33 / 2 / np.hypot(*rel.T))
    z_mid = cams.focal_px * (np.tan(beta - alpha) + np.tan(beta + alpha)) / 2
    blobs = [[find_blobs(lines.people(t)[i]) for i in range(len(cams))] for t in range(T)]
    for i in range(len(cams)):
        centres = np.array([b[i].centre[0] for b in blobs])
        widths = np.array([b[i].width[0] for b in blobs])
        # the blob's mean centre is the midpoint of the cylinder's tangent rays (unbiased)
        assert centres.mean() == pytest.approx(z_to_column(z_mid[i], 640), abs=0.25)
        # edges move by σ_v (eq. 2); the centre (mean of two edges) by sqrt(σ_v² - σ_read²/2),
        # plus column rounding (1/12 per edge)
        expect_c = np.sqrt(sv[i] ** 2 - cams.sigma_read[i] ** 2 / 2 + 1 / 24)
        assert centres.std() == pytest.approx(expect_c, rel=0.08)
        expect_w = np.sqrt(2 * cams.sigma_read[i] ** 2 + 1 / 6)
        assert widths.std() == pytest.approx(expect_w, rel=0.1)


def test_scan_lines_are_deterministic_and_a_camera_keeps_its_noise_in_any_set():
    room = load_room(f"{ROOMS}/paper-sim-open.toml")
    rng = np.random.default_rng(7)
    occ = rng.uniform(10, 90, (20, 15, 2))
    obj = rng.uniform(10, 90, (20, 2))
    big = resolve_cameras(room, "n8")
    small = big.subset([2, 5])
    a = simulate_scan_lines(scan_geometry(room, big), obj, occ, 3.33, seed=3)
    b = simulate_scan_lines(scan_geometry(room, big), obj, occ, 3.33, seed=3)
    c = simulate_scan_lines(scan_geometry(room, small), obj, occ, 3.33, seed=3)
    d = simulate_scan_lines(scan_geometry(room, big), obj, occ, 3.33, seed=4)
    for t in range(20):
        np.testing.assert_array_equal(a.people(t), b.people(t))
        np.testing.assert_array_equal(a.people(t)[[2, 5]], c.people(t))
        np.testing.assert_array_equal(a.object(t)[[2, 5]], c.object(t))
    assert any((a.people(t) != d.people(t)).any() for t in range(20))


def test_narrow_fov_camera_has_its_own_width():
    d = {
        "format": "occplan-room/1",
        "name": "narrow",
        "floor": {"outline": [[0, 0], [20, 0], [20, 20], [0, 20]]},
        "camera_model": {"fov_deg": 60.0, "image_width_px": 320},
        "mounts": [
            {"id": "a", "position": [0, 0], "aim_at": [10, 10]},
            {"id": "b", "position": [20, 0], "aim_at": [10, 10], "image_width_px": 160},
        ],
    }
    room = room_from_dict(d)
    geom = scan_geometry(room, resolve_cameras(room, None))
    np.testing.assert_array_equal(geom.widths, [320, 160])
    ppl, _ = render_scan_lines(geom, np.array([[10.0, 10.0]]), 1.0)
    assert ppl[0].any() and ppl[1].any() and not ppl[1, 160:].any()


def test_someone_beside_a_camera_outside_its_fov_does_not_blank_its_scan_line():
    """Eq. 2's noise explodes far off the optical axis; a cylinder outside the FOV is not drawn."""
    room = load_room(f"{ROOMS}/paper-sim-open.toml")
    cams = Cameras.from_mounts([room.mount("c8")])  # at (0, 50) looking along +x
    geom = scan_geometry(room, cams)
    people = np.array([[[40.0, 45.0], [60.0, 58.0]]] * 50)
    beside = np.tile([[0.1, 53.5]], (50, 1))  # 3.5 units from the camera, 88 deg off axis
    lines = simulate_scan_lines(geom, beside, people, 3.33, seed=1)
    for t in range(50):
        assert not lines.object(t).any()
        assert len(lines.blobs(t, 0)) == 2


@pytest.mark.slow
@pytest.mark.parametrize("name", ["retail-store", "l-shaped", "paper-sim"])
def test_the_object_is_in_a_scan_line_whenever_the_world_sees_it(name):
    """The scan line shows the object when the world's 2.5-D rule sees it (up to grazing rays); it
    also shows a partly hidden object the rule (centre line) calls hidden, as in the flat model."""
    from occplan.model.world import NaNCause, measure

    room = load_room(f"{ROOMS}/{name}.toml")
    cams = resolve_cameras(room, None)
    geom = scan_geometry(room, cams)
    rng = np.random.default_rng(1)
    lo, hi = np.array(room.outline.bounds[:2]), np.array(room.outline.bounds[2:])

    def sample(k):
        p = lo + rng.uniform(0, 1, (k * 4, 2)) * (hi - lo)
        return p[shapely.contains_xy(room.free_floor, *p.T)][:k]

    steps, m, d = 300, room.crowd.count, room.crowd.diameter
    obj = sample(steps)
    occ = np.stack([sample(m) for _ in range(steps)])
    _, causes = measure(room, cams, obj, occ, d, 0)
    world = (causes == NaNCause.SEEN) | (causes == NaNCause.MISSED)
    line = np.array(
        [render_scan_lines(geom, occ[t], d, obj[t])[1].any(axis=1) for t in range(steps)]
    )
    only_world, only_line = (world & ~line).mean(), (line & ~world).mean()
    print(f"{name}: world only {only_world:.4f}, scan line only {only_line:.4f}")
    assert only_world < 0.002
    assert only_line < 0.15
