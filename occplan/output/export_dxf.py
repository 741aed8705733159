"""placement.dxf (issue 15, docs/export.md): the placement on its own layers, written with ezdxf
(DXF R2010) in the drawing's coordinates and units, so it lies over the drawing the room came from.

Layers: OCCPLAN-CAMERA (at each camera a POINT carrying its schedule as XDATA, a small camera
symbol and TEXT: the id, and under it heading, height, tilt and model), OCCPLAN-FOV (each
camera's visible polygon as closed LWPOLYLINEs), OCCPLAN-BLIND (the free floor no camera sees:
closed LWPOLYLINEs and a hatch), OCCPLAN-ZONE (each zone's outline and its name).
"""

from __future__ import annotations

import math
from pathlib import Path

import ezdxf
import ezdxf.bbox
import ezdxf.units
import numpy as np
import shapely
from ezdxf import const
from ezdxf.enums import TextEntityAlignment
from ezdxf.layouts import Modelspace

from occplan.errors import InputError
from occplan.output.export_placement import CameraEntry, Placement, polygon_parts

CAMERA_LAYER = "OCCPLAN-CAMERA"
FOV_LAYER = "OCCPLAN-FOV"
BLIND_LAYER = "OCCPLAN-BLIND"
ZONE_LAYER = "OCCPLAN-ZONE"
#: ACI colours, one per layer: orange cameras (as in the plan drawing), blue fields of view,
#: red blind floor, green zones.
LAYER_COLORS = {CAMERA_LAYER: 30, FOV_LAYER: 5, BLIND_LAYER: 1, ZONE_LAYER: 3}
APP_ID = "OCCPLAN"  # the XDATA application of the cameras' schedule
DXF_VERSION = "R2010"


def insunits(units: str) -> int:
    """The DXF $INSUNITS code of a unit name: occplan's (m, cm, mm, ft, in; 0 for `unit`) or one of
    ezdxf's abbreviations (yd, km, dm, ...) a drawing frame may name."""
    if units == "unit":
        return 0
    codes = {ezdxf.units.decode(c): c for c in range(1, 21)}
    return codes.get(units, 0)


def write_dxf(place: Placement, path: str | Path) -> None:
    """Write the placement as a DXF R2010 file."""
    doc = ezdxf.new(DXF_VERSION)
    doc.header["$INSUNITS"] = insunits(place.frame.units)
    doc.header["$MEASUREMENT"] = 0 if place.frame.units in ("ft", "in") else 1
    for name, color in LAYER_COLORS.items():
        doc.layers.add(name, color=color)
    doc.appids.add(APP_ID)
    msp = doc.modelspace()
    size = place.size
    for cam in place.cameras:
        _camera(msp, cam, size)
    for geom in place.fov:
        _polylines(msp, geom, FOV_LAYER)
    _polylines(msp, place.blind, BLIND_LAYER)
    for poly in polygon_parts(place.blind):
        hatch = msp.add_hatch(color=const.BYLAYER, dxfattribs={"layer": BLIND_LAYER})
        hatch.set_pattern_fill("ANSI31", color=const.BYLAYER, scale=0.01 * size)
        hatch.paths.add_polyline_path(
            _ring(poly.exterior), is_closed=True, flags=const.BOUNDARY_PATH_EXTERNAL
        )
        for hole in poly.interiors:
            hatch.paths.add_polyline_path(_ring(hole), is_closed=True)
    for name, geom in place.zones:
        _polylines(msp, geom, ZONE_LAYER)
        p = geom.representative_point()
        msp.add_text(name, height=0.02 * size, dxfattribs={"layer": ZONE_LAYER}).set_placement(
            (p.x, p.y), align=TextEntityAlignment.MIDDLE_CENTER
        )
    box = ezdxf.bbox.extents(msp, fast=True)
    if box.has_data:
        msp.reset_extents(box.extmin, box.extmax)
        doc.set_modelspace_vport(height=1.1 * max(box.size.y, box.size.x), center=box.center)
    try:
        doc.saveas(path)
    except OSError as exc:
        raise InputError(f"{path}: cannot write the DXF file ({exc.strerror or exc})") from None


def camera_words(cam: CameraEntry) -> str:
    """The line under a camera's id: heading (and bearing), height, tilt, model."""
    parts = [f"heading {cam.heading_deg:.1f}° CCW from +x"]
    if cam.bearing_deg is not None:
        parts.append(f"bearing {cam.bearing_deg:.1f}°")
    if cam.height is not None:
        parts.append(f"h {cam.height:.4g} {cam.units}, tilt {cam.tilt_deg:.1f}°")
    model = cam.model_name or cam.model_id
    parts.append(f"{model}, {cam.fov_deg:g}° FOV" if model else f"{cam.fov_deg:g}° FOV")
    return "; ".join(parts)


def _camera(msp: Modelspace, cam: CameraEntry, size: float) -> None:
    """A POINT with the schedule as XDATA, a camera symbol (a body behind the point and a lens
    opening along the heading) and the id and camera_words as TEXT behind the camera."""
    attribs = {"layer": CAMERA_LAYER}
    c = np.array([cam.x, cam.y])
    point = msp.add_point((cam.x, cam.y), dxfattribs=attribs)
    point.set_xdata(APP_ID, _xdata(cam))
    a = math.radians(cam.heading_deg)
    fwd, side = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
    s = 0.012 * size
    body = [c - 2 * s * fwd - 0.6 * s * side, c - 2 * s * fwd + 0.6 * s * side]
    body += [c + 0.6 * s * side, c - 0.6 * s * side]
    lens = [c, c + s * fwd + 0.7 * s * side, c + s * fwd - 0.7 * s * side]
    for shape in (body, lens):
        msp.add_lwpolyline([tuple(p) for p in shape], close=True, dxfattribs=attribs)
    at = c - 3.5 * s * fwd
    h = 0.018 * size
    msp.add_text(cam.id, height=h, dxfattribs=attribs).set_placement(
        tuple(at), align=TextEntityAlignment.MIDDLE_CENTER
    )
    msp.add_text(camera_words(cam), height=0.4 * h, dxfattribs=attribs).set_placement(
        (at[0], at[1] - 0.9 * h), align=TextEntityAlignment.TOP_CENTER
    )


def _xdata(cam: CameraEntry) -> list[tuple[int, object]]:
    """The schedule as XDATA: (1000, "key=value") strings, numbers as 1040 reals after their key."""
    tags: list[tuple[int, object]] = [(1000, f"id={cam.id}"), (1000, f"units={cam.units}")]
    for key in ("heading_deg", "bearing_deg", "height", "tilt_deg", "fov_deg", "range"):
        v = getattr(cam, key)
        if v is not None:
            tags += [(1000, key), (1040, float(v))]
    for key in ("model_id", "model_name"):
        if getattr(cam, key):
            tags.append((1000, f"{key}={getattr(cam, key)}"))
    return tags


def _polylines(msp: Modelspace, geom: shapely.Geometry, layer: str) -> None:
    """Every ring of a (multi)polygon as a closed LWPOLYLINE."""
    for poly in polygon_parts(geom):
        for ring in (poly.exterior, *poly.interiors):
            msp.add_lwpolyline(_ring(ring), close=True, dxfattribs={"layer": layer})


def _ring(ring: shapely.LinearRing) -> list[tuple[float, float]]:
    return [(float(x), float(y)) for x, y in list(ring.coords)[:-1]]
