"""Reliability of room input: generated valid rooms load and give regions that tile the free floor
(and agree with an exact line-of-sight oracle); generated invalid rooms give the documented one-line
error through `occplan validate` with exit code 2; random bytes and corrupted sample rooms, DXF and
mesh files never produce anything but an OccplanError; very large rooms load.

Rooms are generated from a hypothesis-drawn seed (numpy Generator) and a family: star-shaped
polygons, unions of grid boxes (rectilinear, collinear edges, reflex corners) and buffered random
points (many vertices, rounded walls), at scales from 1 cm to 1 km and offsets of up to 10^4 room
sizes (a room in site coordinates).
"""

from __future__ import annotations

import copy
import functools
import io
import json
import math
import os
import tempfile
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import shapely
import shapely.affinity
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, Polygon, box
from typer.testing import CliRunner

from occplan.cli import app
from occplan.errors import OccplanError, RoomError
from occplan.model.camera import Cameras, in_field_of_view
from occplan.model.room import load_room, room_from_dict
from occplan.model.visibility import build_visibility

ROOMS = Path(__file__).resolve().parent.parent / "rooms"
SAMPLE_ROOMS = sorted(ROOMS.glob("*.toml"))
FUZZ = int(os.environ.get("OCCPLAN_FUZZ_SCALE", "1"))  # x examples of every property test
FAMILIES = ("star", "boxes", "blobs")
SCALES = (0.01, 1.0, 37.0, 1000.0)
OFFSETS = (0.0, 10.0, 1e4)  # in room sizes


# ---------------------------------------------------------------------------------------------
# Generated valid rooms
# ---------------------------------------------------------------------------------------------


def _outline(family: str, rng: np.random.Generator) -> Polygon:
    """A simple polygon of size about 1 around the origin."""
    if family == "star":
        n = int(rng.integers(3, 25))
        ang = (np.arange(n) + rng.uniform(-0.2, 0.2, n)) * (2 * math.pi / n)
        r = rng.uniform(0.3, 1.0, n)
        return Polygon(np.column_stack([r * np.cos(ang), r * np.sin(ang)]))
    if family == "boxes":  # grid boxes, each overlapping the first: connected, rectilinear
        first = box(-2, -2, 2, 2)
        parts = [first]
        for _ in range(int(rng.integers(1, 5))):
            x0, y0 = rng.integers(-5, 2, 2)
            w, h = rng.integers(2, 6, 2)
            b = box(x0, y0, x0 + w, y0 + h)
            if b.intersection(first).area > 0:
                parts.append(b)
        u = shapely.union_all(parts)
        return shapely.affinity.scale(Polygon(u.exterior), 0.2, 0.2, origin=(0, 0))
    pts = rng.uniform(-0.6, 0.6, (int(rng.integers(2, 7)), 2))
    pts[0] = 0.0
    blob = shapely.union_all(
        [Point(p).buffer(0.35, quad_segs=int(rng.integers(2, 6))) for p in pts]
    )
    blob = max(shapely.get_parts(blob), key=lambda g: g.area)
    return Polygon(blob.exterior)


def _interior_point(region: shapely.Geometry, rng: np.random.Generator) -> np.ndarray | None:
    minx, miny, maxx, maxy = region.bounds
    for _ in range(50):
        p = rng.uniform([minx, miny], [maxx, maxy])
        if region.contains(Point(p)):
            return p
    return None


