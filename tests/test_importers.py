"""occplan import: DXF floor plans, meshes and GeoJSON to occplan-room/1 (fixtures built in code)."""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path

import ezdxf
import numpy as np
import pytest
import shapely
import trimesh
from shapely.geometry import Point, Polygon, box

from occplan.cli import main
from occplan.errors import InputError, ParameterError
from occplan.model.importers import ImportOptions, import_room, room_toml, write_room
from occplan.model.room import load_room

W, D = 10.0, 8.0  # the test room, metres
FURN = [(2, 2), (3, 2), (3, 3), (2, 3)]  # a 1 x 1 closed occluder
WALL = ((5.0, 0.0), (5.0, 4.0))  # an open wall line from the south wall
PILLAR = (6.0, 4.0, 0.5)  # mesh pillar: centre x, y and side


def _load(doc: dict, tmp_path: Path, name: str = "room.toml"):
    out = tmp_path / name
    write_room(doc, out)
    return load_room(out)


def _import(path: Path, tmp_path: Path, **opts):
    return _load(import_room(path, ImportOptions(**opts)), tmp_path)


def run_cli(args: list[str], capsys) -> tuple[int, str, str]:
    try:
        main([str(a) for a in args])
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def _by_name(room, prefix: str):
    return [o for o in room.static_occluders if o.name.startswith(prefix)]


# ---------------------------------------------------------------------------------------------
# DXF fixtures
# ---------------------------------------------------------------------------------------------


def make_dxf(path: Path, *, insunits: int | None = 6, scale: float = 1.0, frame: bool = False):
    """Outline on OUTLINE, a closed occluder on FURN, an open wall on WALLS, $INSUNITS set."""
    doc = ezdxf.new("R2010")
    if insunits is not None:
        doc.header["$INSUNITS"] = insunits
    msp = doc.modelspace()

    def s(pts):
        return [(x * scale, y * scale) for x, y in pts]

    msp.add_lwpolyline(
        s([(0, 0), (W, 0), (W, D), (0, D)]), close=True, dxfattribs={"layer": "OUTLINE"}
    )
    msp.add_lwpolyline(s(FURN), close=True, dxfattribs={"layer": "FURN"})
    msp.add_line(*s(WALL), dxfattribs={"layer": "WALLS"})
    if frame:  # a title-block frame, larger than the room
        msp.add_lwpolyline(
            s([(-5, -5), (30, -5), (30, 20), (-5, 20)]), close=True, dxfattribs={"layer": "FRAME"}
        )
    doc.saveas(path)
    return path


def wall_area(thickness: float, scale: float = 1.0) -> float:
    """The buffered WALL (square caps, clipped at the outline it starts from)."""
    length = math.dist(*WALL) * scale
    return thickness * (length + thickness / 2)


def test_dxf_with_units_gives_floor_occluders_wall_and_corner_mounts(tmp_path):
    room = _import(make_dxf(tmp_path / "plan.dxf"), tmp_path)
    assert room.units == "m"
    assert room.outline.area == pytest.approx(W * D)
    furn = _by_name(room, "FURN")
    assert len(furn) == 1 and furn[0].polygon.area == pytest.approx(1.0)
    walls = _by_name(room, "WALLS wall")
    assert len(walls) == 1
    assert walls[0].polygon.area == pytest.approx(wall_area(0.15), rel=1e-6)
    assert walls[0].polygon.contains(Point(5.0, 2.0))
    # without --mount-spacing: one mount at each of the 4 corners, just inside, aimed at the
    # centroid of the free floor
    corners = [(0, 0), (W, 0), (W, D), (0, D)]
    assert len(room.mounts) == 4
    free = shapely.difference(
        box(0, 0, W, D), shapely.union_all([o.polygon for o in room.static_occluders])
    )
    c = free.centroid
    for m in room.mounts:
        assert min(math.dist(m.position, k) for k in corners) < 0.05
        assert room.outline.contains(Point(m.position))
        want = math.atan2(c.y - m.position[1], c.x - m.position[0])
        assert math.isclose(math.cos(m.heading - want), 1.0, abs_tol=1e-9)


def test_dxf_millimetres_from_header(tmp_path):
    room = _import(make_dxf(tmp_path / "mm.dxf", insunits=4, scale=1000.0), tmp_path)
    assert room.units == "mm"
    assert room.outline.area == pytest.approx(W * D * 1e6)
    (wall,) = _by_name(room, "WALLS wall")
    assert wall.polygon.area == pytest.approx(wall_area(150.0, 1000.0), rel=1e-6)  # 0.15 m
    # the physical defaults are converted: people 0.5 m across walking 0.3 m per step, one
    # person per 10 m² of free floor
    assert room.crowd.diameter == pytest.approx(500.0)
    assert room.target.speed == pytest.approx(300.0)
    assert room.camera_model.sigma_pos == pytest.approx(50.0)
    free_m2 = (room.free_floor.area) / 1e6
    assert room.crowd.count == round(free_m2 / 10)


