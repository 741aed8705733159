"""occplan export ROOM --cameras SEL -o DIR: placement.dxf and placement.geojson of a camera set,
in the coordinates and units of the drawing the room was imported from (thin layer over
occplan.output.exports; docs/export.md)."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape

from occplan.cli.app import app, console
from occplan.cli.options import CamerasOpt, RoomArg, check_output_dir


@app.command("export")
def export(
    room_path: RoomArg,
    cameras: CamerasOpt = None,
    out: Path = typer.Option(
        ...,
        "-o",
        "--out",
        help="Folder to write placement.dxf and placement.geojson into (created if missing).",
        show_default=False,
    ),
) -> None:
    """Write the cameras' placement for CAD and GIS: placement.dxf (layers OCCPLAN-CAMERA,
    OCCPLAN-FOV, OCCPLAN-BLIND, OCCPLAN-ZONE) and placement.geojson, lying over the drawing the
    room was imported from. A deployment.toml with --cameras all is a plan's recommendation."""
    check_output_dir(out, "-o")  # before any work
    from occplan.model.room import load_room, select_mounts
    from occplan.output.exports import drawing_frame, write_exports

    room = load_room(room_path)
    ids = [m.id for m in select_mounts(room, cameras)]
    paths = write_exports(room, ids, out)
    frame = drawing_frame(room)
    n = len(ids)
    where = "the room's coordinates" if room.drawing is None else "the drawing's coordinates"
    console.print(
        escape(
            f"wrote {', '.join(str(p) for p in paths.values())}: {n} camera{'s' if n != 1 else ''}"
            f", {len(room.zones)} zone{'s' if len(room.zones) != 1 else ''}, in {where} "
            f"({frame.units})"
        ),
        highlight=False,
        soft_wrap=True,
    )