def random_room(family: str, seed: int, scale: float, offset: float) -> dict[str, Any]:
    """A valid occplan-room/1 document: outline, 0-5 occluders strictly inside it, 1-6 mounts on
    the outline (corners, reflex corners, edges), inside the free floor or on an occluder's corner."""
    rng = np.random.default_rng(seed)
    outline = _outline(family, rng)
    assert outline.is_valid and outline.area > 0
    size = math.sqrt(outline.area)
    inner = outline.buffer(-0.01 * size)
    occluders: list[tuple[dict, Polygon]] = []
    for i in range(int(rng.integers(0, 6))):
        c = _interior_point(inner, rng)
        if c is None:
            break
        s = size * rng.uniform(0.02, 0.15)
        kind = rng.choice(["box", "tri", "pillar", "rotated"])
        if kind == "pillar":
            d = {"name": f"pillar {i}", "center": c.tolist(), "radius": s / 2}
            poly = Point(c).buffer(s / 2, quad_segs=8)
        else:
            if kind == "tri":
                a = rng.uniform(0, 2 * math.pi) + np.array([0, 2.1, 4.2])
                ring = c + s * np.column_stack([np.cos(a), np.sin(a)])
            else:
                w, h = s, s * rng.uniform(0.1, 1.0)
                ring = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) / 2
                if kind == "rotated":
                    t = rng.uniform(0, math.pi)
                    ring = ring @ np.array(
                        [[math.cos(t), math.sin(t)], [-math.sin(t), math.cos(t)]]
                    )
                ring = ring + c
            d = {"name": f"occluder {i}", "polygon": ring.tolist()}
            poly = Polygon(ring)
        if inner.contains(poly):
            occluders.append((d, poly))
    occ_union = shapely.union_all([p for _, p in occluders]) if occluders else Polygon()
    free = outline.difference(occ_union)
    verts = np.asarray(outline.exterior.coords)[:-1]
    mounts = []
    for j in range(int(rng.integers(1, 7))):
        kind = rng.choice(["corner", "edge", "inside", "occluder-corner"], p=[0.35, 0.3, 0.25, 0.1])
        pos = None
        if kind == "corner":
            pos = verts[rng.integers(len(verts))]
        elif kind == "edge":
            k = rng.integers(len(verts))
            t = rng.uniform(0.05, 0.95)
            pos = verts[k] + t * (verts[(k + 1) % len(verts)] - verts[k])
        elif kind == "occluder-corner":
            polys = [p for d, p in occluders if "polygon" in d]
            if polys:
                cands = np.asarray(polys[rng.integers(len(polys))].exterior.coords)[:-1]
                cands = [q for q in cands if not occ_union.buffer(-1e-6 * size).contains(Point(q))]
                cands = [q for q in cands if outline.buffer(-1e-6 * size).contains(Point(q))]
                if cands:
                    pos = cands[rng.integers(len(cands))]
        if pos is None:
            pos = _interior_point(free, rng)
        if pos is None:
            continue
        m: dict[str, Any] = {"id": f"m{j}", "position": np.asarray(pos, float).tolist()}
        if rng.random() < 0.5:
            target = _interior_point(free, rng)
            if target is None or np.hypot(*(target - pos)) < 1e-3 * size:
                target = np.asarray(free.centroid.coords[0])
            if np.hypot(*(target - pos)) < 1e-3 * size:
                target = np.asarray(pos) + size
            m["aim_at"] = np.asarray(target, float).tolist()
        else:
            m["heading_deg"] = float(rng.uniform(-180, 180))
        if rng.random() < 0.5:
            m["fov_deg"] = float(rng.uniform(5, 175))
        if rng.random() < 0.2:
            m["max_range"] = float(rng.uniform(0.2, 1.5) * size)
        mounts.append(m)
    if not mounts:
        mounts = [{"id": "m0", "position": verts[0].tolist(), "heading_deg": 0.0}]

    def place(xy: Any) -> list:
        a = np.asarray(xy, dtype=float) * scale + offset * scale
        return a.tolist()

    doc: dict[str, Any] = {
        "format": "occplan-room/1",
        "name": f"{family} {seed}",
        "floor": {"outline": [place(v) for v in verts]},
        "static_occluders": [],
        "mounts": [],
    }
    for d, _ in occluders:
        d = dict(d)
        if "polygon" in d:
            d["polygon"] = [place(v) for v in d["polygon"]]
        else:
            d["center"], d["radius"] = place(d["center"]), d["radius"] * scale
        doc["static_occluders"].append(d)
    for m in mounts:
        m = dict(m)
        m["position"] = place(m["position"])
        if "aim_at" in m:
            m["aim_at"] = place(m["aim_at"])
        if "max_range" in m:
            m["max_range"] *= scale
        doc["mounts"].append(m)
    return doc


room_docs = st.builds(
    random_room,
    st.sampled_from(FAMILIES),
    st.integers(0, 2**32 - 1),
    st.sampled_from(SCALES),
    st.sampled_from(OFFSETS),
)


def _size(room) -> float:
    minx, miny, maxx, maxy = room.outline.bounds
    return math.hypot(maxx - minx, maxy - miny)


