"""The typer application and the shared helpers of every command (thin layer over the API)."""

from __future__ import annotations

import os

import typer
from rich.console import Console

app = typer.Typer(
    name="occplan",
    help="Plan camera deployments that track a person through crowds and walls (Ercan et al., IPSN 2007).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _console(stderr: bool = False) -> Console:
    """A rich console; written to a file or a pipe (a log, CI) it is 120 columns wide unless
    COLUMNS says otherwise, so that the tables are not cut to rich's default of 80."""
    c = Console(stderr=stderr)
    if not c.is_terminal and "COLUMNS" not in os.environ:
        c.width = 120
    return c


console = _console()
err_console = _console(stderr=True)


def _version(value: bool) -> None:
    if value:
        from occplan import __version__

        console.print(f"occplan {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Show the version."
    ),
) -> None:
    """occplan: design-space planning for camera deployments."""
