"""What to buy and where to mount it (issue 15): the bill of materials and the camera schedule of a
plan's chosen configuration, as data for the report, placement.csv, report.json and the PDF.

Conventions (stated in every face that shows them, `SCHEDULE_CONVENTIONS`): positions in the room
file's coordinates and units; heading in degrees counter-clockwise from +x; with `room.north_deg`
also a compass bearing (degrees clockwise from north); tilt in degrees below horizontal; range 0 or
absent = unlimited.
"""

from __future__ import annotations

import csv
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from occplan.model.room_schema import CameraModel, Mount
from occplan.output.format import cost_header, format_cost, format_number
from occplan.output.words import API_WORDING, Wording
from occplan.planning.configuration import Configuration
from occplan.planning.plan import Plan

__all__ = [
    "BillOfMaterials",
    "BomLine",
    "ScheduleRow",
    "bill_of_materials",
    "bom_table",
    "camera_schedule",
    "leading_dict",
    "model_description",
    "schedule_caption",
    "schedule_table",
    "write_placement_csv",
]


@dataclass(frozen=True)
class BomLine:
    """One line of the bill of materials: `count` x `unit_price` = `total`. kind: "camera" (one
    camera model) or "priors" (the way occluder priors are obtained: `unit_price` is then the
    fixed part and `per_camera` the part per installed camera)."""

    kind: str
    item: str
    model_id: str
    count: int
    unit_price: float
    total: float
    per_camera: float = 0.0


@dataclass(frozen=True)
class BillOfMaterials:
    lines: tuple[BomLine, ...]
    total: float
    currency: str


@dataclass(frozen=True)
class ScheduleRow:
    """One camera of the schedule. camera: the physical mount's id (`Mount.site_id`); option: the
    mount option chosen ("" for a mount with one fixed fit); heading_deg: CCW from +x; bearing_deg:
    compass bearing (clockwise from north), None without `room.north_deg`; height None in a 2-D
    room; range None = unlimited."""

    camera: str
    mount: str
    option: str
    x: float
    y: float
    height: float | None
    heading_deg: float
    bearing_deg: float | None
    tilt_deg: float
    model: str
    model_id: str
    fov_deg: float
    range: float | None


def model_description(model: CameraModel) -> str:
    """What to buy: the catalogue name (with its id), else a description of the default model."""
    if model.name:
        return f"{model.name} ({model.model_id})" if model.model_id else model.name
    reach = "unlimited range" if model.max_range <= 0 else f"range {model.max_range:g}"
    return (
        f"camera of {model.fov_deg:g}° horizontal field of view, "
        f"{model.image_width_px:g} px wide, {reach} (the room's default model)"
    )


def _config(plan: Plan) -> Configuration | None:
    return plan.chosen


def bill_of_materials(plan: Plan, wording: Wording = API_WORDING) -> BillOfMaterials:
    """The chosen configuration's cameras grouped by model (in the order first used), and the
    priors' line: what to buy or run, fixed + per-camera cost. Empty without a configuration."""
    c = _config(plan)
    currency = plan.room.costs.currency
    if c is None:
        return BillOfMaterials((), 0.0, currency)
    groups: dict[tuple[str, float], list[Mount]] = {}
    for mid in c.mounts:
        m = plan.room.mount(mid)
        # by what is bought: the room's default model named as a catalogue entry is one line
        key = (m.model.name or model_description(m.model), m.model.cost)
        groups.setdefault(key, []).append(m)
    lines = []
    for (_, cost), ms in groups.items():
        ref = next((x for x in ms if x.model.model_id), ms[0]).model
        desc = model_description(ref)
        lines.append(BomLine("camera", desc, ref.model_id, len(ms), cost, cost * len(ms)))
    n = c.n_cameras
    p = c.prior
    lines.append(
        BomLine(
            "priors",
            wording.prior_phrase(p.spec, plan.room.units),
            str(p.spec),
            1,
            p.fixed,
            p.cost(n),
            p.per_camera,
        )
    )
    return BillOfMaterials(tuple(lines), float(sum(x.total for x in lines)), currency)


def _bearing(heading_deg: float, north_deg: float | None) -> float | None:
    if north_deg is None:
        return None
    return round((north_deg - heading_deg) % 360.0, 6)


def camera_schedule(plan: Plan) -> tuple[ScheduleRow, ...]:
    """One row per chosen camera, in the configuration's order."""
    c = _config(plan)
    if c is None:
        return ()
    room = plan.room
    rows = []
    for mid in c.mounts:
        m = room.mount(mid)
        heading = round(math.degrees(m.heading) % 360.0, 6)
        option = mid[len(m.site) + 1 :] if m.site and mid.startswith(m.site + "/") else ""
        rows.append(
            ScheduleRow(
                camera=m.site_id,
                mount=m.id,
                option=option,
                x=m.position[0],
                y=m.position[1],
                height=None if room.is_2d else m.model.height,
                heading_deg=heading,
                bearing_deg=_bearing(heading, room.north_deg),
                tilt_deg=m.model.tilt_deg,
                model=m.model.name or "default model",
                model_id=m.model.model_id,
                fov_deg=m.model.fov_deg,
                range=m.model.max_range if m.model.max_range > 0 else None,
            )
        )
    return tuple(rows)


