"""CLI commands on room files: validate, show, regions, import (thin layer over occplan.room and
occplan.visibility)."""

from __future__ import annotations

from pathlib import Path

import typer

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
            err_console.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
            continue
        console.print(f"[green]OK[/] {path}: {room_summary(room)}", highlight=False, soft_wrap=True)
    if failed:
        raise typer.Exit(code=2)
