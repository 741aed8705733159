"""placement.dxf and placement.geojson (issue 15): read back with ezdxf and json, they lie over the
drawing the room was imported from (docs/export.md)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import ezdxf
import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon, shape

from occplan.cli import main
from occplan.model.camera import Cameras
from occplan.model.importers import ImportOptions, import_room, write_room
from occplan.model.requirements import Zone
from occplan.model.room import load_room, room_from_dict
from occplan.model.room_schema import DrawingFrame
from occplan.model.visibility import build_visibility
from occplan.output.exports import write_exports

LAYERS = ("OCCPLAN-CAMERA", "OCCPLAN-FOV", "OCCPLAN-BLIND", "OCCPLAN-ZONE")


def run_cli(args: list, capsys) -> tuple[int, str, str]:
    try:
        main([str(a) for a in args])
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def _points(doc) -> dict[str, tuple[float, float]]:
    """Camera id (from the POINT's XDATA) -> its (x, y)."""
    out = {}
    for p in doc.modelspace().query("POINT"):
        assert p.dxf.layer == "OCCPLAN-CAMERA"
        tags = [t.value for t in p.get_xdata("OCCPLAN")]
        cid = next(v[3:] for v in tags if isinstance(v, str) and v.startswith("id="))
        out[cid] = (p.dxf.location.x, p.dxf.location.y)
    return out


def _fov_vertices(doc) -> np.ndarray:
    polys = doc.modelspace().query('LWPOLYLINE[layer=="OCCPLAN-FOV"]')
    assert len(polys) and all(p.closed for p in polys)
    return np.vstack([np.asarray(p.get_points("xy")) for p in polys])


def test_dxf_cameras_at_their_mounts_on_named_layers(tmp_path):
    room = load_room("retail-store")  # metres, 2.5-D (heights, tilts, a range)
    ids = ["w1", "w5", "w10"]
    paths = write_exports(room, ids, tmp_path / "out")
    doc = ezdxf.readfile(paths["placement.dxf"])
    assert doc.header["$INSUNITS"] == 6  # metres
    colors = {doc.layers.get(n).color for n in LAYERS}
    assert len(colors) == len(LAYERS)
    points = _points(doc)
    assert set(points) == set(ids)
    for cid in ids:
        assert points[cid] == pytest.approx(room.mount(cid).position, abs=1e-9)
    labels = {t.dxf.text for t in doc.modelspace().query('TEXT[layer=="OCCPLAN-CAMERA"]')}
    assert set(ids) <= labels
    words = " ".join(labels)
    assert "heading" in words and "tilt" in words and "h 3 m" in words
    # the field-of-view polygons are the cameras' visible polygons (inside the free floor)
    free = room.free_floor.buffer(1e-6)
    assert shapely.contains(free, shapely.points(_fov_vertices(doc))).all()
    # the extents hold the floor
    lo, hi = doc.header["$EXTMIN"], doc.header["$EXTMAX"]
    minx, miny, maxx, maxy = room.outline.bounds
    assert lo[0] <= minx and lo[1] <= miny and hi[0] >= maxx and hi[1] >= maxy
    assert hi[0] - lo[0] < 2 * (maxx - minx)
    # the blind floor is on its own layer, as the free floor the cameras do not see
    blind = doc.modelspace().query('LWPOLYLINE[layer=="OCCPLAN-BLIND"]')
    hatches = doc.modelspace().query('HATCH[layer=="OCCPLAN-BLIND"]')
    assert len(blind) and len(hatches) and {h.dxf.color for h in hatches} == {256}  # BYLAYER


# An engineer's drawing: millimetres, far from the origin, walls on A-WALL (issue 15)
X0, Y0 = 125_000.0, 40_000.0
LOBBY = [(0, 0), (12_000, 0), (12_000, 5_000), (7_000, 5_000), (7_000, 9_000), (0, 9_000)]


def _lobby(path: Path) -> Polygon:
    """An L-shaped lobby in mm ($INSUNITS 4) at x = 125,000 mm on A-WALL, a column on A-FURN;
    returns the outline as drawn."""
    doc = ezdxf.new("R2010")
    doc.header["$INSUNITS"] = 4
    msp = doc.modelspace()
    outline = [(X0 + x, Y0 + y) for x, y in LOBBY]
    msp.add_lwpolyline(outline, close=True, dxfattribs={"layer": "A-WALL"})
    col = [(3000, 3000), (3600, 3000), (3600, 3600), (3000, 3600)]
    msp.add_lwpolyline(
        [(X0 + x, Y0 + y) for x, y in col], close=True, dxfattribs={"layer": "A-FURN"}
    )
    doc.saveas(path)
    return Polygon(outline)


def test_import_records_the_drawing_frame_and_exports_lie_over_the_walls(tmp_path):
    drawn = _lobby(tmp_path / "lobby.dxf")
    opts = ImportOptions(outline_layer="A-WALL", occluder_layers=("A-FURN",), mount_spacing="3m")
    doc = import_room(tmp_path / "lobby.dxf", opts)
    assert doc["units"] == "mm"
    assert doc["drawing"] == {"units": "mm", "origin": [0.0, 0.0], "scale": 1.0}
    write_room(doc, tmp_path / "lobby.toml")
    room = load_room(tmp_path / "lobby.toml")
    assert room.drawing == DrawingFrame("mm", (0.0, 0.0), 1.0)
    paths = write_exports(room, room.mount_ids, tmp_path / "out")
    dxf = ezdxf.readfile(paths["placement.dxf"])
    assert dxf.header["$INSUNITS"] == 4  # the drawing's units
    vertices = _fov_vertices(dxf)
    assert vertices[:, 0].min() > X0 - 1.0  # same origin: site coordinates, not shifted to 0
    # every wedge vertex lies inside the walls as drawn (1 mm)
    assert (shapely.distance(drawn, shapely.points(vertices)) <= 1.0).all()
    # and the wedges reach the walls: together they touch every wall of the L
    reach = shapely.multipoints(vertices).buffer(1.0)
    for a, b in zip(drawn.exterior.coords[:-1], drawn.exterior.coords[1:], strict=True):
        assert shapely.intersects(reach, shapely.LineString([a, b]))
    points = _points(dxf)
    for m in room.mounts:
        assert points[m.id] == pytest.approx(m.position, abs=1e-6)
        assert shapely.distance(drawn.exterior, shapely.Point(points[m.id])) < 20.0  # mm


def _room_in_metres(**changes):
    """A 10 m x 6 m room with a pillar and two cameras, drawn in mm at (125 m, 40 m)."""
    room = room_from_dict(
        {
            "format": "occplan-room/1",
            "name": "hall",
            "units": "m",
            "floor": {"outline": [[0, 0], [10, 0], [10, 6], [0, 6]]},
            "static_occluders": [{"name": "pillar", "polygon": [[4, 2], [5, 2], [5, 3], [4, 3]]}],
            "camera_model": {"fov_deg": 80, "height": 3.0, "tilt_deg": 20.0, "max_range": 9.0},
            "mounts": [
                {"id": "a", "position": [0.1, 0.1], "heading_deg": 0.0},
                {"id": "b", "position": [9.9, 5.9], "aim_at": [0, 0]},
            ],
            "crowd": {"count": 6, "diameter": 0.5, "height": 1.75},
        }
    )
    frame = DrawingFrame(
        "mm", (125_000.0, 40_000.0), 0.001
    )  # room m = (drawing mm - origin) / 1000
    return dataclasses.replace(room, drawing=frame, **changes)


def test_exports_undo_the_drawing_frame(tmp_path):
    room = _room_in_metres()
    paths = write_exports(room, ["a", "b"], tmp_path)
    dxf = ezdxf.readfile(paths["placement.dxf"])
    assert dxf.header["$INSUNITS"] == 4
    points = _points(dxf)
    for m in room.mounts:
        want = np.asarray(m.position) * 1000.0 + (125_000.0, 40_000.0)
        assert points[m.id] == pytest.approx(want, abs=1e-6)
    vis = build_visibility(room, Cameras.from_mounts(room.mounts))
    drawn = shapely.transform(
        shapely.union_all(vis.visible_polygons), lambda xy: xy * 1000.0 + (125_000.0, 40_000.0)
    )
    vertices = shapely.points(_fov_vertices(dxf))
    assert (shapely.distance(drawn, vertices) < 1e-3).all()
    gj = json.loads(paths["placement.geojson"].read_text())
    cams = {f["properties"]["id"]: f for f in gj["features"] if f["properties"]["kind"] == "camera"}
    assert cams["a"]["properties"]["height"] == pytest.approx(3000.0)  # mm, like x and y
    assert cams["a"]["properties"]["range"] == pytest.approx(9000.0)


def test_geojson_feature_collection_with_the_schedule(tmp_path):
    zone = Zone("entrance", Polygon([(0, 0), (3, 0), (3, 3), (0, 3)]), min_cameras=1)
    room = _room_in_metres(north_deg=90.0, zones=(zone,))
    paths = write_exports(room, ["a", "b"], tmp_path)
    gj = json.loads(paths["placement.geojson"].read_text())
    assert gj["type"] == "FeatureCollection" and gj["units"] == "mm"
    by_kind: dict[str, list] = {}
    for f in gj["features"]:
        assert f["type"] == "Feature"
        by_kind.setdefault(f["properties"]["kind"], []).append(f)
    cams = {f["properties"]["id"]: f for f in by_kind["camera"]}
    a = cams["a"]
    assert a["geometry"] == {"type": "Point", "coordinates": [125_100.0, 40_100.0]}
    p = a["properties"]
    for key in ("x", "y", "units", "height", "heading_deg", "bearing_deg", "tilt_deg"):
        assert key in p
    for key in ("model_id", "model_name", "fov_deg", "range"):
        assert key in p
    assert (p["x"], p["y"], p["units"]) == (125_100.0, 40_100.0, "mm")
    assert p["heading_deg"] == 0.0 and p["bearing_deg"] == pytest.approx(90.0)  # east
    b = cams["b"]["properties"]  # aimed at the south-west corner: about 211° CCW, bearing 239°
    assert b["heading_deg"] == pytest.approx(180 + math.degrees(math.atan2(5.9, 9.9)))
    assert b["bearing_deg"] == pytest.approx((90 - b["heading_deg"]) % 360)
    assert p["fov_deg"] == 80 and p["tilt_deg"] == 20.0
    # round trip: each field of view is its camera's visible polygon, in the drawing's frame
    vis = build_visibility(room, Cameras.from_mounts(room.mounts))
    assert len(by_kind["fov"]) == 2
    for f in by_kind["fov"]:
        i = room.mount_ids.index(f["properties"]["camera"])
        want = shapely.transform(
            vis.visible_polygons[i], lambda xy: xy * 1000.0 + (125_000.0, 40_000.0)
        )
        got = shape(f["geometry"])
        assert got.is_valid and shapely.symmetric_difference(got, want).area < 1e-6 * want.area
    (z,) = by_kind["zone"]
    assert z["properties"]["name"] == "entrance"
    assert shape(z["geometry"]).bounds == (125_000.0, 40_000.0, 128_000.0, 43_000.0)
    # the zone is in the DXF too, outlined and named
    dxf = ezdxf.readfile(paths["placement.dxf"])
    assert [t.dxf.text for t in dxf.modelspace().query('TEXT[layer=="OCCPLAN-ZONE"]')] == [
        "entrance"
    ]
    assert len(dxf.modelspace().query('LWPOLYLINE[layer=="OCCPLAN-ZONE"]')) == 1


def test_a_room_without_drawing_is_its_own_drawing(tmp_path):
    room = dataclasses.replace(_room_in_metres(), drawing=None)
    paths = write_exports(room, ["b"], tmp_path)
    gj = json.loads(paths["placement.geojson"].read_text())
    assert gj["units"] == "m" and "north_deg" not in gj
    (cam,) = [f for f in gj["features"] if f["properties"]["kind"] == "camera"]
    assert cam["geometry"]["coordinates"] == [9.9, 5.9] and "bearing_deg" not in cam["properties"]
    assert ezdxf.readfile(paths["placement.dxf"]).header["$INSUNITS"] == 6


def test_cli_writes_both_files_and_says_so(tmp_path, capsys):
    out = tmp_path / "placement"
    code, stdout, err = run_cli(["export", "retail-store", "--cameras", "w1,w2", "-o", out], capsys)
    assert code == 0, err
    assert (out / "placement.dxf").exists() and (out / "placement.geojson").exists()
    assert "wrote" in stdout and "2 cameras" in stdout and "(m)" in stdout


@pytest.mark.parametrize(
    ("args", "start"),
    [
        (["--cameras", "w1,nope"], "error: --cameras: 'nope'"),
        (["--cameras", "w1,w1"], "error: --cameras: a mount is listed twice"),
    ],
)
def test_cli_bad_cameras_one_line_exit_2(tmp_path, capsys, args, start):
    code, _, err = run_cli(["export", "retail-store", *args, "-o", tmp_path / "x"], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(start)
    assert not (tmp_path / "x").exists()


def test_cli_output_that_is_a_file_is_refused(tmp_path, capsys):
    f = tmp_path / "file.txt"
    f.write_text("x")
    code, _, err = run_cli(["export", "retail-store", "-o", f], capsys)
    assert code == 2 and err.strip().splitlines() == [f"error: -o {f}: is a file, not a folder"]
