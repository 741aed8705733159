"""`occplan show` (plan picture) and `occplan regions` (table / JSON), and the plot module."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import shapely
from matplotlib.figure import Figure

from occplan.cli import main
from occplan.model.camera import Cameras
from occplan.model.room import load_room, select_mounts
from occplan.model.visibility import build_visibility
from occplan.output.plot import draw_plan

ROOMS = Path(__file__).resolve().parent.parent / "rooms"

# The paper's 100 x 100 room with a partition [40, 60] x [55, 60] and its 8 mounts aimed at the
# centre; "n2" = the two bottom corners. Free floor 9900; with n2 the unseen area is the triangle
# above the partition where both corner cameras' shadows overlap, 150 (worked out in
# tests/test_visibility.py::test_two_corner_cameras_hand_worked_regions).
MOUNTS = {
    "c1": [0, 0], "c2": [50, 0], "c3": [100, 0], "c4": [100, 50],
    "c5": [100, 100], "c6": [50, 100], "c7": [0, 100], "c8": [0, 50],
}  # fmt: skip
ROOM = {
    "format": "occplan-room/1",
    "name": "Square with a partition",
    "floor": {"outline": [[0, 0], [100, 0], [100, 100], [0, 100]]},
    "static_occluders": [
        {"name": "partition", "polygon": [[40, 55], [60, 55], [60, 60], [40, 60]]}
    ],
    "mounts": [{"id": k, "position": v, "aim_at": [50, 50]} for k, v in MOUNTS.items()],
    "camera_sets": [
        {"id": "n2", "mounts": ["c1", "c3"]},
        {"id": "n3", "mounts": ["c1", "c3", "c6"]},
        {"id": "n4", "mounts": ["c1", "c3", "c5", "c7"]},
    ],
}


@pytest.fixture
def paper(tmp_path) -> str:
    path = tmp_path / "square.json"
    path.write_text(json.dumps(ROOM))
    return str(path)


def run(capsys, *args: str) -> tuple[int, str, str]:
    code = 0
    try:
        main(list(args))
    except SystemExit as exc:
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def test_show_writes_plan_png_in_the_working_directory(
    paper, tmp_path, monkeypatch, capsys
) -> None:
    monkeypatch.chdir(tmp_path)
    code, out, _ = run(capsys, "show", paper, "--cameras", "n4")
    assert code == 0
    png = tmp_path / "plan.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "plan.png" in out and "4 cameras" in out


def test_show_svg_has_legend_scale_bar_and_mount_labels(paper, tmp_path, capsys) -> None:
    svg = tmp_path / "plan.svg"
    code, out, _ = run(capsys, "show", paper, "--cameras", "n2", "-o", str(svg))
    assert code == 0 and str(svg) in out
    text = svg.read_text()
    # n2 leaves 150 of the 9900 free units² unseen (see test_visibility): 1.5% -> "2%".
    for label in ("seen by 0 (2%)", "seen by 1", "seen by 2", "static occluder", "20 units"):
        assert label in text, label
    for mount in ("c1", "c3"):
        assert f">{mount}<" in text
    assert "unused mount" in text  # c2, c4-c8 drawn as candidates


def test_draw_plan_shades_every_region_and_reports_coverage(paper) -> None:
    room = load_room(paper)
    vis = build_visibility(room, Cameras.from_mounts(select_mounts(room, "n3")))
    ax = Figure().add_subplot()
    draw_plan(ax, room, visibility=vis)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    areas = vis.coverage_areas() / room.free_floor.area
    for k in range(4):
        share = f"{100 * areas[k]:.0f}%" if areas[k] >= 0.01 or areas[k] == 0 else None
        if share:
            assert f"seen by {k} ({share})" in labels
    shaded = [p for p in ax.patches if (p.get_gid() or "").startswith("region-")]
    assert len(shaded) == len(vis.regions)


def test_show_rejects_bad_output_and_cameras(paper, tmp_path, capsys) -> None:
    code, _, err = run(capsys, "show", paper, "-o", str(tmp_path / "plan.txt"))
    assert code == 2 and "plan.txt" in err and len(err.strip().splitlines()) == 1
    code, _, err = run(capsys, "show", paper, "--cameras", "c1,c99", "-o", str(tmp_path / "a.png"))
    assert code == 2 and "c99" in err and len(err.strip().splitlines()) == 1
    code, _, err = run(capsys, "regions", str(tmp_path / "missing.toml"))
    assert code == 2 and "missing.toml" in err and "not found" in err
    assert not list(tmp_path.glob("*.png"))


def test_show_every_sample_room(tmp_path, capsys) -> None:
    for path in sorted(ROOMS.glob("*.toml")):
        out = tmp_path / f"{path.stem}.png"
        code, _, err = run(capsys, "show", str(path), "--cameras", "3", "-o", str(out))
        assert code == 0, err
        assert out.stat().st_size > 10_000


def test_regions_json_tiles_the_free_floor(paper, capsys) -> None:
    code, out, _ = run(capsys, "regions", paper, "--cameras", "n4", "--json")
    assert code == 0
    doc = json.loads(out)
    assert doc["cameras"] == ["c1", "c3", "c5", "c7"]
    regions, totals = doc["regions"], doc["totals"]
    assert totals["free_floor_area"] == pytest.approx(9900.0)
    assert totals["region_count"] == len(regions)
    assert sum(totals["seen_by"].values()) == pytest.approx(9900.0)
    assert sum(r["area"] for r in regions) == pytest.approx(9900.0)
    for r in regions:
        assert set(r["cameras"]) <= set(doc["cameras"])
        poly = shapely.Polygon(r["polygon"][0], r["polygon"][1:])
        assert poly.area == pytest.approx(r["area"], rel=1e-9)
        assert np.allclose([poly.centroid.x, poly.centroid.y], r["centroid"])
    by_count = {}
    for r in regions:
        key = str(len(r["cameras"])) if len(r["cameras"]) < 3 else "3+"
        by_count[key] = by_count.get(key, 0.0) + r["area"]
    for key, area in totals["seen_by"].items():
        assert by_count.get(key, 0.0) == pytest.approx(area, abs=1e-9)


def test_regions_cameras_by_ids_equals_set_and_count(paper, capsys) -> None:
    outs = [
        run(capsys, "regions", paper, "--cameras", spec, "--json")[1]
        for spec in ("n2", "c1,c3", "2")
    ]
    docs = [json.loads(o) for o in outs]
    assert docs[0]["totals"] == docs[1]["totals"] == docs[2]["totals"]
    assert docs[0]["totals"]["seen_by"]["0"] == pytest.approx(150.0)


def test_regions_table_lists_regions_and_totals(paper, capsys) -> None:
    code, out, _ = run(capsys, "regions", paper, "--cameras", "n2")
    assert code == 0
    for text in ("c1, c3", "(none)", "totals", "free floor", "9900", "seen by 3+", "regions"):
        assert text in out, text
    assert "150 unit²" in out  # the unseen triangle above the partition


def test_track_prints_the_seed_given_and_the_run_index(capsys) -> None:
    """`occplan track --seed 7 --runs 2` shows seed 7 and runs 0 and 1, not the 19-digit world
    seeds derived from them (issue 12); the JSON keeps those under `derived_seeds`."""
    from occplan.seeding import run_seed

    args = ["track", str(ROOMS / "paper-sim-open.toml"), "--cameras", "2", "--steps", "15"]
    args += ["--particles", "30", "--runs", "2", "--seed", "7"]
    code, out, _ = run(capsys, *args)
    assert code == 0
    derived = [run_seed(7, r) for r in range(2)]
    assert "seed 7" in out
    assert not any(str(s) in out for s in derived)
    rows = [line.split()[1] for line in out.splitlines() if line.strip().startswith("│")]
    assert rows[:2] == ["0", "1"]
    code, out, _ = run(capsys, *args, "--json")
    doc = json.loads(out)
    assert doc["seed"] == 7 and doc["derived_seeds"] == derived


# -- mounting heights (issue 13): blind zones, low occluders' shadows, camera heights ----------


def _legend_labels(room, cameras: str | None) -> list[str]:
    from occplan.output.plot import plan_figure

    cams = Cameras.from_mounts(select_mounts(room, cameras))
    fig = plan_figure(room, cams)
    return [t.get_text() for t in fig.axes[0].get_legend().get_texts()]


def test_show_draws_blind_zones_and_low_shadows_only_in_a_room_with_heights() -> None:
    from occplan.output.plot import BLIND_LABEL, SHADOW_LABEL

    labels = _legend_labels(load_room(ROOMS / "retail-store.toml"), "n4")
    assert BLIND_LABEL in labels and SHADOW_LABEL in labels
    flat = _legend_labels(load_room(ROOMS / "paper-sim.toml"), None)
    assert BLIND_LABEL not in flat and SHADOW_LABEL not in flat


def test_drawn_blind_zones_and_shadows_are_floor_the_camera_does_not_see() -> None:
    """Points in a camera's drawn blind zone or low-occluder shadow are not seen by it; the blind
    zone's edge is where the depression angle of the visible point reaches tilt + vfov/2."""
    from occplan.output.plot import blind_zones, low_occluder_shadows

    room = load_room(ROOMS / "retail-store.toml")
    cams = Cameras.from_mounts(select_mounts(room, "n4"))
    vis = build_visibility(room, cams)
    rng = np.random.default_rng(3)
    blind, shadows = blind_zones(room, cams), low_occluder_shadows(room, cams, vis)
    for i in range(len(cams)):
        m = room.mount(cams.ids[i]).model
        top = np.radians(m.tilt_deg + m.vfov_deg / 2)
        radius = (m.height - room.visible_height) / np.tan(top)
        c = shapely.Point(*cams.positions[i])
        disk = shapely.intersection(c.buffer(radius, quad_segs=256), room.free_floor)
        assert blind[i].area == pytest.approx(disk.area, rel=1e-3)
        for zone in (blind[i], shadows[i]):
            assert zone.area > 0.05
            minx, miny, maxx, maxy = zone.bounds
            pts = rng.uniform((minx, miny), (maxx, maxy), size=(4000, 2))
            inside = pts[shapely.contains_xy(zone.buffer(-1e-6), pts[:, 0], pts[:, 1])]
            assert len(inside) > 20
            assert not vis.sees(inside)[:, i].any()


