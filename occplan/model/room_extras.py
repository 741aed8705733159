"""Reading the optional keys of issues 14 and 15: the camera catalogue (`[[camera_models]]`), a
mount's options (`models`, `aim_options`, `headings_deg`, `heights`), `[requirements]`,
`[[zones]]`, `north_deg` and `[drawing]`. Every problem is a `RoomError` naming the field.

Absent keys give exactly what the loader gave before them (the same `Room`, the same hash).
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, fields, replace
from typing import Any

import shapely
from shapely.geometry import Polygon

from occplan.model.requirements import DORI_PX_PER_M, Coverage, Requirements, Zone
from occplan.model.room_reader import RoomReader, join_path, list_hint, type_name
from occplan.model.room_schema import UNITS, CameraModel, DrawingFrame, MountOption

#: The keys of a camera model in a file (`model_id` and `name` are the catalogue's `id`, `name`).
MODEL_KEYS = {f.name for f in fields(CameraModel)} - {"model_id", "name"}
#: The keys of a mount that list its options (issue 14).
OPTION_KEYS = {"models", "aim_options", "headings_deg", "heights"}
_CATALOGUE_KEYS = {"id", "name"} | MODEL_KEYS
_REQUIREMENT_KEYS = {f.name for f in fields(Requirements)}
_ZONE_KEYS = {f.name for f in fields(Zone)}
_DRAWING_KEYS = {f.name for f in fields(DrawingFrame)}


def did_you_mean(word: str, choices: Any) -> str:
    close = difflib.get_close_matches(str(word), sorted(choices), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


def canonical_heading(radians: float) -> float:
    """A heading with its degrees rounded to 12 significant digits and wrapped to (-180, 180], so
    that writing it in degrees (`Room.to_dict`) and reading it back gives the same float (and the same
    content hash). The rounding moves a heading by at most ~1e-11 rad."""

    def snap(deg: float) -> float:
        return float(f"{deg:.12g}") + 0.0  # + 0.0 turns -0.0 into 0.0

    d = math.fmod(snap(math.degrees(radians)), 360.0)  # fmod is exact
    if d > 180.0:
        d -= 360.0
    elif d <= -180.0:
        d += 360.0
    return math.radians(snap(d))


def read_model(r: RoomReader, raw: Any, path: str, base: CameraModel) -> CameraModel:
    """A `[camera_model]`-shaped table (or a mount's / catalogue entry's model keys) over `base`."""
    t = r.table(raw, path)
    vals: dict[str, Any] = {}
    for k, v in t.items():
        if k not in MODEL_KEYS:
            continue
        fp = join_path(path, k)
        if k == "fov_deg":
            x = r.number(v, fp)
            if not 0 < x < 180:
                raise r.fail(fp, f"must be in (0, 180) degrees, got {v!r}")
        elif k == "image_width_px":
            x = r.number(v, fp, positive=True)
        elif k == "p_detect":
            x = r.number(v, fp)
            if not 0 < x <= 1:
                raise r.fail(fp, f"must be in (0, 1], got {v!r}")
        elif k in ("height", "image_height_px"):
            x = r.number(v, fp, positive=True)
        elif k == "tilt_deg":
            x = r.number(v, fp)
            if not -90 < x < 90:
                raise r.fail(fp, f"must be in (-90, 90) degrees, got {v!r}")
        else:
            x = r.number(v, fp, minimum=0.0)
        vals[k] = x
    return replace(base, **vals)


def _id(r: RoomReader, value: Any, path: str, what: str) -> str:
    s = r.string(value, path)
    if "," in s or "/" in s or s != s.strip():
        raise r.fail(
            path, f"{what} {s!r} must not contain commas or slashes, or spaces at its ends"
        )
    return s


def _list(r: RoomReader, value: Any, path: str) -> list[Any]:
    if not isinstance(value, list):
        raise r.fail(path, f"expected a list, got {type_name(value)}{list_hint(value, path)}")
    if not value:
        raise r.fail(path, "must not be empty (leave the key out for the default)")
    return value


def read_catalogue(r: RoomReader, raw: Any, default: CameraModel) -> tuple[CameraModel, ...]:
    """`[[camera_models]]`: each entry's unset keys take the `[camera_model]` values."""
    if not isinstance(raw, list):
        raise r.fail(
            "camera_models",
            f"expected a list, got {type_name(raw)}{list_hint(raw, 'camera_models')}",
        )
    out: list[CameraModel] = []
    for i, e_raw in enumerate(raw):
        path = f"camera_models[{i}]"
        e = r.table(e_raw, path)
        r.keys(e, _CATALOGUE_KEYS, path)
        mid = _id(r, r.required(e, "id", path), f"{path}.id", "camera model id")
        if any(m.model_id == mid for m in out):
            raise r.fail(f"{path}.id", f"duplicate camera model id {mid!r}")
        name = r.string(e["name"], f"{path}.name") if "name" in e else ""
        out.append(replace(read_model(r, e, path, default), model_id=mid, name=name))
    return tuple(out)


@dataclass(frozen=True)
class Fit:
    """One (model x height) a mount can take, with the field that gave it (for errors)."""

    field: str
    model: CameraModel


