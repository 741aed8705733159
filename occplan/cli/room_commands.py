"""CLI commands on rooms: validate, rooms, show, regions, import (thin layer over occplan.model.room,
occplan.model.bundled, occplan.model.visibility and occplan.model.importers)."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape

from occplan.cli.app import app, console, err_console
from occplan.cli.options import (
    FIGURE_SUFFIXES,
    ROOM_SUFFIXES,
    CamerasOpt,
    RoomArg,
    check_output_file,
)

# ---------------------------------------------------------------------------------------------
# occplan validate ROOM...
# ---------------------------------------------------------------------------------------------


@app.command("validate")
def validate(
    rooms: list[Path] = typer.Argument(
        ...,
        help="Room files (TOML or JSON, format occplan-room/1) or bundled room names.",
        show_default=False,
        metavar="ROOM",
    ),
) -> None:
    """Check room files: print OK and a one-line summary, or the first error, for each file.

    Exit code 0 when every file is valid, 2 when any is not.
    """
    from occplan.errors import InputError, RoomError
    from occplan.model.room_loader import load_room  # not occplan.model.room: nothing else
    from occplan.model.room_schema import room_summary

    failed = 0
    for path in rooms:
        try:
            room = load_room(path)
        except (RoomError, InputError) as exc:
            failed += 1
            err_console.print(
                f"[bold red]error:[/] {escape(str(exc))}", highlight=False, soft_wrap=True
            )
            continue
        console.print(
            f"[green]OK[/] {escape(f'{path}: {room_summary(room)}')}",
            highlight=False,
            soft_wrap=True,
        )
    if failed:
        raise typer.Exit(code=2)


# ---------------------------------------------------------------------------------------------
# occplan rooms: the bundled rooms
# ---------------------------------------------------------------------------------------------


@app.command("rooms")
def rooms_command(
    as_json: bool = typer.Option(False, "--json", help="Print the list as JSON."),
) -> None:
    """List the rooms that ship with occplan: one line each (name, the room's name, floor area,
    mounts, camera sets). Give the name wherever a command takes ROOM (`occplan show paper-lab`)."""
    import json
    import sys

    from occplan.model.bundled import bundled_rooms
    from occplan.model.room import load_room

    entries = []
    for name, path in bundled_rooms().items():
        room = load_room(path)
        entries.append(
            {
                "name": name,
                "room": room.name,
                "path": str(path),
                "units": room.units,
                "floor_area": float(room.outline.area),
                "free_floor_area": float(room.free_floor.area),
                "mounts": len(room.mounts),
                "camera_sets": list(room.camera_sets),
            }
        )
    if as_json:
        sys.stdout.write(json.dumps({"rooms": entries}, indent=1) + "\n")
        return
    width = max((len(e["name"]) for e in entries), default=0)
    for e in entries:
        sets = ", ".join(e["camera_sets"]) or "none"
        area = f"{e['floor_area']:.6g} {e['units']}²"
        if e["free_floor_area"] != e["floor_area"]:
            area += f" ({e['free_floor_area']:.6g} free)"
        console.print(
            escape(
                f"{e['name']:<{width}}  {e['room']!r}, floor {area}, {e['mounts']} mounts, "
                f"camera sets: {sets}"
            ),
            highlight=False,
            soft_wrap=True,
        )


# ---------------------------------------------------------------------------------------------
# occplan import FILE -o ROOM.toml   (see occplan/model/importers.py, docs/import.md)
# ---------------------------------------------------------------------------------------------


@app.command("import")
def import_room_command(
    file: Path = typer.Argument(
        ...,
        help="A DXF floor plan, a mesh (OBJ, STL, PLY, GLB) or a GeoJSON FeatureCollection.",
        show_default=False,
    ),
    output: Path = typer.Option(
        ..., "-o", "--output", help="Room file to write (TOML, occplan-room/1).", show_default=False
    ),
    name: str | None = typer.Option(None, "--name", help="Room name (default: from the file)."),
    units: str | None = typer.Option(
        None,
        "--units",
        help="Units of the file's coordinates (m, cm, mm, ft, in, unit); overrides what the file "
        "states (default: DXF header or 'unit'; mesh and GeoJSON 'm').",
    ),
    outline_layer: str | None = typer.Option(
        None,
        "--outline-layer",
        help="DXF: layer of the floor outline (default: largest closed polyline).",
    ),
    occluder_layer: list[str] | None = typer.Option(
        None,
        "--occluder-layer",
        help="DXF: layer(s) of occluders and walls; repeat or comma-separate (default: all layers).",
    ),
    wall_thickness: str | None = typer.Option(
        None,
        "--wall-thickness",
        help="DXF: thickness of open wall lines: a length (15cm) or a bare number in the file's "
        "units (default: 0.15 m; 1% of the plan if unitless).",
    ),
    height: str = typer.Option(
        "1.5",
        "--height",
        help="Mesh: cut height above the mesh's lowest point: a length (150cm) or metres.",
    ),
    up: str = typer.Option("auto", "--up", help="Mesh: up axis z, y or auto (y for GLB/glTF)."),
    mount_spacing: str | None = typer.Option(
        None,
        "--mount-spacing",
        help="Candidate mounts every S along the outline: a length (3m, 3000mm, 10ft) or a bare "
        "number in the room's units (default: at its corners; at most 2000 mounts).",
    ),
    fov: float = typer.Option(90.0, "--fov", help="Camera field of view, degrees."),
    camera_height: str | None = typer.Option(
        None,
        "--camera-height",
        help="Cameras' mounting height: a length (3m) or metres: a 2.5-D room with people "
        "1.75 m tall (default: none, the paper's flat 2-D room).",
    ),
    occluder_height: str | None = typer.Option(
        None,
        "--occluder-height",
        help="With --camera-height: height (a length or metres) of occluders the file gives "
        "none (default: floor to ceiling).",
    ),
) -> None:
    """Import a room from a DXF floor plan, a 3-D mesh or GeoJSON and write an occplan-room/1 file."""
    check_output_file(output, "-o", ROOM_SUFFIXES)  # before reading the file
    from rich.markup import escape

    from occplan.model.importers import (
        ImportOptions,
        length_in_metres,
        read_floor_plan,
        room_document,
        write_room,
    )

    layers = tuple(s.strip() for v in occluder_layer or [] for s in v.split(",") if s.strip())
    opts = ImportOptions(
        name=name,
        units=units,
        outline_layer=outline_layer,
        occluder_layers=layers,
        wall_thickness=wall_thickness,
        height=length_in_metres(height, "height"),
        up=up,
        mount_spacing=mount_spacing,
        fov_deg=fov,
        camera_height=length_in_metres(camera_height, "camera_height"),
        occluder_height=length_in_metres(occluder_height, "occluder_height"),
    )
    plan = read_floor_plan(file, opts)
    doc = room_document(plan, opts)
    given = " ".join(
        f"{flag} {val}"
        for flag, val in (
            ("--units", units),
            ("--outline-layer", outline_layer),
            ("--occluder-layer", ",".join(layers) or None),
            ("--wall-thickness", wall_thickness),
            ("--height", height if plan.kind == "mesh" else None),
            ("--up", up if plan.kind == "mesh" else None),
            ("--mount-spacing", mount_spacing),
            ("--fov", fov),
            ("--camera-height", camera_height),
            ("--occluder-height", occluder_height),
        )
        if val is not None
    )
    origin = (
        "the drawing's own coordinates and units (origin and scale kept)"
        if plan.scale == 1.0
        else f"the drawing's coordinates times {plan.scale:g} (origin kept), in {plan.units}"
    )
    header = (
        f"Imported by `occplan import {file.name} {given}`.\n"
        f"Coordinates: {origin}.\nEdit freely; see docs/import.md."
    )
    write_room(doc, output, header=header)
    free = plan.free_floor.area
    console.print(
        escape(
            f"wrote {output}: {plan.floor.area:.4g} {plan.units}² floor ({free:.4g} free), "
            f"{len(plan.occluders)} static occluder(s), {len(doc['mounts'])} mount(s)"
            + _spacing_words(mount_spacing, plan.units)
        ),
        highlight=False,
        soft_wrap=True,
    )
    for note in plan.notes:
        console.print(f"  [dim]{escape(note)}[/]", highlight=False, soft_wrap=True)


def _spacing_words(mount_spacing: str | None, units: str) -> str:
    """' every 3000 mm (3m)', or for a bare number which unit it was read in."""
    from occplan.model.importers import parse_length, room_length

    if mount_spacing is None:
        return ""
    spacing = room_length(mount_spacing, "mount_spacing", units)
    _, unit = parse_length(mount_spacing, "mount_spacing")
    why = mount_spacing if unit else f"a bare --mount-spacing is read in the room's units, {units}"
    return f" every {spacing:.6g} {units} ({why})"


# ---------------------------------------------------------------------------------------------
# occplan show ROOM / occplan regions ROOM   (see occplan/model/visibility.py,
# occplan/output/plot.py, docs/visibility.md)
# ---------------------------------------------------------------------------------------------


def _visibility_for(room_path: Path, cameras: str | None):
    """Load the room, resolve the cameras and build their visibility map (once)."""
    from occplan.model.camera import Cameras
    from occplan.model.room import load_room, select_mounts
    from occplan.model.visibility import build_visibility

    room = load_room(room_path)
    cams = Cameras.from_mounts(select_mounts(room, cameras))
    return room, build_visibility(room, cams)


def _mount_heights(room, vis) -> list[dict]:
    """Per selected camera of a room with mounting heights: its height (room units), tilt
    (degrees below horizontal) and near blind-zone radius (None: it sees no floor); [] in 2-D."""
    import math

    from occplan.model.sightline import vertical_limits

    if room.is_2d:
        return []
    near, far = vertical_limits(vis.cameras, room.visible_height)
    out = []
    for i, cid in enumerate(vis.cameras.ids):
        model = room.mount(cid).model
        sees = float(far[i]) >= float(near[i]) and math.isfinite(float(near[i]))
        out.append(
            {
                "id": cid,
                "height": model.height,
                "tilt_deg": model.tilt_deg,
                "blind_radius": float(near[i]) if sees else None,
            }
        )
    return out


def _coverage_totals(vis) -> dict:
    """Free floor area, area seen by 0, 1, 2, 3+ cameras, region and camera-set counts."""
    areas = vis.coverage_areas()
    return {
        "free_floor_area": float(vis.free_floor.area),
        "seen_by": {
            "0": float(areas[0]),
            "1": float(areas[1:2].sum()),
            "2": float(areas[2:3].sum()),
            "3+": float(areas[3:].sum()),
        },
        "region_count": len(vis.regions),
        "camera_set_count": len({r.cameras for r in vis.regions}),
    }


@app.command("show")
def show(
    room_path: RoomArg,
    cameras: CamerasOpt = None,
    output: Path = typer.Option(
        Path("plan.png"),
        "-o",
        "--output",
        help="Picture to write: .png, .svg, .pdf (or another type matplotlib writes: .jpg, ...).",
    ),
) -> None:
    """Draw the plan: floor, static occluders, mounts with FOV wedges, and the regions shaded by
    how many cameras see them, with legend and scale bar. In a room with mounting heights, also
    each camera's near blind zone and the shadows of the occluders with a top."""
    check_output_file(output, "-o", FIGURE_SUFFIXES)  # before any work
    from occplan.errors import InputError
    from occplan.output.plot import plan_figure

    room, vis = _visibility_for(room_path, cameras)
    n = len(vis.cameras)
    label = f"{n} camera{'s' if n != 1 else ''}"
    if cameras and not cameras.strip().isdigit():
        label += f" ({cameras})"
    fig = plan_figure(room, vis.cameras, vis, title=f"{room.name}: {label}")
    try:
        import matplotlib

        with matplotlib.rc_context({"svg.fonttype": "none"}):  # SVG text stays text (editable)
            fig.savefig(output, bbox_inches="tight")
    except OSError as exc:
        raise InputError(f"-o {output}: cannot write ({exc.strerror or exc})") from None
    t = _coverage_totals(vis)
    blind = t["seen_by"]["0"] / t["free_floor_area"] if t["free_floor_area"] else 0.0
    console.print(
        escape(
            f"wrote {output}: {label}, {t['region_count']} regions, "
            f"{100 * blind:.1f}% of the free floor seen by no camera"
        ),
        highlight=False,
        soft_wrap=True,
    )
    _, checks = _coverage(room, vis)
    for c in checks:  # the room's geometric requirements (issue 14), one line each
        word = "[green]met[/]" if c.met else "[bold red]not met[/]"
        share = c.what in ("max_blind_fraction", "min_coverage")
        value, need = (f"{100 * v:.1f}%" if share else f"{v:g}" for v in (c.value, c.required))
        console.print(
            f"  {escape(c.what)}: {value} (required {need}) {word}",
            highlight=False,
            soft_wrap=True,
        )