def _line_of_sight(free: shapely.Geometry, cameras: Cameras, pts: np.ndarray, tol: float):
    """Exact oracle: in the FOV and range, and the segment camera -> point stays on the free floor
    (grown by `tol`, so segments from a camera on a wall count)."""
    ok = in_field_of_view(cameras, pts)
    li, ci = np.nonzero(ok)
    segs = shapely.linestrings(np.stack([cameras.positions[ci], pts[li]], axis=1))
    ok[li, ci] = shapely.covers(free.buffer(tol), segs)
    return ok


def check_regions_and_query(doc: dict) -> None:
    """The room loads; its regions tile the free floor; `sees` and `region_of` agree with the
    line-of-sight oracle."""
    room = room_from_dict(doc, source="generated.json")
    free = room.free_floor
    assert free.area > 0
    cams = Cameras.from_mounts(room.mounts)
    vis = build_visibility(room, cams)
    regions = vis.regions
    polys = np.array([r.polygon for r in regions], dtype=object)
    area = sum(r.area for r in regions)
    assert area == pytest.approx(free.area, rel=1e-8)
    # Every point of the bounding box away from region edges lies in exactly one region if it is
    # on the free floor, in none otherwise. (Predicates only: GEOS's floating-point overlay can
    # return wildly wrong results for the nearly coincident edges neighbouring regions share,
    # locationtech/jts#1000, libgeos/geos#1344, so a test must not rely on it.)
    s = _size(room)
    rng = np.random.default_rng(1)
    minx, miny, maxx, maxy = room.outline.bounds
    probe = rng.uniform(
        [minx - 0.01 * s, miny - 0.01 * s], [maxx + 0.01 * s, maxy + 0.01 * s], (2000, 2)
    )
    pp = shapely.points(probe)
    edges = shapely.boundary(polys)
    near = np.array([shapely.distance(e, pp) <= 1e-7 * s for e in edges]).any(axis=0)
    near |= shapely.distance(free.boundary, pp) <= 1e-7 * s
    count = np.sum([shapely.contains_xy(p, *probe.T) for p in polys], axis=0)
    on_free = shapely.contains_xy(free, *probe.T)
    np.testing.assert_array_equal(count[~near], on_free[~near].astype(int))
    for r in regions:
        assert all(0 <= c < len(cams) for c in r.cameras)
        assert list(r.cameras) == sorted(set(r.cameras))

    # The point query and the region labels agree with an exact line-of-sight oracle at random
    # points of the free floor that are not within a rounding distance of a visibility edge (the
    # oracle gives the same answer at the point and at 4 points 1e-6 room sizes around it).
    rng = np.random.default_rng(0)
    pts = rng.uniform([minx, miny], [maxx, maxy], (300, 2))
    pts = pts[shapely.contains_xy(free, *pts.T)]
    pts = pts[shapely.distance(free.boundary, shapely.points(pts)) > 1e-5 * s]
    if not len(pts):
        return
    d = 1e-6 * s
    answers = [
        _line_of_sight(free, cams, pts + off, 1e-9 * s)
        for off in ([0, 0], [d, 0], [-d, 0], [0, d], [0, -d])
    ]
    clear = np.all([np.all(x == answers[0], axis=1) for x in answers[1:]], axis=0)
    pts, truth = pts[clear], answers[0][clear]
    np.testing.assert_array_equal(vis.sees(pts), truth)
    # Regions clip to a polygon of the range disk (visibility.RANGE_QUAD_SEGS), the query uses
    # the exact disk: region labels are checked away from range circles.
    dist = np.hypot(*(pts[:, None, :] - cams.positions[None, :, :]).transpose(2, 0, 1))
    near_range = (np.abs(dist - cams.max_range) <= 1e-3 * cams.max_range).any(axis=1)
    pts, truth = pts[~near_range], truth[~near_range]
    rid = vis.region_of(pts)
    assert (rid >= 0).all()
    for k, row in zip(rid, truth, strict=True):
        assert regions[k].cameras == tuple(np.flatnonzero(row))


# The default suite runs a fixed set of examples (derandomize: the same rooms on every run, so CI
# does not flake on a newly found case); `-m slow` explores new rooms.
_HC = [HealthCheck.too_slow, HealthCheck.data_too_large]


@settings(max_examples=15 * FUZZ, deadline=None, derandomize=True, suppress_health_check=_HC)
@given(room_docs)
def test_generated_rooms_load_and_regions_tile_the_free_floor(doc: dict) -> None:
    check_regions_and_query(doc)