def read_aims(
    r: RoomReader, m: dict[str, Any], path: str, pos: tuple[float, float], tol: float
) -> list[float]:
    """The mount's headings (radians, canonical): its `aim_at` / `heading_deg` first (the default
    aim), then `aim_options`, then `headings_deg`."""
    has_aim, has_heading = "aim_at" in m, "heading_deg" in m
    listed = "aim_options" in m or "headings_deg" in m
    if (has_aim and has_heading) or not (has_aim or has_heading or listed):
        raise r.fail(
            path, "give exactly one of 'aim_at' and 'heading_deg' (or 'aim_options'/'headings_deg')"
        )

    def toward(value: Any, fp: str, what: str) -> float:
        aim = r.point(value, fp)
        if math.hypot(aim[0] - pos[0], aim[1] - pos[1]) <= tol:
            raise r.fail(fp, f"{what} equals the mount position")
        return canonical_heading(math.atan2(aim[1] - pos[1], aim[0] - pos[0]))

    default: list[float] = []
    if has_aim:
        default = [toward(m["aim_at"], f"{path}.aim_at", "aim_at")]
    elif has_heading:
        default = [
            canonical_heading(math.radians(r.number(m["heading_deg"], f"{path}.heading_deg")))
        ]
    headings: list[float] = []
    origin: dict[float, str] = {}
    for key in ("aim_options", "headings_deg"):
        if key not in m:
            continue
        for j, v in enumerate(_list(r, m[key], f"{path}.{key}")):
            fp = f"{path}.{key}[{j}]"
            if key == "aim_options":
                h = toward(v, fp, "aim point")
            else:
                h = canonical_heading(math.radians(r.number(v, fp)))
            if h in origin:
                raise r.fail(fp, f"gives the same heading as {origin[h]}")
            origin[h] = fp
            headings.append(h)
    return default + [h for h in headings if h not in default]


def read_fits(
    r: RoomReader,
    m: dict[str, Any],
    path: str,
    default: CameraModel,
    catalogue: tuple[CameraModel, ...],
) -> tuple[list[Fit], int]:
    """The (model x height) fits of a mount, model-major, and how many heights each model has."""
    overrides = {k: v for k, v in m.items() if k in MODEL_KEYS}
    if "models" in m:
        by_id = {c.model_id: c for c in catalogue}
        models: list[tuple[str, CameraModel]] = []
        for j, v in enumerate(_list(r, m["models"], f"{path}.models")):
            fp = f"{path}.models[{j}]"
            mid = r.string(v, fp)
            if mid not in by_id:
                known = ", ".join(by_id) if by_id else "none: add [[camera_models]] entries"
                raise r.fail(
                    fp, f"unknown camera model {mid!r}{did_you_mean(mid, by_id)}; known: {known}"
                )
            if any(c.model_id == mid for _, c in models):
                raise r.fail(fp, f"camera model {mid!r} is listed twice")
            models.append((fp, read_model(r, overrides, path, by_id[mid])))
    else:
        models = [(path, read_model(r, overrides, path, default))]
    if "heights" not in m:
        return [Fit(fp, c) for fp, c in models], 1
    if "height" in m:
        raise r.fail(f"{path}.heights", "give 'height' or 'heights', not both")
    heights: list[float] = []
    for j, v in enumerate(_list(r, m["heights"], f"{path}.heights")):
        h = r.number(v, f"{path}.heights[{j}]", positive=True)
        if h in heights:
            raise r.fail(f"{path}.heights[{j}]", f"height {h:g} is listed twice")
        heights.append(h)
    fits = [
        Fit(f"{path}.heights[{k}]", replace(c, height=h))
        for _, c in models
        for k, h in enumerate(heights)
    ]
    return fits, len(heights)


def _heading_labels(headings: list[float]) -> list[str]:
    """Degrees, rounded as coarsely as keeps them apart within the mount."""
    degs = [math.degrees(h) for h in headings]
    for digits in range(7):
        labels = [f"{round(d, digits) + 0.0:.{digits}f}" for d in degs]
        if len(set(labels)) == len(labels):
            return labels
    return [repr(d) for d in degs]


def expand_options(
    fits: list[Fit], n_heights: int, headings: list[float]
) -> tuple[MountOption, ...]:
    """model x aim x height, labelled by the parts that vary as model/height/heading
    (`wide/h3/90`: model id, height, heading in degrees); () for one fit."""
    n_models = len(fits) // n_heights
    if n_models * len(headings) * n_heights == 1:
        return ()
    aim_labels = _heading_labels(headings)
    out = []
    for mi in range(n_models):
        for ai, heading in enumerate(headings):
            for hi in range(n_heights):
                model = fits[mi * n_heights + hi].model
                parts = []
                if n_models > 1:
                    parts.append(model.model_id)
                if n_heights > 1:
                    parts.append(f"h{model.height:g}")
                if len(headings) > 1:
                    parts.append(aim_labels[ai])
                out.append(MountOption("/".join(parts), heading, model))
    return tuple(out)