def test_regions_give_each_camera_its_height_and_tilt_only_with_heights(capsys) -> None:
    room = load_room(ROOMS / "retail-store.toml")
    code, out, _ = run(capsys, "regions", str(ROOMS / "retail-store.toml"), "-c", "n4", "--json")
    assert code == 0
    doc = json.loads(out)
    got = {h["id"]: h for h in doc["camera_heights"]}
    assert list(got) == doc["cameras"]
    for cid, h in got.items():
        m = room.mount(cid).model
        assert (h["height"], h["tilt_deg"]) == (m.height, m.tilt_deg)
        angle = np.degrees(np.arctan2(m.height - room.visible_height, h["blind_radius"]))
        assert angle == pytest.approx(m.tilt_deg + m.vfov_deg / 2)
    code, out, _ = run(capsys, "regions", str(ROOMS / "retail-store.toml"), "-c", "n4")
    assert "camera heights" in out and "height (m)" in out and "tilt" in out
    code, out, _ = run(capsys, "regions", str(ROOMS / "paper-sim.toml"), "--json")
    assert "camera_heights" not in json.loads(out)
    code, out, _ = run(capsys, "regions", str(ROOMS / "paper-sim.toml"))
    assert "camera heights" not in out


def test_simulate_and_track_plots_put_every_line_style_in_the_legend(monkeypatch) -> None:
    """The plots of `occplan simulate --plot` and `occplan track --plot` name every style they
    draw (the dotted field-of-view edges and the grey unused mounts too) and give units."""
    from matplotlib.figure import Figure as MplFigure

    saved: list = []
    monkeypatch.setattr(MplFigure, "savefig", lambda fig, *a, **k: saved.append(fig))
    common = ["rooms/paper-sim.toml", "--cameras", "c1,c3", "--occluders", "3", "--steps", "20"]
    assert main(["simulate", *common, "--plot", "s.png"]) in (0, None)
    track = ["--prior", "none", "--particles", "50", "--runs", "1", "--plot", "t.png"]
    assert main(["track", *common, *track]) in (0, None)
    assert len(saved) == 2
    for fig in saved:
        ax = fig.axes[0]
        labels = [t.get_text() for t in ax.get_legend().texts]
        assert {"unused mount", "field-of-view edge", "camera + FOV"} <= set(labels), labels
        assert "static occluder" in labels
        assert "M = 3 people" in ax.get_title() and "unit" in ax.get_title()