def test_dxf_without_units_is_unitless_or_takes_units_option(tmp_path):
    path = make_dxf(tmp_path / "nounits.dxf", insunits=0)
    room = _import(path, tmp_path)
    assert room.units == "unit"
    assert (room.crowd.diameter, room.camera_model.sigma_pos) == (3.33, 1.0)  # the paper's sim
    (wall,) = _by_name(room, "WALLS wall")
    assert wall.polygon.area == pytest.approx(wall_area(0.01 * W), rel=1e-6)  # 1 % of the plan
    assert _import(path, tmp_path, units="ft").units == "ft"
    # --units also overrides a header that states other units
    assert _import(make_dxf(tmp_path / "m.dxf"), tmp_path, units="ft").units == "ft"


def test_dxf_r12_polylines_without_header_units_keep_their_layers(tmp_path):
    """R12 has no $INSUNITS and only old-style POLYLINEs, whose layers trimesh drops."""
    doc = ezdxf.new("R12")
    msp = doc.modelspace()
    msp.add_polyline2d(
        [(0, 0), (W, 0), (W, D), (0, D)], close=True, dxfattribs={"layer": "OUTLINE"}
    )
    msp.add_polyline2d(FURN, close=True, dxfattribs={"layer": "FURN"})
    msp.add_polyline2d([(6, 5), (7, 5), (7, 6), (6, 6)], close=True, dxfattribs={"layer": "OTHER"})
    path = tmp_path / "r12.dxf"
    doc.saveas(path)
    room = _import(path, tmp_path, occluder_layers=("FURN",))
    assert room.units == "unit"
    assert [o.name for o in room.static_occluders] == ["FURN 1"]
    assert room.static_occluders[0].polygon.area == pytest.approx(1.0)
    room = _import(path, tmp_path, outline_layer="OUTLINE")
    assert sorted(o.name for o in room.static_occluders) == ["FURN 1", "OTHER 1"]


def test_dxf_bulged_outline_circle_pillar_and_layers(tmp_path):
    doc = ezdxf.new("R2010")
    msp = doc.modelspace()
    # east wall bulges out into a half circle of radius D/2 (bulge 1 = 180 degrees)
    msp.add_lwpolyline(
        [(0, 0, 0, 0, 0), (W, 0, 0, 0, 1), (W, D, 0, 0, 0), (0, D, 0, 0, 0)],
        format="xyseb",
        close=True,
        dxfattribs={"layer": "OUTLINE"},
    )
    msp.add_circle((5, 5), 0.5, dxfattribs={"layer": "PILLARS"})
    msp.add_lwpolyline(FURN, close=True, dxfattribs={"layer": "FURN"})
    path = tmp_path / "bulge.dxf"
    doc.saveas(path)
    room = _import(path, tmp_path, outline_layer="OUTLINE", occluder_layers=("PILLARS",))
    assert room.outline.area == pytest.approx(W * D + math.pi * (D / 2) ** 2 / 2, rel=2e-3)
    (pillar,) = room.static_occluders
    assert pillar.name == "PILLARS 1"
    assert pillar.polygon.area == pytest.approx(math.pi * 0.25, rel=1e-2)


def test_dxf_outline_layer_skips_a_larger_frame(tmp_path):
    path = make_dxf(tmp_path / "frame.dxf", frame=True)
    assert _import(path, tmp_path).outline.area == pytest.approx(35 * 25)  # default: largest
    room = _import(path, tmp_path, outline_layer="OUTLINE")
    assert room.outline.area == pytest.approx(W * D)
    assert {o.name for o in room.static_occluders} == {"FURN 1", "WALLS wall 1"}
    room = _import(path, tmp_path, outline_layer="OUTLINE", occluder_layers=("FURN",))
    assert [o.name for o in room.static_occluders] == ["FURN 1"]
    with pytest.raises(InputError, match=r"no closed polyline on layer 'NOPE'.*FRAME"):
        import_room(path, ImportOptions(outline_layer="NOPE"))


def test_dxf_outline_drawn_as_lines_and_no_outline(tmp_path):
    doc = ezdxf.new("R2010")
    msp = doc.modelspace()
    pts = [(0, 0), (W, 0), (W, D), (0, D)]
    for a, b in zip(pts, pts[1:] + pts[:1], strict=True):
        msp.add_line(a, b, dxfattribs={"layer": "OUTLINE"})
    path = tmp_path / "lines.dxf"
    doc.saveas(path)
    room = _import(path, tmp_path)
    assert room.outline.area == pytest.approx(W * D)
    assert room.static_occluders == ()

    doc = ezdxf.new("R2010")
    doc.modelspace().add_line((0, 0), (W, 0))
    doc.modelspace().add_line((W, 0), (W, D))
    path = tmp_path / "open.dxf"
    doc.saveas(path)
    with pytest.raises(InputError, match=r"open\.dxf: no closed outline found"):
        import_room(path)


