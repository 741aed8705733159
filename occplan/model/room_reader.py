"""Typed access to a parsed room document: every problem is a `RoomError(file, field_path, reason)`.

The field-level checks (number ranges, points, simple polygons) shared by the room loader and the
costs table.
"""

from __future__ import annotations

import difflib
import math
import re
from typing import Any

import shapely
from shapely.geometry import Polygon
from shapely.validation import explain_validity

from occplan.errors import RoomError

MAX_MAGNITUDE = 1e12  # any number in a room file
MAX_COORDINATE = 1e9  # coordinates: keeps areas and shapely's arithmetic far from overflow
MAX_CROWD = 100_000  # people in a crowd

TOP_KEYS = {
    "format",
    "name",
    "units",
    "time_step_s",
    "floor",
    "static_occluders",
    "camera_model",
    "mounts",
    "camera_sets",
    "crowd",
    "target",
    "costs",
    "camera_models",
    "requirements",
    "zones",
    "north_deg",
    "drawing",
}


class RoomReader:
    """Typed access to a parsed document that reports errors with the field path."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, path: str, reason: str) -> RoomError:
        return RoomError(self.source, path, reason)

    def table(self, value: Any, path: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(path, f"expected a table, got {type_name(value)}")
        return value

    def keys(self, table: dict[str, Any], allowed: set[str], path: str) -> None:
        for key in table:
            if key not in allowed:
                key = str(key)
                close = difflib.get_close_matches(key, sorted(allowed), n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                if not close and path and "." not in path and "[" not in path and key in TOP_KEYS:
                    hint = (
                        f" ('{key}' is a top-level key: in TOML, write it before the first"
                        " [table] header, or as [[...]] blocks)"
                    )
                raise self.fail(join_path(path, key), f"unknown key{hint}")

    def required(self, table: dict[str, Any], key: str, path: str) -> Any:
        if key not in table:
            raise self.fail(join_path(path, key), "missing required key")
        return table[key]

    def number(
        self,
        value: Any,
        path: str,
        *,
        minimum: float | None = None,
        positive: bool = False,
        integer: bool = False,
        limit: float = MAX_MAGNITUDE,
    ) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(path, f"expected a number, got {type_name(value)}")
        if integer and not (isinstance(value, int) or float(value).is_integer()):
            raise self.fail(path, f"expected an integer, got {value!r}")
        try:
            v = float(value)
        except OverflowError:  # a TOML / JSON integer beyond float range
            raise self.fail(path, f"must be at most {MAX_MAGNITUDE:g} in magnitude") from None
        if not math.isfinite(v):
            raise self.fail(path, f"must be a finite number, got {value!r}")
        if abs(v) > limit:
            raise self.fail(path, f"must be at most {limit:g} in magnitude, got {value!r}")
        if positive and v <= 0:
            raise self.fail(path, f"must be positive, got {value!r}")
        if minimum is not None and v < minimum:
            what = "negative" if minimum == 0 else f"below {minimum:g}"
            raise self.fail(path, f"must not be {what}, got {value!r}")
        return v

    def string(self, value: Any, path: str) -> str:
        if not isinstance(value, str):
            raise self.fail(path, f"expected a string, got {type_name(value)}")
        if not value.strip():
            raise self.fail(path, "must not be empty")
        return value

    def point(self, value: Any, path: str) -> tuple[float, float]:
        if not isinstance(value, list | tuple) or len(value) != 2:
            raise self.fail(path, "expected a point [x, y]")
        return (
            self.number(value[0], f"{path}[0]", limit=MAX_COORDINATE),
            self.number(value[1], f"{path}[1]", limit=MAX_COORDINATE),
        )

    def polygon(self, value: Any, path: str) -> Polygon:
        if not isinstance(value, list | tuple):
            raise self.fail(path, f"expected a list of [x, y] points, got {type_name(value)}")
        pts = [self.point(p, f"{path}[{i}]") for i, p in enumerate(value)]
        if len(pts) >= 2 and pts[0] == pts[-1]:
            pts = pts[:-1]  # an explicitly closed ring
        if len(pts) < 3:
            raise self.fail(path, f"a polygon needs at least 3 vertices, got {len(pts)}")
        poly = Polygon(pts)
        if poly.convex_hull.area <= 0:
            raise self.fail(path, "polygon has zero area (all its vertices lie on one line)")
        if not poly.is_valid:
            raise self.fail(path, validity_reason(poly))
        if poly.area <= 0:
            raise self.fail(path, "polygon has zero area")
        return shapely.normalize(poly)


def validity_reason(poly: Polygon) -> str:
    """Why a polygon is not simple, in words (shapely says e.g. 'Self-intersection[0.5 0.5]')."""
    why = explain_validity(poly)
    m = re.match(r"(Ring )?Self-intersection\[([-0-9.e+]+) ([-0-9.e+]+)\]", why)
    if m:
        return f"polygon crosses or touches itself near ({float(m[2]):g}, {float(m[3]):g})"
    return f"polygon is not simple ({why})"


def list_hint(value: Any, key: str) -> str:
    """For a table where a list of tables belongs: the TOML spelling of the list."""
    return f" (in TOML, write one [[{key}]] block per entry)" if isinstance(value, dict) else ""


def join_path(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def type_name(value: Any) -> str:
    return {
        dict: "a table",
        list: "a list",
        str: "a string",
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        type(None): "null",
    }.get(type(value), type(value).__name__)
