"""The `occplan` command. Each module registers its commands on the shared `app`.

Errors derived from `OccplanError` print as one red line on stderr with their exit code (2 for bad
input); nothing else is caught, so a bug still shows its traceback.
"""

from __future__ import annotations

import sys

from rich.markup import escape

# Command modules: importing them registers their commands.
from occplan.cli import (
    experiment_commands,  # noqa: F401, E402  sweep, reproduce, store
    plan_commands,  # noqa: F401, E402  plan
    room_commands,  # noqa: F401, E402  validate, show, regions, import
    track_commands,  # noqa: F401, E402  track
    world_commands,  # noqa: F401, E402  simulate, priors
)
from occplan.cli.app import app, err_console
from occplan.errors import OccplanError


def main(argv: list[str] | None = None) -> None:
    """Entry point of the console script."""
    try:
        code = app(args=argv, standalone_mode=False)
        if isinstance(code, int) and code:  # typer.Exit(code) is returned, not raised
            sys.exit(code)
    except OccplanError as exc:
        err_console.print(
            f"[bold red]error:[/] {escape(str(exc))}", highlight=False, soft_wrap=True
        )
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        err_console.print("[yellow]interrupted[/]")
        sys.exit(130)
    except SystemExit:
        raise
    except Exception as exc:  # click usage errors arrive here with standalone_mode=False
        import click

        if isinstance(exc, click.exceptions.ClickException):
            exc.show()
            sys.exit(exc.exit_code)
        if isinstance(exc, click.exceptions.Abort):
            sys.exit(130)
        raise