@app.command("regions")
def regions(
    room_path: RoomArg,
    cameras: CamerasOpt = None,
    as_json: bool = typer.Option(
        False, "--json", help="Print JSON: regions with polygons (GeoJSON ring lists) and totals."
    ),
) -> None:
    """List the visibility regions (paper 4.3): each a connected part of the free floor seen by
    exactly one set of cameras; with totals of the area seen by 0, 1, 2 and 3+ cameras, and (in a
    room with mounting heights) each camera's height, tilt and near blind-zone radius."""
    import json
    import sys

    import shapely
    from rich.table import Table

    room, vis = _visibility_for(room_path, cameras)
    ids = vis.cameras.ids
    totals = _coverage_totals(vis)
    if as_json:

        def rings(poly) -> list:
            poly = shapely.orient_polygons(poly, exterior_cw=False)
            return [
                [[float(x), float(y)] for x, y in ring.coords]
                for ring in (poly.exterior, *poly.interiors)
            ]

        doc = {
            "room": room.name,
            "source": room.source,
            "units": room.units,
            "cameras": list(ids),
            "regions": [
                {
                    "id": r.id,
                    "cameras": [ids[i] for i in r.cameras],
                    "area": r.area,
                    "centroid": list(r.centroid),
                    "polygon": rings(r.polygon),
                }
                for r in vis.regions
            ],
            "totals": totals,
        }
        heights = _mount_heights(room, vis)
        if heights:  # only with mounting heights: a 2-D room's JSON stays as it was
            doc["camera_heights"] = heights
        doc["coverage"] = _coverage_json(room, *_coverage(room, vis))
        sys.stdout.write(json.dumps(doc, indent=1) + "\n")
        return

    free = totals["free_floor_area"] or 1.0
    u2 = f"{room.units}²"
    table = Table(title=f"{room.name}: {len(ids)} cameras, {totals['region_count']} regions")
    table.add_column("id", justify="right")
    table.add_column("cameras")
    table.add_column(f"area ({u2})", justify="right")
    table.add_column("share", justify="right")
    table.add_column("centroid", justify="right")
    for r in vis.regions:
        cx, cy = r.centroid
        table.add_row(
            str(r.id),
            escape(", ".join(ids[i] for i in r.cameras) or "(none)"),
            f"{r.area:.4g}",
            f"{100 * r.area / free:.2f}%",
            f"({cx:.4g}, {cy:.4g})",
        )
    console.print(table)
    summary = Table(title="totals", show_header=False)
    summary.add_column("")
    summary.add_column("", justify="right")
    summary.add_column("", justify="right")
    summary.add_row("free floor", f"{totals['free_floor_area']:.4g} {u2}", "100%")
    for k, a in totals["seen_by"].items():
        summary.add_row(f"seen by {k}", f"{a:.4g} {u2}", f"{100 * a / free:.1f}%")
    summary.add_row("regions", str(totals["region_count"]), "")
    summary.add_row("distinct camera sets", str(totals["camera_set_count"]), "")
    console.print(summary)
    heights = _mount_heights(room, vis)
    if heights:
        mounts = Table(title="camera heights")
        mounts.add_column("camera")
        mounts.add_column(f"height ({room.units})", justify="right")
        mounts.add_column("tilt (°)", justify="right")
        mounts.add_column(f"blind radius ({room.units})", justify="right")
        for h in heights:
            r = h["blind_radius"]
            mounts.add_row(
                escape(h["id"]),
                f"{h['height']:.4g}",
                f"{h['tilt_deg']:.4g}",
                "sees no floor" if r is None else f"{r:.3g}",
            )
        console.print(mounts)
    _print_coverage(room, *_coverage(room, vis))


