"""CLI commands (world). Filled in by its issue."""

from occplan.cli.app import app  # noqa: F401
