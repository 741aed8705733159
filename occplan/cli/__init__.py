"""The `occplan` command. Each module registers its commands on the shared `app`; commands only
parse options and present results (everything they compute is a function of the layers below).

May import: every layer. Nothing imports it.

Errors derived from `OccplanError` print as one red line on stderr with their exit code (2 for bad
input); nothing else is caught, so a bug still shows its traceback.
"""

from __future__ import annotations

import sys

from rich.markup import escape

# Command modules: importing them registers their commands.
from occplan.cli import (
    experiment_commands,  # noqa: F401, E402  sweep, store
    export_commands,  # noqa: F401, E402  export
    paper_commands,  # noqa: F401, E402  reproduce
    plan_commands,  # noqa: F401, E402  plan
    room_commands,  # noqa: F401, E402  validate, rooms, show, regions, import
    track_commands,  # noqa: F401, E402  track
    world_commands,  # noqa: F401, E402  simulate, priors
)
from occplan.cli.app import app, err_console
from occplan.cli.options import flag_for
from occplan.errors import OccplanError, ParameterError


def message(exc: OccplanError) -> str:
    """The one line a user reads: a bad parameter is named by the option that sets it."""
    if isinstance(exc, ParameterError):
        return f"{flag_for(exc.parameter)}: {exc.reason}"
    return str(exc)


def main(argv: list[str] | None = None) -> None:
    """Entry point of the console script.

    Typer runs in standalone mode, so usage errors (unknown option, bad value) print click's usage
    message with exit code 2 and `typer.Exit(code)` exits with its code. Errors derived from
    `OccplanError` print as one red line with their own exit code. Success returns normally (so
    scripts and tests can call `main([...])`).
    """
    try:
        app(args=argv, prog_name="occplan")
    except SystemExit as exc:  # standalone mode exits even on success; return normally then
        if exc.code not in (0, None):
            raise
    except OccplanError as exc:
        err_console.print(
            f"[bold red]error:[/] {escape(message(exc))}", highlight=False, soft_wrap=True
        )
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        err_console.print("[yellow]interrupted[/]")
        sys.exit(130)