# ---------------------------------------------------------------------------------------------
# Meshes
# ---------------------------------------------------------------------------------------------


def box_room(scale: float = 1.0) -> trimesh.Trimesh:
    """A 10 x 8 room, 3 high: four solid 0.2-thick walls, a floor slab and a 0.5 x 0.5 pillar."""
    t, h = 0.2, 3.0
    px, py, ps = PILLAR
    parts = [
        trimesh.creation.box([W + 2 * t, t, h]).apply_translation([W / 2, -t / 2, h / 2]),
        trimesh.creation.box([W + 2 * t, t, h]).apply_translation([W / 2, D + t / 2, h / 2]),
        trimesh.creation.box([t, D, h]).apply_translation([-t / 2, D / 2, h / 2]),
        trimesh.creation.box([t, D, h]).apply_translation([W + t / 2, D / 2, h / 2]),
        trimesh.creation.box([ps, ps, h]).apply_translation([px, py, h / 2]),
        trimesh.creation.box([W, D, 0.1]).apply_translation([W / 2, D / 2, -0.05]),
    ]
    mesh = trimesh.util.concatenate(parts)
    mesh.apply_scale(scale)
    return mesh


def check_box_room(room, scale: float = 1.0) -> None:
    assert room.outline.area == pytest.approx(W * D * scale**2, rel=1e-6)
    assert room.outline.bounds == pytest.approx((0, 0, W * scale, D * scale), abs=1e-6 * scale)
    (pillar,) = room.static_occluders
    px, py, ps = PILLAR
    assert pillar.polygon.area == pytest.approx((ps * scale) ** 2, rel=1e-6)
    c = pillar.polygon.centroid
    assert (c.x, c.y) == pytest.approx((px * scale, py * scale), abs=1e-6 * scale)
    assert len(room.mounts) == 4


@pytest.mark.parametrize("ext", ["obj", "stl", "ply", "glb"])
def test_mesh_box_room_in_each_format(tmp_path, ext):
    mesh = box_room()
    if ext == "glb":  # glTF is Y-up: store it that way, as real files are
        mesh.apply_transform(trimesh.transformations.rotation_matrix(-math.pi / 2, [1, 0, 0]))
    path = tmp_path / f"room.{ext}"
    mesh.export(path)
    room = _import(path, tmp_path)
    assert room.units == "m"
    check_box_room(room)


def test_mesh_shell_outer_loop_is_floor(tmp_path):
    """A room volume (a scan-like shell): the outer loop is the floor, the pillar an occluder."""
    volume = trimesh.creation.box([W, D, 3.0]).apply_translation([W / 2, D / 2, 1.5])
    volume.invert()
    px, py, ps = PILLAR
    pillar = trimesh.creation.box([ps, ps, 3.0]).apply_translation([px, py, 1.5])
    path = tmp_path / "shell.stl"
    trimesh.util.concatenate([volume, pillar]).export(path)
    check_box_room(_import(path, tmp_path))


def test_mesh_height_is_in_metres_converted_to_mesh_units(tmp_path):
    path = tmp_path / "cm.obj"
    box_room(scale=100.0).export(path)
    room = _import(path, tmp_path, units="cm")  # cut at 150 cm
    assert room.units == "cm"
    check_box_room(room, scale=100.0)
    # the same mesh read as metres is 310 m tall: 1.5 m cuts through the 10 m floor slab
    with pytest.raises(
        InputError, match=r"cm\.obj: the mesh cross-section at height 400 m is empty"
    ):
        import_room(path, ImportOptions(height=400.0))


def test_mesh_cross_section_empty(tmp_path):
    path = tmp_path / "room.ply"
    box_room().export(path)
    with pytest.raises(
        InputError, match=r"room\.ply: the mesh cross-section at height 5 m is empty"
    ):
        import_room(path, ImportOptions(height=5.0))


# ---------------------------------------------------------------------------------------------
# GeoJSON and cleaning
# ---------------------------------------------------------------------------------------------


def feature(poly, role, name=None):
    props = {"role": role} | ({"name": name} if name else {})
    return {"type": "Feature", "properties": props, "geometry": shapely.geometry.mapping(poly)}


def write_geojson(path: Path, features, **extra) -> Path:
    path.write_text(json.dumps({"type": "FeatureCollection", "features": features} | extra))
    return path