def read_requirements(r: RoomReader, raw: Any) -> Requirements:
    """`[requirements]`: each key optional; lengths in the room's units."""
    t = r.table(raw, "requirements")
    r.keys(t, _REQUIREMENT_KEYS, "requirements")
    vals: dict[str, Any] = {}
    for k, v in t.items():
        fp = f"requirements.{k}"
        if k == "survive_camera_loss":
            if not isinstance(v, bool):
                raise r.fail(fp, f"expected true or false, got {type_name(v)}")
            vals[k] = v
        elif k == "min_coverage":
            c = r.table(v, fp)
            r.keys(c, {"cameras", "fraction"}, fp)
            k_cams = r.number(r.required(c, "cameras", fp), f"{fp}.cameras", integer=True)
            if k_cams < 1:
                raise r.fail(f"{fp}.cameras", f"must be at least 1, got {c['cameras']!r}")
            frac = r.number(r.required(c, "fraction", fp), f"{fp}.fraction")
            if not 0 < frac <= 1:
                raise r.fail(f"{fp}.fraction", f"must be in (0, 1], got {c['fraction']!r}")
            vals[k] = Coverage(int(k_cams), frac)
        elif k in ("max_blind_fraction", "max_track_loss"):
            x = r.number(v, fp)
            if not 0 <= x <= 1:
                raise r.fail(fp, f"must be in [0, 1], got {v!r}")
            vals[k] = x
        else:  # target_rmse, p95_error, track_loss_distance
            vals[k] = r.number(v, fp, positive=True)
    return Requirements(**vals)


def read_zones(r: RoomReader, raw: Any, outline: Polygon, free_floor: Any) -> tuple[Zone, ...]:
    """`[[zones]]`: named polygons inside the floor with their own requirements."""
    if not isinstance(raw, list):
        raise r.fail("zones", f"expected a list, got {type_name(raw)}{list_hint(raw, 'zones')}")
    tol = 1e-9 * max(1.0, math.sqrt(outline.area))
    floor_grown = outline.buffer(tol)
    shapely.prepare(floor_grown)
    out: list[Zone] = []
    for i, z_raw in enumerate(raw):
        path = f"zones[{i}]"
        z = r.table(z_raw, path)
        r.keys(z, _ZONE_KEYS, path)
        name = r.string(r.required(z, "name", path), f"{path}.name")
        if any(o.name == name for o in out):
            raise r.fail(f"{path}.name", f"duplicate zone name {name!r}")
        poly = r.polygon(r.required(z, "polygon", path), f"{path}.polygon")
        if not floor_grown.contains(poly):
            where = "extends outside" if outline.intersection(poly).area > 0 else "is outside"
            raise r.fail(f"{path}.polygon", f"zone {name!r} {where} the floor")
        if shapely.intersection(poly, free_floor).area <= 0:
            raise r.fail(f"{path}.polygon", f"zone {name!r} has no free floor (occluders cover it)")
        vals: dict[str, Any] = {}
        for k in ("max_rmse", "p95_error", "min_px_per_m"):
            if k in z:
                vals[k] = r.number(z[k], f"{path}.{k}", positive=True)
        if "min_cameras" in z:
            n = r.number(z["min_cameras"], f"{path}.min_cameras", integer=True)
            if n < 1:
                raise r.fail(f"{path}.min_cameras", f"must be at least 1, got {z['min_cameras']!r}")
            vals["min_cameras"] = int(n)
        if "dori" in z:
            word = r.string(z["dori"], f"{path}.dori")
            if word not in DORI_PX_PER_M:
                raise r.fail(
                    f"{path}.dori",
                    f"unknown DORI level {word!r}; use one of {', '.join(DORI_PX_PER_M)}"
                    f"{did_you_mean(word, DORI_PX_PER_M)}",
                )
            if "min_px_per_m" in z:
                raise r.fail(f"{path}.dori", "give 'dori' or 'min_px_per_m', not both")
            vals["dori"] = word
        if "dori_probability" in z:
            fp = f"{path}.dori_probability"
            p = r.number(z["dori_probability"], fp)
            if not 0 < p <= 1:
                raise r.fail(fp, f"must be in (0, 1], got {z['dori_probability']!r}")
            if "dori" not in z and "min_px_per_m" not in z:
                raise r.fail(fp, "needs 'dori' or 'min_px_per_m' (the density it applies to)")
            vals["dori_probability"] = p
        out.append(Zone(name, poly, **vals))
    return tuple(out)


def read_drawing(r: RoomReader, raw: Any, room_units: str) -> DrawingFrame:
    """`[drawing]`: where the room sits in the drawing it came from (issue 15)."""
    t = r.table(raw, "drawing")
    r.keys(t, _DRAWING_KEYS, "drawing")
    units = r.string(t.get("units", room_units), "drawing.units")
    if units not in UNITS:
        raise r.fail(
            "drawing.units",
            f"unknown units {units!r}; use one of {', '.join(UNITS)}{did_you_mean(units, UNITS)}",
        )
    origin = r.point(t["origin"], "drawing.origin") if "origin" in t else (0.0, 0.0)
    scale = r.number(t.get("scale", 1.0), "drawing.scale", positive=True)
    return DrawingFrame(units, origin, scale)