def schedule_caption(plan: Plan) -> str:
    """The conventions of the camera schedule, in words."""
    u = plan.room.units
    north = plan.room.north_deg
    text = (
        f"Positions x, y in the room file's coordinates ({u}); heading in degrees counter-clockwise "
        "from the +x axis"
    )
    if north is not None:
        text += f"; bearing: compass degrees clockwise from north (north is {north:g}° from +x)"
    text += "; tilt in degrees below horizontal"
    if not plan.room.is_2d:
        text += f"; height above the floor ({u})"
    return text + "; range: how far the camera detects a person (unlimited when not given)."


def schedule_table(plan: Plan) -> tuple[tuple[str, ...], tuple[tuple[str, ...], ...]]:
    """The camera schedule as a table's header and rows of text."""
    u = plan.room.units
    rows = camera_schedule(plan)
    north = plan.room.north_deg is not None
    header = ["camera", f"x ({u})", f"y ({u})", f"height ({u})", "heading (°)"]
    header += ["bearing (°)"] if north else []
    header += ["tilt (° down)", "model", "FOV (°)", f"range ({u})"]
    out = []
    for r in rows:
        cells = [
            r.camera + (f" [{r.option}]" if r.option else ""),
            format_number(r.x, 6),
            format_number(r.y, 6),
            "n/a (2-D room)" if r.height is None else format_number(r.height),
            format_number(r.heading_deg, 4),
        ]
        cells += [format_number(r.bearing_deg, 4)] if north else []
        cells += [
            format_number(r.tilt_deg),
            r.model + (f" ({r.model_id})" if r.model_id else ""),
            format_number(r.fov_deg),
            "unlimited" if r.range is None else format_number(r.range),
        ]
        out.append(tuple(cells))
    return tuple(header), tuple(out)


def bom_table(
    plan: Plan, wording: Wording = API_WORDING
) -> tuple[tuple[str, ...], tuple[tuple[str, ...], ...]]:
    """The bill of materials as a table's header and rows of text, the total as the last row."""
    bom = bill_of_materials(plan, wording)
    cur = cost_header(bom.currency)[len("cost") :]  # " (EUR)", or "" without a currency
    header = ("item", "count", "unit price" + cur, "total" + cur)
    rows = []
    for x in bom.lines:
        if x.kind == "priors":
            price = format_cost(x.unit_price)
            if x.per_camera:
                price += f" + {format_cost(x.per_camera)} per camera"
            rows.append((x.item, "1", price, format_cost(x.total)))
        else:
            rows.append((x.item, str(x.count), format_cost(x.unit_price), format_cost(x.total)))
    rows.append(("total", "", "", format_cost(bom.total)))
    return header, tuple(rows)


#: placement.csv's columns: the first five as programs have read them, then the schedule's others.
CSV_FIELDS = (
    "mount",
    "x",
    "y",
    "heading_deg",
    "fov_deg",
    "height",
    "tilt_deg",
    "camera",
    "option",
    "bearing_deg",
    "model",
    "model_id",
    "range",
)


def csv_conventions(plan: Plan) -> str:
    """placement.csv's first row: units and conventions (a line starting with '#')."""
    return (
        f"# occplan placement: units {plan.room.units}; x, y in the room file's coordinates; "
        "heading_deg counter-clockwise from +x; bearing_deg clockwise from north (empty without "
        "north); tilt_deg below horizontal; height above the floor (empty in a 2-D room); range "
        "empty = unlimited; the next row names the columns"
    )


def write_placement_csv(plan: Plan, path: str | Path) -> Path:
    """placement.csv: a conventions row, the column names, one row per chosen camera."""
    p = Path(path)
    with p.open("w", newline="", encoding="utf-8") as fh:
        fh.write(csv_conventions(plan) + "\n")
        w = csv.DictWriter(fh, fieldnames=CSV_FIELDS)
        w.writeheader()
        for r in camera_schedule(plan):
            d = asdict(r)
            d = {k: ("" if v is None else v) for k, v in d.items() if k in CSV_FIELDS}
            w.writerow(d)
    return p


def leading_dict(plan: Plan, wording: Wording = API_WORDING) -> dict[str, Any]:
    """report.json's leading data: bill of materials, camera schedule (with its conventions),
    guarantees, camera loss and the binding requirement (the last three when the plan has them)."""
    bom = bill_of_materials(plan, wording)
    guarantees = getattr(plan, "guarantees", None) or ()
    binding = getattr(plan, "binding", None)
    return {
        "bom": {
            "lines": [asdict(x) for x in bom.lines],
            "total": bom.total,
            "currency": bom.currency,
        },
        "schedule": {
            "conventions": schedule_caption(plan),
            "cameras": [asdict(r) for r in camera_schedule(plan)],
        },
        "guarantees": [
            asdict(g) | {"margin": g.margin, "met": g.met, "sense": str(g.sense.value)}
            for g in guarantees
        ],
        "binding": getattr(binding, "requirement", binding),
        "camera_loss": [asdict(x) for x in getattr(plan, "camera_loss", None) or ()],
    }
