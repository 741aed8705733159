"""The typer application and the shared helpers of every command (thin layer over the API)."""

from __future__ import annotations

import typer
from rich.console import Console

app = typer.Typer(
    name="occplan",
    help="Plan camera deployments that track a person through crowds and walls (Ercan et al., IPSN 2007).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console()
err_console = Console(stderr=True)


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