def _coverage(room, vis):
    """The coverage summary of the selected cameras on the grid (docs/visibility.md, Coverage)
    and the room's geometric requirements checked against it."""
    from occplan.model.coverage import check_coverage, coverage_summary

    summary = coverage_summary(room, None, visibility=vis)
    return summary, check_coverage(room, summary)


def _coverage_json(room, summary, checks) -> dict:
    cov = room.requirements.min_coverage
    doc = summary.to_dict()
    doc["required_k"] = None if cov is None else cov.cameras
    doc["checks"] = [c._asdict() for c in checks]
    return doc


def _print_coverage(room, summary, checks) -> None:
    """The blind share, K-coverage (K = 1..3 and the room's K), each zone and each geometric
    requirement with whether it holds."""
    from rich.table import Table

    from occplan.output.format import format_number

    def pct(x: float) -> str:
        return f"{100 * x:.1f}%"

    required = {c.what: c for c in checks}

    def verdict(what: str) -> str:
        c = required.get(what)
        if c is None:
            return ""
        word = "[green]met[/]" if c.met else "[bold red]not met[/]"
        sense = "≤" if what == "max_blind_fraction" else "≥"
        need = pct(c.required) if what in ("max_blind_fraction", "min_coverage") else c.required
        return f"required {sense} {need}: {word}"

    cov = room.requirements.min_coverage
    grid = f"on a grid of {summary.points:,} points {summary.spacing:.3g} {room.units} apart"
    table = Table(title="coverage", show_header=False)
    table.add_column("")
    table.add_column("", justify="right")
    rows = [("seen by no camera", pct(summary.blind_fraction), verdict("max_blind_fraction"))]
    for k in sorted({1, 2, 3, *(() if cov is None else (cov.cameras,))}):
        here = cov is not None and k == cov.cameras
        rows.append(
            (
                f"seen by ≥ {k} camera{'s' if k != 1 else ''}",
                pct(summary.k_fractions[k]),
                verdict("min_coverage") if here else "",
            )
        )
    if any(r[2] for r in rows):
        table.add_column("")
    for r in rows:
        table.add_row(*(r if any(x[2] for x in rows) else r[:2]))
    console.print(table)
    console.print(f"[dim]shares of the free floor {escape(grid)}[/]", highlight=False)
    if summary.zones:
        zones = Table(title="zones (static coverage)")
        zones.add_column("zone")
        zones.add_column("min cameras", justify="right")
        judged = any(c.what.startswith("zones.") for c in checks)
        if judged:
            zones.add_column("")
        zones.add_column("seen at its pixel density", justify="right")
        for z_room in room.zones:
            z = summary.zones[z_room.name]
            dens = "none asked"
            if z.px_per_m is not None and z.density_share is not None:
                band = f"{z_room.dori}, " if z_room.dori and z_room.min_px_per_m is None else ""
                dens = f"{pct(z.density_share)} ({band}≥ {format_number(z.px_per_m)} px/m)"
            cells = [escape(z_room.name), str(z.min_cameras)]
            if judged:
                cells.append(verdict(f"zones.{z_room.name}.min_cameras"))
            zones.add_row(*cells, dens)
        console.print(zones)
    if checks:
        held = sum(c.met for c in checks)
        console.print(
            f"geometric requirements: {held} of {len(checks)} met"
            + ("" if held == len(checks) else " [bold red](see above)[/]"),
            highlight=False,
        )