def test_geojson_roles_names_and_cleaning(tmp_path):
    floor = Polygon([(0, 0), (W, 0), (W, D), (0, D)], holes=[[(8, 6), (9, 6), (9, 7), (8, 7)]])
    feats = [
        feature(floor, "floor"),
        feature(box(1, 1, 2, 2), "occluder", "shelf a"),
        feature(box(2, 1, 3, 2), "static_occluder", "shelf b"),  # touches shelf a: merged
        feature(box(-1, 4, 1, 5), "occluder", "desk"),  # half outside: clipped
        feature(box(5, 5, 7, 5.00001), "occluder", "sliver"),  # dropped
        feature(Polygon([(4, 2), (6, 4), (6, 2), (4, 4)]), "occluder", "bowtie"),  # repaired
    ]
    room = _import(write_geojson(tmp_path / "plan.geojson", feats), tmp_path)
    assert room.units == "m"
    assert room.outline.area == pytest.approx(W * D)  # the hole became an occluder
    got = {o.name: o.polygon.area for o in room.static_occluders}
    # the bowtie is repaired into its two triangles, which touch at a point only
    want = {"shelf a + shelf b": 2.0, "desk": 1.0, "bowtie (1)": 1.0, "bowtie (2)": 1.0}
    assert got == pytest.approx(want | {"hole 1": 1.0})
    for o in room.static_occluders:
        assert room.outline.buffer(1e-9).contains(o.polygon)


def test_geojson_floor_tiny_segments_simplified_and_units_member(tmp_path):
    pts = [(0, 0), (W, 0), (W, 1e-7), (W, D), (0, D)]  # a 1e-7 jog
    path = write_geojson(tmp_path / "t.geojson", [feature(Polygon(pts), "outline")], units="ft")
    room = _import(path, tmp_path)
    assert room.units == "ft"
    assert len(room.outline.exterior.coords) - 1 == 4


@pytest.mark.parametrize(
    ("spacing", "count"), [(2.0, 18), (3.0, 12), (5.0, 8)]
)  # ceil(perimeter 36 / S); spacing shrinks to 36 / count
def test_mount_spacing(tmp_path, spacing, count):
    path = write_geojson(tmp_path / "r.geojson", [feature(box(0, 0, W, D), "floor")])
    room = _import(path, tmp_path, mount_spacing=spacing, fov_deg=60.0)
    assert [m.id for m in room.mounts] == [f"m{i + 1}" for i in range(count)]
    assert room.camera_model.fov_deg == 60.0
    ring = room.outline.exterior
    along = np.array([ring.project(Point(m.position)) for m in room.mounts])
    gaps = np.diff(np.sort(along))
    assert gaps == pytest.approx(np.full(count - 1, 2 * (W + D) / count), abs=0.05)
    for m in room.mounts:
        assert 0 < ring.distance(Point(m.position)) < 0.05  # slightly inside
        assert room.outline.contains(Point(m.position))


def test_mounts_avoid_occluders_and_l_shape_corners(tmp_path):
    ell = Polygon([(0, 0), (10, 0), (10, 4), (4, 4), (4, 8), (0, 8)])
    feats = [feature(ell, "floor"), feature(box(9, 0, 10, 1), "occluder", "corner cabinet")]
    room = _import(write_geojson(tmp_path / "l.geojson", feats), tmp_path)
    assert room.outline.area == pytest.approx(ell.area)
    assert len(room.mounts) == 5  # 6 corners, one of them inside the cabinet
    for m in room.mounts:
        assert not room.static_occluders[0].polygon.contains(Point(m.position))


@pytest.mark.parametrize(
    ("features", "match"),
    [
        (
            [{"type": "Feature", "properties": {}, "geometry": None}],
            r"features\[0\]\.properties\.role: missing",
        ),
        ([feature(box(0, 0, 1, 1), "wall")], r"unknown role 'wall'"),
        ([feature(box(0, 0, 1, 1), "occluder")], r"no feature with role 'floor'"),
        (
            [feature(box(0, 0, 1, 1), "floor"), feature(box(3, 3, 4, 4), "floor")],
            r"2 separate polygons",
        ),
        ([feature(Point(0, 0), "floor")], r"features\[0\]\.geometry: expected a Polygon"),
        (
            [feature(box(0, 0, 1, 1), "floor"), feature(box(0, 0, 1, 1), "occluder")],
            r"cover the whole floor",
        ),
    ],
)
def test_geojson_bad_content(tmp_path, features, match):
    path = write_geojson(tmp_path / "bad.geojson", features)
    with pytest.raises(InputError, match=match):
        import_room(path)


def test_toml_writer_round_trips_names(tmp_path):
    path = write_geojson(tmp_path / "r.geojson", [feature(box(0, 0, W, D), "floor")])
    name = 'Gate "B12" \\ lounge — Zürich\tnorth'
    doc = import_room(path, ImportOptions(name=name))
    room = _load(doc, tmp_path)
    assert room.name == name
    assert room.outline.equals(Polygon(doc["floor"]["outline"]))
    assert room_toml(doc).startswith('format = "occplan-room/1"')


# ---------------------------------------------------------------------------------------------
# The command line: exit codes and one-line errors for broken files
# ---------------------------------------------------------------------------------------------