@pytest.mark.slow
@settings(max_examples=400 * FUZZ, deadline=None, suppress_health_check=_HC)
@given(room_docs)
def test_generated_rooms_regions_explore(doc: dict) -> None:
    check_regions_and_query(doc)


# Regressions for GEOS's floating-point overlay (locationtech/jts#1000, libgeos/geos#1344), which
# visibility.py now avoids: snap-rounded overlays in coordinates local to the apex / the floor.


def test_regions_when_the_overlay_misplaces_a_piece() -> None:
    """Found by the property test: a 37 m room at 370 m from the origin; GEOS says piece ∩ v is
    a third of the piece where they only share edges, so the regions cover 6% more than the
    free floor and two regions (one with camera 0, one without) are the same polygon."""
    check_regions_and_query(random_room("star", 5304, 37.0, 10.0))


def test_wall_camera_when_the_overlay_drops_its_view() -> None:
    """Found by the property test: a camera on a wall (5e-18 room sizes from it) sees nothing:
    GEOS says the FOV wedge minus the shadow of the far wall (which shares that wall's edge with
    the wedge) is empty; translated to the camera the same difference is the whole wedge."""
    check_regions_and_query(random_room("star", 8, 0.01, 0.0))


@settings(max_examples=10 * FUZZ, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(room_docs)
def test_generated_rooms_validate_from_toml_and_json(doc: dict) -> None:
    from occplan.model.importers import room_toml

    with tempfile.TemporaryDirectory() as tmp:
        j = Path(tmp) / "room.json"
        t = Path(tmp) / "room.toml"
        j.write_text(json.dumps(doc))
        t.write_text(room_toml(doc))
        result = CliRunner().invoke(app, ["validate", str(j), str(t)])
        assert result.exit_code == 0, result.output
        assert result.stdout.count("OK ") == 2
        assert load_room(j).content_hash == load_room(t).content_hash


# ---------------------------------------------------------------------------------------------
# Generated invalid rooms: each mutation, its field path and the words of its documented reason
# ---------------------------------------------------------------------------------------------


def _mutations(doc: dict, rng: np.random.Generator) -> list[tuple[str, dict, str, str]]:
    """(name, mutated document, field path, reason words) for every way to break `doc`."""
    out = []
    n_m = len(doc["mounts"])
    i = int(rng.integers(n_m))
    occ = doc["static_occluders"]
    outline = doc["floor"]["outline"]
    xs = [p[0] for p in outline]
    width = max(xs) - min(xs)

    def mutate(name: str, field: str, reason: str, fn) -> None:
        d = copy.deepcopy(doc)
        fn(d)
        out.append((name, d, field, reason))

    # a required key dropped
    for key in ("format", "name", "floor", "mounts"):
        mutate(f"drop-{key}", key, "missing required key", lambda d, k=key: d.pop(k))
    mutate(
        "drop-outline",
        "floor.outline",
        "missing required key",
        lambda d: d["floor"].pop("outline"),
    )
    for key in ("id", "position"):
        mutate(
            f"drop-mount-{key}",
            f"mounts[{i}].{key}",
            "missing required key",
            lambda d, k=key: d["mounts"][i].pop(k),
        )

    def drop_aim(d):
        d["mounts"][i].pop("aim_at", None)
        d["mounts"][i].pop("heading_deg", None)

    mutate("drop-aim", f"mounts[{i}]", "give exactly one of 'aim_at' and 'heading_deg'", drop_aim)

    def both_aims(d):
        d["mounts"][i]["heading_deg"] = 10.0
        d["mounts"][i]["aim_at"] = [min(xs), min(p[1] for p in outline)]

    mutate("both-aims", f"mounts[{i}]", "give exactly one of 'aim_at' and 'heading_deg'", both_aims)
    # wrong types
    mutate("name-int", "name", "expected a string, got an integer", lambda d: d.update(name=5))
    mutate(
        "position-str",
        f"mounts[{i}].position",
        "expected a point [x, y]",
        lambda d: d["mounts"][i].update(position="corner"),
    )
    mutate(
        "position-3d",
        f"mounts[{i}].position",
        "expected a point [x, y]",
        lambda d: d["mounts"][i].update(position=[*d["mounts"][i]["position"], 0.0]),
    )
    mutate(
        "fov-str",
        "camera_model.fov_deg",
        "expected a number, got a string",
        lambda d: d.update(camera_model={"fov_deg": "wide"}),
    )
    mutate(
        "bool-number",
        "camera_model.sigma_pos",
        "expected a number, got a boolean",
        lambda d: d.update(camera_model={"sigma_pos": True}),
    )
    mutate(
        "count-float",
        "crowd.count",
        "expected an integer, got 5.5",
        lambda d: d.update(crowd={"count": 5.5}),
    )
    mutate(
        "outline-table",
        "floor.outline",
        "expected a list of [x, y] points, got a table",
        lambda d: d["floor"].update(outline={"x": 1}),
    )
    mutate(
        "mounts-table",
        "mounts",
        "expected a non-empty list of mounts",
        lambda d: d.update(mounts={"id": "a"}),
    )
    mutate(
        "null-speed",
        "crowd.speed",
        "expected a number, got null",
        lambda d: d.update(crowd={"speed": None}),
    )
    # NaN and infinity
    k = int(rng.integers(len(outline)))
    mutate(
        "nan-outline",
        f"floor.outline[{k}][0]",
        "must be a finite number, got nan",
        lambda d: d["floor"]["outline"][k].__setitem__(0, float("nan")),
    )
    mutate(
        "inf-position",
        f"mounts[{i}].position[1]",
        "must be a finite number, got inf",
        lambda d: d["mounts"][i]["position"].__setitem__(1, float("inf")),
    )
    mutate(
        "nan-sigma",
        "camera_model.sigma_theta",
        "must be a finite number, got nan",
        lambda d: d.update(camera_model={"sigma_theta": float("nan")}),
    )
    # a self-intersecting outline: two vertices swapped (checked with shapely to be not simple)
    if len(outline) >= 4:
        a = int(rng.integers(len(outline)))
        b = (a + len(outline) // 2) % len(outline)
        bad = copy.deepcopy(outline)
        bad[a], bad[b] = bad[b], bad[a]
        if not Polygon(bad).is_valid and Polygon(bad).convex_hull.area > 0:
            mutate(
                "bowtie-outline",
                "floor.outline",
                "polygon",
                lambda d: d["floor"].update(outline=bad),
            )
    # an occluder outside the floor, or across its edge
    if occ:
        j = int(rng.integers(len(occ)))

        def shift(d, dx):
            o = d["static_occluders"][j]
            if "polygon" in o:
                o["polygon"] = [[x + dx, y] for x, y in o["polygon"]]
            else:
                o["center"] = [o["center"][0] + dx, o["center"][1]]

        mutate(
            "occluder-outside",
            f"static_occluders[{j}]",
            "is outside the floor",
            lambda d: shift(d, 3 * width),
        )
        o = doc["static_occluders"][j]
        pts = np.array(o["polygon"] if "polygon" in o else [o["center"]] * 2, dtype=float)
        (x0, y0), (x1, y1) = pts.min(axis=0), pts.max(axis=0)
        if "center" in o:
            x0, y0, x1, y1 = x0 - o["radius"], y0 - o["radius"], x1 + o["radius"], y1 + o["radius"]
        bowtie = [[x0, y0], [x1, y1], [x1, y0], [x0, y1]]
        mutate(
            "occluder-bowtie",
            f"static_occluders[{j}].polygon",
            "polygon crosses or touches itself",
            lambda d: d["static_occluders"].__setitem__(j, {"name": "x", "polygon": bowtie}),
        )
        mutate(
            "occluder-both-shapes",
            f"static_occluders[{j}]",
            "give either 'polygon' or 'center' and 'radius', not both",
            lambda d: d["static_occluders"].__setitem__(
                j, {"polygon": bowtie, "center": [x0, y0], "radius": 1.0}
            ),
        )
        mutate(
            "occluder-negative-radius",
            f"static_occluders[{j}].radius",
            "must be positive",
            lambda d: d["static_occluders"].__setitem__(
                j, {"center": [(x0 + x1) / 2, (y0 + y1) / 2], "radius": -1.0}
            ),
        )
    # duplicate ids, unknown keys
    if n_m >= 2:
        mutate(
            "duplicate-id",
            "mounts[1].id",
            "duplicate mount id",
            lambda d: d["mounts"][1].update(id=d["mounts"][0]["id"]),
        )
    mutate(
        "unknown-mount-key",
        f"mounts[{i}].colour",
        "unknown key",
        lambda d: d["mounts"][i].update(colour="red"),
    )
    mutate("unknown-top-key", "walls", "unknown key", lambda d: d.update(walls=[]))
    mutate(
        "misspelt-key",
        f"mounts[{i}].fov",
        "unknown key (did you mean 'fov_deg'?)",
        lambda d: d["mounts"][i].update(fov=60),
    )

    # aim_at == position
    def aim_self(d):
        m = d["mounts"][i]
        m.pop("heading_deg", None)
        m["aim_at"] = list(m["position"])

    mutate("aim-at-position", f"mounts[{i}].aim_at", "aim_at equals the mount position", aim_self)
    # fov 0 / 180, negative sigma, p_detect out of range
    for fov in (0, 180, -10, 360):
        mutate(
            f"fov-{fov}",
            f"mounts[{i}].fov_deg",
            "must be in (0, 180) degrees",
            lambda d, f=fov: d["mounts"][i].update(fov_deg=f),
        )
    for key in ("sigma_pos", "sigma_theta", "sigma_read_px", "max_range", "cost"):
        mutate(
            f"negative-{key}",
            f"camera_model.{key}",
            "must not be negative",
            lambda d, k=key: d.update(camera_model={k: -0.5}),
        )
    mutate(
        "negative-diameter",
        "crowd.diameter",
        "must be positive",
        lambda d: d.update(crowd={"diameter": -1}),
    )
    mutate(
        "p-detect-0",
        "camera_model.p_detect",
        "must be in (0, 1]",
        lambda d: d.update(camera_model={"p_detect": 0}),
    )
    # a mount outside the floor
    mutate(
        "mount-outside",
        f"mounts[{i}].position",
        "is outside the floor",
        lambda d: d["mounts"][i].update(position=[max(xs) + width, outline[0][1]]),
    )
    return out


MUTATION_NAMES = sorted(
    {name for name, *_ in _mutations(random_room("star", 1, 1.0, 0.0), np.random.default_rng(0))}
    | {"occluder-outside", "occluder-bowtie", "occluder-both-shapes", "occluder-negative-radius"}
    | {"bowtie-outline"}
)


def _validate_one_line(path: Path) -> str:
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    assert result.stdout.strip() == ""
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, result.stderr
    return lines[0]


@settings(
    max_examples=45 * FUZZ,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(room_docs, st.sampled_from(MUTATION_NAMES), st.integers(0, 2**16), st.booleans())
def test_mutated_rooms_give_the_documented_one_line_error(
    doc: dict, mutation: str, seed: int, as_toml: bool
) -> None:
    cases = {name: rest for name, *rest in _mutations(doc, np.random.default_rng(seed))}
    if mutation not in cases:
        return  # e.g. no occluder to move out of the floor in this room
    bad, field, reason = cases[mutation]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / ("bad.json" if not as_toml else "bad.toml")
        if as_toml:
            from occplan.model.importers import room_toml

            try:  # the importer's TOML writer; JSON where it cannot say the mutated value
                text = room_toml(bad)
                same = json.dumps(tomllib.loads(text), sort_keys=True) == json.dumps(
                    bad, sort_keys=True
                )
            except (TypeError, ValueError, KeyError, AttributeError, tomllib.TOMLDecodeError):
                same = False
            if same:
                path.write_text(text)
            else:
                path = path.with_suffix(".json")
                path.write_text(json.dumps(bad))
        else:
            path.write_text(json.dumps(bad))
        line = _validate_one_line(path)
        assert line.startswith(f"error: {path}: "), line
        assert f": {field}: " in line, (mutation, field, line)
        assert reason in line, (mutation, reason, line)
        with pytest.raises(RoomError) as info:
            load_room(path)
        assert info.value.field == field


def test_every_mutation_is_exercised() -> None:
    """The mutation list is not silently empty for a typical room (occluders and two mounts)."""
    for seed in range(200):
        doc = random_room("boxes", seed, 1.0, 0.0)
        if doc["static_occluders"] and len(doc["mounts"]) >= 2:
            break
    names = {name for name, *_ in _mutations(doc, np.random.default_rng(0))}
    assert len(names) >= 40
    assert {"duplicate-id", "occluder-outside", "aim-at-position", "fov-0", "fov-180"} <= names


# ---------------------------------------------------------------------------------------------
# Fuzz: random bytes, corrupted sample rooms
# ---------------------------------------------------------------------------------------------


def _load_or_room_error(data: bytes, suffix: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"fuzz{suffix}"
        path.write_bytes(data)
        try:
            room = load_room(path)
        except RoomError as exc:
            msg = str(exc)
            assert "\n" not in msg and msg.startswith(str(path)), msg
        else:
            assert room.free_floor.area > 0 and room.mounts


@settings(max_examples=100 * FUZZ, deadline=None)
@given(st.binary(max_size=400), st.sampled_from([".toml", ".json", ".room"]))
def test_random_bytes_give_room_error(data: bytes, suffix: str) -> None:
    _load_or_room_error(data, suffix)


_SAMPLE_BYTES = [p.read_bytes() for p in SAMPLE_ROOMS]
_SAMPLE_JSON = [json.dumps(load_room(p).to_dict(), indent=1).encode() for p in SAMPLE_ROOMS[:3]]


@st.composite
def corrupted(draw, sources: list[bytes]) -> bytes:
    data = bytearray(draw(st.sampled_from(sources)))
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(["flip", "delete", "insert", "truncate", "duplicate"]))
        pos = draw(st.integers(0, max(len(data) - 1, 0)))
        if op == "flip" and data:
            data[pos] = draw(st.integers(0, 255))
        elif op == "delete":
            del data[pos : pos + draw(st.integers(1, 40))]
        elif op == "insert":
            data[pos:pos] = draw(
                st.sampled_from([b"nan", b"-", b"[", b"]", b"}", b'"', b"\n[[mounts]]\n", b"1e999"])
            )
        elif op == "truncate":
            del data[pos:]
        elif op == "duplicate":
            data[pos:pos] = data[pos : pos + draw(st.integers(1, 200))]
    return bytes(data)


@settings(max_examples=100 * FUZZ, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(corrupted(_SAMPLE_BYTES))
def test_corrupted_sample_toml_gives_room_error_or_room(data: bytes) -> None:
    _load_or_room_error(data, ".toml")


@settings(max_examples=80 * FUZZ, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(corrupted(_SAMPLE_JSON))
def test_corrupted_sample_json_gives_room_error_or_room(data: bytes) -> None:
    _load_or_room_error(data, ".json")


# ---------------------------------------------------------------------------------------------
# Fuzz `occplan import` over corrupted DXF and mesh bytes
# ---------------------------------------------------------------------------------------------


def _dxf_bytes() -> bytes:
    import ezdxf

    doc = ezdxf.new("R2010")
    doc.header["$INSUNITS"] = 6
    msp = doc.modelspace()
    msp.add_lwpolyline([(0, 0), (10, 0), (10, 8), (0, 8)], close=True, dxfattribs={"layer": "OUT"})
    msp.add_lwpolyline([(2, 2), (3, 2), (3, 3), (2, 3)], close=True, dxfattribs={"layer": "FURN"})
    msp.add_line((5, 0), (5, 4), dxfattribs={"layer": "WALLS"})
    msp.add_circle((7, 5), 0.4, dxfattribs={"layer": "PILLARS"})
    buf = io.StringIO()
    doc.write(buf)
    return buf.getvalue().encode()


def _mesh_bytes(ext: str) -> bytes:
    import trimesh

    room = trimesh.creation.box((10, 8, 3))
    room.apply_translation((5, 4, 1.5))
    pillar = trimesh.creation.box((0.5, 0.5, 3))
    pillar.apply_translation((6, 4, 1.5))
    mesh = trimesh.util.concatenate([room, pillar])
    if ext == "glb":
        mesh.apply_transform(trimesh.transformations.rotation_matrix(-math.pi / 2, [1, 0, 0]))
    data = mesh.export(file_type=ext)
    return data if isinstance(data, bytes) else data.encode()


IMPORT_FORMATS = ("dxf", "stl", "obj", "ply", "glb")


@functools.cache
def import_source(ext: str) -> bytes:
    return _dxf_bytes() if ext == "dxf" else _mesh_bytes(ext)


def test_uncorrupted_import_sources_import(tmp_path: Path) -> None:
    """The fuzz below starts from files that do import (so it tests corruption, not bad fixtures)."""
    from occplan.model.importers import import_room, write_room

    for ext in IMPORT_FORMATS:
        path = tmp_path / f"plan.{ext}"
        path.write_bytes(import_source(ext))
        write_room(import_room(path), tmp_path / f"{ext}.toml")
        assert load_room(tmp_path / f"{ext}.toml").free_floor.area > 0


@settings(
    max_examples=60 * FUZZ,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(
    st.sampled_from(IMPORT_FORMATS),
    st.lists(
        st.tuples(
            st.sampled_from(["flip", "delete", "truncate", "zero", "digits"]),
            st.floats(0, 1),
            st.integers(1, 64),
        ),
        min_size=1,
        max_size=4,
    ),
)
@example(ext="stl", edits=[("flip", 0.75, 4)])  # a 5e34 coordinate: trimesh's section asserted
@example(ext="obj", edits=[("delete", 0.5, 4)])  # 2-D vertices: mesh.bounds[:, 2] failed
@example(ext="glb", edits=[("flip", 0.75, 1)])  # a face index beyond the vertices
def test_corrupted_cad_and_mesh_files_import_or_fail_cleanly(ext: str, edits: list) -> None:
    from occplan.model.importers import import_room, write_room

    data = bytearray(import_source(ext))
    rng = np.random.default_rng(len(edits))
    for op, where, n in edits:
        pos = int(where * max(len(data) - 1, 0))
        if op == "flip":
            data[pos : pos + n] = rng.bytes(len(data[pos : pos + n]))
        elif op == "delete":
            del data[pos : pos + n]
        elif op == "truncate":
            del data[pos:]
        elif op == "zero":
            data[pos : pos + n] = bytes(len(data[pos : pos + n]))
        elif op == "digits":  # plausible but wrong numbers (text formats)
            data[pos : pos + n] = bytes(
                rng.choice(list(b"0123456789.-e"), len(data[pos : pos + n]))
            )
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"broken.{ext}"
        path.write_bytes(bytes(data))
        out = Path(tmp) / "out.toml"
        try:
            doc = import_room(path)
        except OccplanError as exc:
            assert "\n" not in str(exc)
            assert not out.exists()
            return
        # when a corrupted file still imports, the room written is valid
        write_room(doc, out)
        assert load_room(out).free_floor.area > 0


# ---------------------------------------------------------------------------------------------
# Very large rooms: 10,000-vertex outline, 1,000 occluders, 200 mounts
# ---------------------------------------------------------------------------------------------


def big_room(n_vertices: int = 10_000, n_occluders: int = 1_000, n_mounts: int = 200) -> dict:
    """A wavy disc of radius ~1000 with a grid of 5 x 5 boxes and mounts spread on the outline."""
    ang = np.linspace(0, 2 * math.pi, n_vertices, endpoint=False)
    r = 1000 + 20 * np.sin(7 * ang)
    outline = np.column_stack([r * np.cos(ang), r * np.sin(ang)])
    k = math.ceil(math.sqrt(n_occluders))
    occ = []
    for i in range(n_occluders):
        x, y = -500 + 1000 * (i % k) / k, -500 + 1000 * (i // k) / k
        occ.append({"name": f"o{i}", "polygon": [[x, y], [x + 5, y], [x + 5, y + 5], [x, y + 5]]})
    mounts = [
        {
            "id": f"m{j}",
            "position": outline[(j * n_vertices) // n_mounts].tolist(),
            "aim_at": [0, 0],
        }
        for j in range(n_mounts)
    ]
    return {
        "format": "occplan-room/1",
        "name": "big",
        "floor": {"outline": outline.tolist()},
        "static_occluders": occ,
        "mounts": mounts,
    }


def test_very_large_room_loads(tmp_path: Path) -> None:
    """10,000 outline vertices, 1,000 occluders, 200 mounts: a valid room (about a second)."""
    path = tmp_path / "big.json"
    path.write_text(json.dumps(big_room()))
    room = load_room(path)
    assert len(room.outline.exterior.coords) == 10_001
    assert len(room.static_occluders) == 1_000 and len(room.mounts) == 200
    assert room.free_floor.area == pytest.approx(room.outline.area - 1_000 * 25)


@pytest.mark.slow
def test_very_large_room_visibility_for_a_few_cameras() -> None:
    """Visibility and regions of 4 cameras in the largest room (minutes before the shadow fix)."""
    room = room_from_dict(big_room())
    vis = build_visibility(room, Cameras.from_mounts(room.mounts[::50]))
    assert sum(r.area for r in vis.regions) == pytest.approx(room.free_floor.area, rel=1e-8)
