"""CLI commands on room files: validate, show, regions, import (thin layer over occplan.room and
occplan.visibility)."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape

from occplan.cli.app import app, console, err_console

# ---------------------------------------------------------------------------------------------
# occplan validate ROOM...   (owner: room-format helper; other commands go in their own blocks)
# ---------------------------------------------------------------------------------------------


@app.command("validate")
def validate(
    rooms: list[Path] = typer.Argument(
        ..., help="Room files (TOML or JSON, format occplan-room/1).", show_default=False
    ),
) -> None:
    """Check room files: print OK and a one-line summary, or the first error, for each file.

    Exit code 0 when every file is valid, 2 when any is not.
    """
    from occplan.errors import RoomError
    from occplan.room import load_room, room_summary

    failed = 0
    for path in rooms:
        try:
            room = load_room(path)
        except RoomError as exc:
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
# occplan import FILE -o ROOM.toml   (owner: import helper; see occplan/importers.py, docs/import.md)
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
    wall_thickness: float | None = typer.Option(
        None,
        "--wall-thickness",
        help="DXF: thickness of open wall lines, file units (default: 0.15 m; 1% of the plan if unitless).",
    ),
    height: float = typer.Option(
        1.5, "--height", help="Mesh: cut height above the mesh's lowest point, metres."
    ),
    up: str = typer.Option("auto", "--up", help="Mesh: up axis z, y or auto (y for GLB/glTF)."),
    mount_spacing: float | None = typer.Option(
        None,
        "--mount-spacing",
        help="Candidate mounts every S room units along the outline (default: at its corners).",
    ),
    fov: float = typer.Option(90.0, "--fov", help="Camera field of view, degrees."),
) -> None:
    """Import a room from a DXF floor plan, a 3-D mesh or GeoJSON and write an occplan-room/1 file."""
    from rich.markup import escape

    from occplan.importers import ImportOptions, read_floor_plan, room_document, write_room

    layers = tuple(s.strip() for v in occluder_layer or [] for s in v.split(",") if s.strip())
    opts = ImportOptions(
        name=name,
        units=units,
        outline_layer=outline_layer,
        occluder_layers=layers,
        wall_thickness=wall_thickness,
        height=height,
        up=up,
        mount_spacing=mount_spacing,
        fov_deg=fov,
    )
    if wall_thickness is not None and not wall_thickness > 0:
        from occplan.errors import InputError

        raise InputError(f"--wall-thickness: must be positive, got {wall_thickness:g}")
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
        )
        if val is not None
    )
    header = f"Imported by `occplan import {file.name} {given}`.\nEdit freely; see docs/import.md."
    write_room(doc, output, header=header)
    free = plan.free_floor.area
    console.print(
        escape(
            f"wrote {output}: {plan.floor.area:.4g} {plan.units}² floor ({free:.4g} free), "
            f"{len(plan.occluders)} static occluder(s), {len(doc['mounts'])} mount(s)"
        ),
        highlight=False,
        soft_wrap=True,
    )
    for note in plan.notes:
        console.print(f"  [dim]{escape(note)}[/]", highlight=False, soft_wrap=True)