def test_cli_import_writes_a_loadable_room(tmp_path, capsys):
    out = tmp_path / "out.toml"
    code, stdout, err = run_cli(
        [
            "import",
            make_dxf(tmp_path / "plan.dxf"),
            "-o",
            out,
            "--mount-spacing",
            "4",
            "--name",
            "Office",
        ],
        capsys,
    )
    assert code == 0, err
    assert "wrote" in stdout and "mount" in stdout
    room = load_room(out)
    assert room.name == "Office" and room.units == "m"
    assert len(room.mounts) >= 8
    assert out.read_text().startswith("# Imported by `occplan import plan.dxf")


def _valid_file(tmp_path: Path, ext: str) -> Path:
    if ext == "dxf":
        return make_dxf(tmp_path / "ok.dxf")
    if ext == "geojson":
        return write_geojson(tmp_path / "ok.geojson", [feature(box(0, 0, W, D), "floor")])
    path = tmp_path / f"ok.{ext}"
    box_room().export(path)
    return path


@pytest.mark.parametrize("ext", ["dxf", "obj", "stl", "ply", "glb", "geojson"])
@pytest.mark.parametrize("how", ["random", "truncated"])
def test_cli_corrupt_files_exit_2_with_one_line(tmp_path, capsys, ext, how):
    good = _valid_file(tmp_path, ext).read_bytes()
    rng = np.random.default_rng(7)
    data = (
        rng.integers(0, 256, 3000, dtype=np.uint8).tobytes()
        if how == "random"
        else good[: len(good) // 4]
    )
    bad = tmp_path / f"broken.{ext}"
    bad.write_bytes(data)
    code, stdout, err = run_cli(["import", bad, "-o", tmp_path / "x.toml"], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and "broken." in lines[0]
    assert "Traceback" not in err
    assert not (tmp_path / "x.toml").exists()


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["nothere.dxf"], "file not found"),
        (["plan.pdf"], "unsupported file type '.pdf'"),
        (["ok.geojson", "--units", "furlong"], "unknown units 'furlong'"),
        (["ok.geojson", "--fov", "200"], r"--fov: must be in \(0, 180\)"),
        (["ok.geojson", "--mount-spacing", "-1"], "--mount-spacing: must be a positive"),
        (["ok.dxf", "--wall-thickness", "0"], "--wall-thickness: must be positive"),
        (["ok.stl", "--up", "x"], "--up: expected z, y or auto"),
        (["ok.dxf", "--camera-height", "-3"], "--camera-height: must be a positive"),
        (["ok.stl", "--camera-height", "nan"], "--camera-height: must be a positive"),
        (["ok.geojson", "--occluder-height", "1"], "--occluder-height: needs a camera height"),
        (
            ["ok.geojson", "--camera-height", "3", "--occluder-height", "0"],
            "--occluder-height: must be a positive",
        ),
    ],
)
def test_cli_bad_arguments_exit_2(tmp_path, capsys, args, match):
    for ext in ("dxf", "stl", "geojson"):
        _valid_file(tmp_path, ext)
    (tmp_path / "plan.pdf").write_bytes(b"%PDF-1.4")
    args = [str(tmp_path / args[0]), *args[1:]]
    code, _, err = run_cli(["import", *args, "-o", tmp_path / "x.toml"], capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1
    assert re.search(match, err), err


@pytest.mark.parametrize(
    ("units", "side", "sigma_v"),
    [("unit", 100.0, 8.0), ("m", 20.0, 1.6), ("cm", 2000.0, 160.0), ("ft", 60.0, 4.8)],
)
def test_imported_sensor_prior_sigma_v_scales_with_the_room(tmp_path, units, side, sigma_v):
    """The sensors' σ_v written by `occplan import` is 8% of the room's size (√ floor area): the
    paper's 8 in its 100 x 100 room, 1.6 m in a 20 m square, the same room in cm 160 (not 8 cm,
    nor 8 m in a metre room)."""
    path = write_geojson(
        tmp_path / "sq.geojson", [feature(box(0, 0, side, side), "floor")], units=units
    )
    room = _import(path, tmp_path)
    sensors = [p for p in room.costs.prior_modes if p.mode == "sensors"]
    assert [p.spec.sigma_v for p in sensors] == [pytest.approx(sigma_v)]
    assert sensors[0].spec.sigma_v == pytest.approx(0.08 * math.sqrt(room.outline.area), rel=0.05)


# ---------------------------------------------------------------------------------------------
# Heights (issue 13): --camera-height gives a 2.5-D room; the files' own heights are kept
# ---------------------------------------------------------------------------------------------


def make_extruded_dxf(path: Path, *, thickness: bool = True, scale: float = 1.0, insunits=6):
    """make_dxf's room with a 1.1-high FURN polyline, a 0.6-radius pillar circle 2.5 high,
    a 1.2-high partition line and the WALLS line without thickness (a wall)."""
    doc = ezdxf.new("R2010")
    doc.header["$INSUNITS"] = insunits
    msp = doc.modelspace()

    def s(pts):
        return [(x * scale, y * scale) for x, y in pts]

    def t(h):
        return {"thickness": h * scale} if thickness else {}

    msp.add_lwpolyline(
        s([(0, 0), (W, 0), (W, D), (0, D)]), close=True, dxfattribs={"layer": "OUTLINE"}
    )
    msp.add_lwpolyline(s(FURN), close=True, dxfattribs={"layer": "FURN"} | t(1.1))
    msp.add_circle((7.5 * scale, 6.0 * scale), 0.6 * scale, dxfattribs={"layer": "COL"} | t(2.5))
    msp.add_line(*s(WALL), dxfattribs={"layer": "WALLS"})
    msp.add_line(*s([(0.0, 6.0), (3.0, 6.0)]), dxfattribs={"layer": "PART"} | t(1.2))
    doc.saveas(path)
    return path


def _heights(room) -> dict[str, float | None]:
    return {o.name: o.height for o in room.static_occluders}


def _no_height_keys(doc: dict) -> None:
    text = room_toml(doc)
    assert "height" not in text and "tilt_deg" not in text


def test_dxf_thickness_gives_occluder_heights_with_a_camera_height(tmp_path):
    path = make_extruded_dxf(tmp_path / "plan.dxf")
    room = _import(path, tmp_path, camera_height=3.0)
    assert not room.is_2d
    assert room.camera_model.height == pytest.approx(3.0)
    assert room.crowd.height == pytest.approx(1.75)
    assert room.target.height == pytest.approx(1.75)
    assert 0 < room.camera_model.tilt_deg < 45
    h = _heights(room)
    assert h["FURN 1"] == pytest.approx(1.1)
    assert h["COL 1"] == pytest.approx(2.5)
    assert h["PART wall 2"] == pytest.approx(1.2)
    assert h["WALLS wall 1"] is None  # no thickness: floor to ceiling


def test_dxf_heights_in_millimetres_and_the_occluder_height_option(tmp_path):
    path = make_extruded_dxf(tmp_path / "mm.dxf", scale=1000.0, insunits=4)
    room = _import(path, tmp_path, camera_height=3.0)
    assert room.units == "mm"
    assert room.camera_model.height == pytest.approx(3000.0)
    assert room.crowd.height == pytest.approx(1750.0)
    assert _heights(room)["FURN 1"] == pytest.approx(1100.0)
    # without thickness: closed shapes take --occluder-height (metres), lines stay walls
    plain = make_extruded_dxf(tmp_path / "plain.dxf", thickness=False)
    h = _heights(_import(plain, tmp_path, camera_height=3.0, occluder_height=0.9))
    assert h["FURN 1"] == pytest.approx(0.9) and h["COL 1"] == pytest.approx(0.9)
    assert h["PART wall 2"] is None and h["WALLS wall 1"] is None
    assert set(_heights(_import(plain, tmp_path, camera_height=3.0)).values()) == {None}


def test_without_a_camera_height_the_import_is_the_2d_room(tmp_path):
    """The drawing's thickness is not used without a camera height: the same document as the
    drawing without thickness, with no height key at all."""
    with_t = import_room(make_extruded_dxf(tmp_path / "a.dxf"))
    without = import_room(make_extruded_dxf(tmp_path / "a.dxf", thickness=False))
    _no_height_keys(with_t)
    assert room_toml(with_t) == room_toml(without)
    assert _load(with_t, tmp_path).is_2d
    mesh = tmp_path / "m.stl"
    height_room().export(mesh)
    doc = import_room(mesh, ImportOptions(height=0.5))
    _no_height_keys(doc)
    assert _load(doc, tmp_path).is_2d


def height_room() -> trimesh.Trimesh:
    """A 10 x 8 room, walls 3 high (no floor slab): a 1 m counter, a 2 m gondola and a pillar
    to the top of the walls."""
    t, h = 0.2, 3.0
    parts = [
        trimesh.creation.box([W + 2 * t, t, h]).apply_translation([W / 2, -t / 2, h / 2]),
        trimesh.creation.box([W + 2 * t, t, h]).apply_translation([W / 2, D + t / 2, h / 2]),
        trimesh.creation.box([t, D, h]).apply_translation([-t / 2, D / 2, h / 2]),
        trimesh.creation.box([t, D, h]).apply_translation([W + t / 2, D / 2, h / 2]),
        trimesh.creation.box([2.0, 0.8, 1.0]).apply_translation([2.0, 2.0, 0.5]),
        trimesh.creation.box([0.6, 4.0, 2.0]).apply_translation([5.0, 4.0, 1.0]),
        trimesh.creation.box([0.5, 0.5, h]).apply_translation([8.0, 6.0, h / 2]),
    ]
    return trimesh.util.concatenate(parts)


def test_mesh_obstacles_keep_their_heights_and_ceiling_height_ones_are_walls(tmp_path):
    path = tmp_path / "room.obj"
    height_room().export(path)
    room = _import(path, tmp_path, camera_height=2.8, height=0.5)
    assert not room.is_2d and room.camera_model.height == pytest.approx(2.8)
    by_x = sorted(room.static_occluders, key=lambda o: o.polygon.centroid.x)
    assert [o.polygon.area for o in by_x] == pytest.approx([1.6, 2.4, 0.25], rel=1e-6)
    assert by_x[0].height == pytest.approx(1.0)
    assert by_x[1].height == pytest.approx(2.0)
    assert by_x[2].height is None  # reaches the top of the mesh: a wall
    # the default cut (1.5 m) misses the counter; the gondola keeps its 2 m
    room = _import(path, tmp_path, camera_height=2.8)
    assert sorted(o.height or math.inf for o in room.static_occluders) == pytest.approx(
        [2.0, math.inf]
    )


def test_geojson_height_property(tmp_path):
    feats = [
        feature(box(0, 0, W, D), "floor"),
        feature(box(1, 1, 2, 2), "occluder", "counter")
        | {"properties": {"role": "occluder", "name": "counter", "height": 0.9}},
        feature(box(5, 5, 6, 6), "occluder", "cabinet"),
    ]
    path = write_geojson(tmp_path / "p.geojson", feats)
    h = _heights(_import(path, tmp_path, camera_height=3.0))
    assert h == {"counter": pytest.approx(0.9), "cabinet": None}
    h = _heights(_import(path, tmp_path, camera_height=3.0, occluder_height=1.5))
    assert h == {"counter": pytest.approx(0.9), "cabinet": pytest.approx(1.5)}
    _no_height_keys(import_room(path))
    feats[1]["properties"]["height"] = "tall"
    with pytest.raises(InputError, match=r"features\[1\]\.properties\.height: must be a positive"):
        import_room(write_geojson(tmp_path / "bad.geojson", feats))


@pytest.mark.parametrize(
    ("opts", "field"),
    [
        ({"camera_height": 0.0}, "camera_height"),
        ({"camera_height": math.inf}, "camera_height"),
        ({"occluder_height": 1.0}, "occluder_height"),
        ({"camera_height": 3.0, "occluder_height": -1.0}, "occluder_height"),
    ],
)
def test_bad_height_options_name_the_field(tmp_path, opts, field):
    path = write_geojson(tmp_path / "p.geojson", [feature(box(0, 0, W, D), "floor")])
    with pytest.raises(ParameterError) as info:
        import_room(path, ImportOptions(**opts))
    assert info.value.parameter == field


def test_cli_import_with_camera_height_writes_a_25d_room(tmp_path, capsys):
    out = tmp_path / "out.toml"
    path = make_extruded_dxf(tmp_path / "plan.dxf")
    code, _, err = run_cli(["import", path, "-o", out, "--camera-height", "3"], capsys)
    assert code == 0, err
    room = load_room(out)
    assert not room.is_2d and _heights(room)["FURN 1"] == pytest.approx(1.1)
    assert "--camera-height 3" in out.read_text().splitlines()[0]


# ---------------------------------------------------------------------------------------------
# An engineer's drawing: millimetres, site coordinates, A-WALL / A-FURN layers (issue 15)
# ---------------------------------------------------------------------------------------------

LOBBY_X0 = 125_000.0  # mm: the lobby's west wall in site coordinates
LOBBY_W, LOBBY_D = 12_000.0, 9_000.0  # mm


def make_lobby_dxf(path: Path) -> Path:
    """A 12 m x 9 m lobby drawn in mm ($INSUNITS = 4) at x = 125,000 mm, walls on A-WALL and a
    desk on A-FURN (and a title-block frame on another layer)."""
    doc = ezdxf.new("R2010")
    doc.header["$INSUNITS"] = 4
    msp = doc.modelspace()
    x0, y0 = LOBBY_X0, 40_000.0
    msp.add_lwpolyline(
        [(x0, y0), (x0 + LOBBY_W, y0), (x0 + LOBBY_W, y0 + LOBBY_D), (x0, y0 + LOBBY_D)],
        close=True,
        dxfattribs={"layer": "A-WALL"},
    )
    desk = [(x0 + 5000, y0 + 4000), (x0 + 7000, y0 + 4000), (x0 + 7000, y0 + 5000)]
    msp.add_lwpolyline([*desk, (x0 + 5000, y0 + 5000)], close=True, dxfattribs={"layer": "A-FURN"})
    msp.add_lwpolyline(
        [(0, 0), (300_000, 0), (300_000, 200_000), (0, 200_000)],
        close=True,
        dxfattribs={"layer": "TITLE"},
    )
    doc.saveas(path)
    return path


def _lobby_args(tmp_path: Path, spacing: str) -> list:
    dxf = make_lobby_dxf(tmp_path / "lobby.dxf")
    return [
        "import", dxf, "--outline-layer", "A-WALL", "--occluder-layer", "A-FURN",
        "--mount-spacing", spacing, "-o", tmp_path / "lobby.toml",
    ]  # fmt: skip


@pytest.mark.parametrize("spacing", ["3m", "3000mm", "300cm", "3000"])
def test_lobby_in_mm_with_a_spacing_in_metres(tmp_path, capsys, spacing):
    code, out, err = run_cli(_lobby_args(tmp_path, spacing), capsys)
    assert code == 0, err
    room = load_room(tmp_path / "lobby.toml")
    assert room.units == "mm"
    # the drawing's coordinates are kept: the outline at x = 125,000 mm, not shifted to 0
    xs, ys = np.asarray(room.outline.exterior.coords).T
    assert xs.min() == pytest.approx(LOBBY_X0) and xs.max() == pytest.approx(LOBBY_X0 + LOBBY_W)
    pos = np.array([m.position for m in room.mounts])
    ring = room.outline.exterior
    along = np.sort([ring.project(shapely.Point(p)) for p in pos])
    gaps = np.diff(np.append(along, along[0] + ring.length))
    perimeter = 2 * (LOBBY_W + LOBBY_D)  # 42 m: 14 mounts 3 m apart
    assert len(room.mounts) == round(perimeter / 3000)
    assert gaps == pytest.approx(3000.0, abs=25.0)  # mounts sit ~10 mm inside the walls
    assert "every 3000 mm" in out or "every 3e+03 mm" in out
    if spacing == "3000":
        assert "bare --mount-spacing is read in the room's units, mm" in out
    text = (tmp_path / "lobby.toml").read_text()
    assert "Coordinates: the drawing's own coordinates and units" in text


def test_lobby_spacing_of_3_is_3_mm_and_refused(tmp_path, capsys):
    code, out, err = run_cli(_lobby_args(tmp_path, "3"), capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "--mount-spacing" in lines[0] and "2000" in lines[0]
    assert "3 mm" in lines[0] and "Traceback" not in err
    assert not (tmp_path / "lobby.toml").exists()


def test_too_many_mounts_names_the_parameter_below_the_cli(tmp_path):
    dxf = make_lobby_dxf(tmp_path / "lobby.dxf")
    opts = ImportOptions(outline_layer="A-WALL", occluder_layers=("A-FURN",), mount_spacing=3)
    with pytest.raises(ParameterError) as info:
        import_room(dxf, opts)
    assert info.value.parameter == "mount_spacing"
    doc = import_room(dxf, dataclasses.replace(opts, mount_spacing="3m"))
    assert len(doc["mounts"]) == 14


@pytest.mark.parametrize(
    ("args", "flag"),
    [
        (["--mount-spacing", "3 furlongs"], "--mount-spacing"),
        (["--mount-spacing", "m3"], "--mount-spacing"),
        (["--wall-thickness", "thick"], "--wall-thickness"),
        (["--camera-height", "3 metres"], "--camera-height"),
        (["--camera-height", "3m", "--occluder-height", "tall"], "--occluder-height"),
        (["--height", "1.5yd"], "--height"),
    ],
)
def test_bad_lengths_are_one_line_naming_the_option(tmp_path, capsys, args, flag):
    dxf = make_lobby_dxf(tmp_path / "lobby.dxf")
    code, _, err = run_cli(["import", dxf, *args, "-o", tmp_path / "x.toml"], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {flag}: ") and "length" in lines[0]
    assert not (tmp_path / "x.toml").exists()


def test_lengths_with_units_for_heights_and_walls(tmp_path, capsys):
    path = make_extruded_dxf(tmp_path / "h.dxf")
    a = import_room(path, ImportOptions(camera_height=3.0, wall_thickness=0.2))
    code, _, err = run_cli(
        ["import", path, "--camera-height", "300cm", "--wall-thickness", "20cm",
         "-o", tmp_path / "b.toml"],
        capsys,
    )  # fmt: skip
    assert code == 0, err
    b = load_room(tmp_path / "b.toml")
    assert b.camera_model.height == pytest.approx(a["camera_model"]["height"])
    assert b.free_floor.area == pytest.approx(_load(a, tmp_path).free_floor.area)


def test_length_units_feet_and_inches():
    from occplan.model.importers import room_length

    assert room_length("10ft", "mount_spacing", "mm") == pytest.approx(3048.0)
    assert room_length("120in", "mount_spacing", "m") == pytest.approx(3.048)
    assert room_length("3", "mount_spacing", "ft") == 3.0  # a bare number: the room's units
    with pytest.raises(ParameterError, match="states no units"):
        room_length("3m", "mount_spacing", "unit")
