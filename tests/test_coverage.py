"""Static coverage on a grid (occplan.model.coverage, issue 14): the blind share against exact
shapely areas of the visible polygons, K-coverage and zone camera counts in rooms built so the
answer is known, pixel density computed by hand, the requirement checks and `occplan regions`."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon
from typer.testing import CliRunner

from occplan.errors import ParameterError
from occplan.model.camera import Cameras
from occplan.model.coverage import (
    CoverageGrid,
    check_coverage,
    coverage_grid,
    coverage_map,
    coverage_summary,
    dori_band,
)
from occplan.model.requirements import Coverage, Requirements, Zone
from occplan.model.room import Room, load_room, room_from_dict, select_mounts
from occplan.model.visibility import build_visibility

ROOMS = Path(__file__).resolve().parent.parent / "rooms"


def square(mounts: list[dict], units: str = "m", side: float = 10.0, **extra) -> Room:
    """A 10 m x 10 m empty room (2-D unless `extra` gives heights)."""
    doc = {
        "format": "occplan-room/1",
        "name": "square",
        "units": units,
        "floor": {"outline": [[0, 0], [side, 0], [side, side], [0, side]]},
        "mounts": mounts,
        **extra,
    }
    return room_from_dict(doc)


#: Two corner cameras that see the whole square, and a wall camera at (0, 5) looking along +x with
#: a 90 deg FOV: it sees x >= |y - 5|, 75 of the 100 m².
THREE = [
    {"id": "a", "position": [0, 0], "aim_at": [5, 5]},
    {"id": "b", "position": [10, 0], "aim_at": [5, 5]},
    {"id": "c", "position": [0, 5], "heading_deg": 0},
]


def crossed_cells(grid: CoverageGrid, room: Room, boundary: shapely.Geometry) -> np.ndarray:
    """(P,) bool: grid points whose cell meets `boundary` (there a piece can be misclassified)."""
    s = grid.spacing
    minx, miny, _, _ = room.free_floor.bounds
    ij = np.floor((grid.points - [minx, miny]) / s)
    x0, y0 = minx + ij[:, 0] * s, miny + ij[:, 1] * s
    cells = shapely.box(x0, y0, x0 + s, y0 + s)
    near = boundary.buffer(1e-3 * s)  # the point query's exact circles vs the polygons' 256-gons
    shapely.prepare(near)
    return shapely.intersects(near, cells)


@pytest.mark.parametrize(
    ("name", "cameras"),
    [("paper-lab", None), ("retail-store", "n8"), ("airport-lounge", "4"), ("paper-sim", "c2")],
)
def test_blind_fraction_matches_the_exact_area_of_the_visible_polygons(name, cameras):
    room = load_room(ROOMS / f"{name}.toml")
    vis = build_visibility(room, Cameras.from_mounts(select_mounts(room, cameras)))
    free = vis.free_floor
    blind = shapely.difference(free, shapely.union_all(vis.visible_polygons))
    exact = blind.area / free.area
    grid = coverage_grid(room)
    got = coverage_map(room, None, grid, visibility=vis).blind_fraction()
    assert 4000 <= len(grid) <= 8000
    assert exact > 0.005  # blind floor to miss
    # Only the pieces of cells that the blind floor's boundary crosses can be misclassified (each
    # wholly at worst), and their errors have both signs: the error is within their total area,
    # and in practice within 4 standard deviations of a sum of independent errors of at most s².
    crossed = crossed_cells(grid, room, shapely.boundary(blind))
    assert abs(got - exact) <= grid.weights[crossed].sum()
    assert abs(got - exact) <= 4 * 0.5 * grid.weights.max() * math.sqrt(crossed.sum()) + 1e-12


def test_the_grid_tiles_the_free_floor_with_area_weights():
    room = load_room(ROOMS / "retail-store.toml")
    grid = coverage_grid(room)
    assert grid.weights.sum() == pytest.approx(1.0, abs=1e-12)
    assert grid.area == pytest.approx(room.free_floor.area)
    assert shapely.contains_xy(room.free_floor, *grid.points.T).all()  # never on an occluder
    coarse = coverage_grid(room, spacing=2.0)
    assert len(coarse) < 200
    assert coarse.weights.sum() == pytest.approx(1.0, abs=1e-12)
    with pytest.raises(ParameterError, match="spacing"):
        coverage_grid(room, spacing=-1.0)


def test_k_coverage_in_a_square_with_a_known_answer():
    room = square(THREE)
    cov = coverage_map(room, None)
    assert cov.camera_ids == ("a", "b", "c")
    assert cov.blind_fraction() == 0.0
    assert cov.k_fraction(2) == pytest.approx(1.0, abs=1e-12)
    assert cov.k_fraction(3) == pytest.approx(0.75, abs=0.003)  # the grid's error: 0.3 points
    assert cov.k_fraction(4) == 0.0
    # Subsets of the columns: c alone sees 75%, nothing sees the rest twice.
    assert cov.blind_fraction([2]) == pytest.approx(0.25, abs=0.003)
    assert cov.k_fraction(2, [0, 2]) == pytest.approx(0.75, abs=0.003)
    assert cov.k_fraction(1, []) == 0.0
    np.testing.assert_array_equal(cov.counts([0, 1]), 2)
    np.testing.assert_array_equal(cov.index(["c", "a"]), [2, 0])


def test_zone_min_cameras_known():
    zones = (
        Zone("south", Polygon([(1, 0.5), (9, 0.5), (9, 4), (1, 4)])),  # (1, 0.5): c cannot see it
        Zone("east", Polygon([(6, 2), (9, 2), (9, 8), (6, 8)]), min_cameras=3),  # x >= |y - 5|
        Zone("speck", Polygon([(7, 5), (7.01, 5), (7.01, 5.01), (7, 5.01)])),  # under one cell
    )
    room = replace(square(THREE), zones=zones)
    cov = coverage_map(room, None)
    assert cov.zone_min_cameras("south") == 2
    assert cov.zone_min_cameras("east") == 3
    assert cov.zone_min_cameras("speck") == 3
    assert cov.zone_min_cameras("east", [0, 1]) == 2
    with pytest.raises(ParameterError, match="no zone"):
        cov.zone_min_cameras("west")


def test_pixel_density_by_hand():
    # One camera 3 m up, level, a 90 deg 1920 px lens: f = 960 px. The person's head at 1.75 m.
    mounts = [{"id": "w", "position": [0, 5], "heading_deg": 0}]
    model = {"fov_deg": 90.0, "image_width_px": 1920, "height": 3.0, "tilt_deg": 10.0}
    room = square(mounts, camera_model=model, crowd={"height": 1.75})
    f = 960.0
    pts = np.array([[4.0, 5.0], [8.0, 7.0], [2.0, 9.0]])  # the last: outside the 90 deg wedge
    grid = CoverageGrid(pts, np.full(3, 1 / 3), 1.0, 100.0, {})
    cov = coverage_map(room, None, grid)
    slant = np.hypot(np.hypot(pts[:, 0], pts[:, 1] - 5), 3.0 - 1.75)
    assert cov.sees[:, 0].tolist() == [True, True, False]
    np.testing.assert_allclose(cov.density[:2, 0], f / slant[:2], rtol=1e-12)
    assert cov.density[2, 0] == 0.0
    # The same room in millimetres: the same pixels per metre.
    mm = square(
        [{"id": "w", "position": [0, 5000], "heading_deg": 0}],
        units="mm",
        side=10000.0,
        camera_model={**model, "height": 3000.0},
        crowd={"height": 1750.0},
    )
    grid_mm = CoverageGrid(pts * 1000, np.full(3, 1 / 3), 1000.0, 1e8, {})
    np.testing.assert_allclose(coverage_map(mm, None, grid_mm).density, cov.density, rtol=1e-9)
    assert dori_band(np.array([0.0, 30.0, 62.5, 200.0, 300.0])).tolist() == [0, 1, 2, 3, 4]


def test_zone_density_share_against_the_exact_area():
    # Recognise (125 px/m) from the camera above: slant <= f / 125 = 7.68 m, so a plan radius
    # sqrt(7.68² - 1.25²) around (0, 5); with the wedge and the blind disk below the camera
    # (tilt 10 deg: depression <= 10 + vfov/2), the share of the zone is exact by shapely.
    mounts = [{"id": "w", "position": [0, 5], "heading_deg": 0}]
    model = {"fov_deg": 90.0, "image_width_px": 1920, "height": 3.0, "tilt_deg": 10.0}
    zone = Zone("floor", Polygon([(0, 0), (10, 0), (10, 10), (0, 10)]), dori="recognise")
    room = replace(square(mounts, camera_model=model, crowd={"height": 1.75}), zones=(zone,))
    cov = coverage_map(room, None)
    m = room.mounts[0].model
    near = (3.0 - room.visible_height) / math.tan(math.radians(10.0 + m.vfov_deg / 2))
    reach = math.sqrt((960.0 / 125.0) ** 2 - 1.25**2)
    c = shapely.Point(0, 5)
    ring = shapely.difference(c.buffer(reach, quad_segs=512), c.buffer(near, quad_segs=512))
    wedge = Polygon([(0, 5), (20, 25), (20, -15)])
    want = shapely.intersection(ring, wedge).intersection(zone.polygon).area / 100.0
    got = cov.zone_density_share("floor", 125.0)
    assert 0.2 < want < 0.6
    assert got == pytest.approx(want, abs=0.004)
    summary = coverage_summary(room, None)
    assert summary.zones["floor"].density_share == got
    assert summary.zones["floor"].px_per_m == 125.0
    assert summary.k_fractions[1] == pytest.approx(1.0 - summary.blind_fraction)
    assert cov.density_map().max() == cov.density[:, 0].max()


def test_check_coverage_states_each_geometric_requirement():
    zones = (
        Zone("south", Polygon([(1, 0.5), (9, 0.5), (9, 4), (1, 4)]), min_cameras=3),
        Zone("east", Polygon([(6, 2), (9, 2), (9, 8), (6, 8)]), min_cameras=3),
    )
    req = Requirements(max_blind_fraction=0.0, min_coverage=Coverage(cameras=3, fraction=0.8))
    room = replace(square(THREE), zones=zones, requirements=req)
    checks = check_coverage(room, coverage_summary(room, ["a", "b", "c"]))
    got = {c.what: (c.required, c.met) for c in checks}
    assert got == {
        "max_blind_fraction": (0.0, True),
        "min_coverage": (0.8, False),  # 75% seen by 3
        "zones.south.min_cameras": (3, False),
        "zones.east.min_cameras": (3, True),
    }
    assert check_coverage(square(THREE), coverage_summary(square(THREE), None)) == []
    # K = 5 asked for: the summary carries it.
    room5 = replace(room, zones=(), requirements=Requirements(min_coverage=Coverage(5, 0.1)))
    assert [c.value for c in check_coverage(room5, coverage_summary(room5, None))] == [0.0]


def test_regions_prints_and_reports_coverage(monkeypatch):
    from occplan.cli import app
    from occplan.model import room as room_module

    zones = (Zone("east", Polygon([(6, 2), (9, 2), (9, 8), (6, 8)]), min_cameras=3, dori="detect"),)
    req = Requirements(max_blind_fraction=0.05, min_coverage=Coverage(cameras=3, fraction=0.8))
    room = replace(square(THREE), zones=zones, requirements=req)
    monkeypatch.setattr(room_module, "load_room", lambda path: room)
    res = CliRunner().invoke(app, ["regions", "square", "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert {"regions", "totals", "cameras", "coverage"} <= set(doc)
    cov = doc["coverage"]
    assert cov["blind_fraction"] == 0.0
    assert cov["k_fractions"]["3"] == pytest.approx(0.75, abs=0.003)
    assert cov["required_k"] == 3
    assert cov["zones"]["east"]["min_cameras"] == 3
    assert [(c["what"], c["met"]) for c in cov["checks"]] == [
        ("max_blind_fraction", True),
        ("min_coverage", False),
        ("zones.east.min_cameras", True),
    ]
    res = CliRunner().invoke(app, ["regions", "square"], env={"COLUMNS": "120"})
    assert res.exit_code == 0, res.output
    out = res.stdout
    assert "seen by no camera" in out and "seen by ≥ 3 cameras" in out
    assert "not met" in out and "2 of 3 met" in out
    assert "east" in out and "(detect, ≥ 25 px/m)" in out


def test_show_states_the_geometric_requirements(monkeypatch, tmp_path):
    from occplan.cli import app
    from occplan.model import room as room_module

    req = Requirements(max_blind_fraction=0.1, min_coverage=Coverage(cameras=3, fraction=0.8))
    room = replace(square(THREE), requirements=req)
    monkeypatch.setattr(room_module, "load_room", lambda path: room)
    res = CliRunner().invoke(app, ["show", "square", "-o", str(tmp_path / "p.png")])
    assert res.exit_code == 0, res.output
    assert "max_blind_fraction: 0.0% (required 10.0%) met" in res.stdout
    assert "min_coverage: 75.0% (required 80.0%) not met" in res.stdout
