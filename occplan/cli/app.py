"""The typer application and the shared helpers of every command (thin layer over the API)."""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any, cast, get_args, get_origin

import typer
from rich.console import Console
from typer.core import TyperCommand, TyperGroup

try:  # typer >= 0.29 coerces every parameter through a pydantic TypeAdapter, built lazily
    from typer._coercion import RuntimeParam, TypeDescriptor, build_runtime_param
    from typer._param_types import coerce_cli_path

    TYPER_COERCION = True
except ImportError:  # another typer: its own coercion, untouched
    TYPER_COERCION = False


if TYPER_COERCION:

    @dataclass(frozen=True)
    class PlainText(RuntimeParam):
        """A `str`, `Path`, flag or list of them from the command line, without pydantic.

        typer 0.29's adapter for these only wraps its own checks (`coerce_cli_path`) and
        `Path(value)` in a pydantic TypeAdapter, whose import and schema building are a third of
        `occplan validate`'s start-up. This gives the same values and the same errors; a value it
        is not sure of (not a string, or a path whose `os.stat` could differ from `Path(value)`'s:
        empty, ending in a slash, or with a NUL) goes to typer's own coercion.
        """

        descriptor: TypeDescriptor
        leaf: type
        is_list: bool

        def _coerce_value(self, value: Any, param: Any, ctx: Any) -> Any:
            items = value if self.is_list and isinstance(value, (list, tuple)) else [value]
            if not all(self._plain(v) for v in items):
                typer_own = build_runtime_param(self.descriptor)
                return typer_own._coerce_value(value, param=param, ctx=ctx)
            out = [self._leaf(v, param, ctx) for v in items]
            return out if self.is_list else out[0]

        def _plain(self, v: Any) -> bool:
            if self.leaf is bool:  # a flag's value is a bool already or None (no coercion)
                return False
            if self.leaf is str:
                return isinstance(v, str)
            if isinstance(v, Path):
                return type(v) is type(Path())
            return (
                isinstance(v, str)
                and v != ""
                and not v.endswith(("/", "/.", os.sep))
                and "\x00" not in v  # typer reports os.stat's ValueError as a bad parameter
            )

        def _leaf(self, v: Any, param: Any, ctx: Any) -> Any:
            if self.leaf is str:
                return v
            info = self.parameter_info
            if isinstance(v, Path):
                return coerce_cli_path(v, info, path_type=Path, param=param, ctx=ctx)
            text = coerce_cli_path(v, info, path_type=None, param=param, ctx=ctx)
            return Path(cast(str, text))  # a str in, a str out (path_type None)

    def plain_text(descriptor: TypeDescriptor) -> PlainText | None:
        """`PlainText` for a parameter annotated `str`, `Path`, `bool` or a list of one that
        has no custom parser, no file type and no other path type; None for any other."""
        annotation, info = descriptor.annotation, descriptor.parameter_info
        is_list = get_origin(annotation) is list
        leaf = get_args(annotation)[0] if is_list else annotation
        if leaf not in (str, Path, bool) or info.parser is not None or descriptor.is_file:
            return None
        if leaf is Path and info.path_type is not None:
            return None
        return PlainText(info, annotation, descriptor=descriptor, leaf=leaf, is_list=is_list)


def plain_parameters(params: list[Any]) -> None:
    """Give typer parameters `PlainText` coercion where it applies (before they are parsed)."""
    if not TYPER_COERCION:
        return
    for param in params:
        descriptor = getattr(param, "type_descriptor", None)
        if descriptor is not None and getattr(param, "_runtime_param", 1) is None:
            param._runtime_param = plain_text(descriptor)


class _Markdown:
    """Stands in for `rich.markdown.Markdown` in typer's help renderer, which imports it (with
    markdown-it) but uses it only in markdown help (occplan's is rich markup): made on first use."""

    def __new__(cls, *args: Any, **kwargs: Any) -> Any:
        from rich.markdown import Markdown

        return Markdown(*args, **kwargs)


class _Traceback:
    """Stands in for `rich.traceback.Traceback` in typer's help renderer, which imports it (with
    pygments and attrs) for pretty tracebacks (occplan turns them off): made on first use."""

    @classmethod
    def from_exception(cls, *args: Any, **kwargs: Any) -> Any:
        from rich.traceback import Traceback

        return Traceback.from_exception(*args, **kwargs)


def load_help_renderer() -> None:
    """Import `typer.rich_utils` with `_Markdown` and `_Traceback` in place of the rich modules it
    does not use for occplan's help: a third of `occplan --help`'s start-up. The stand-ins are in
    `sys.modules` only while it imports, so any later import of those modules gets rich's own."""
    if "typer.rich_utils" in sys.modules:
        return
    stand_ins = {}
    for name, attribute, stand_in in (
        ("rich.markdown", "Markdown", _Markdown),
        ("rich.traceback", "Traceback", _Traceback),
    ):
        if name not in sys.modules:
            stand_ins[name] = ModuleType(name)
            stand_ins[name].__dict__[attribute] = stand_in
    sys.modules.update(stand_ins)
    try:
        import typer.rich_utils  # noqa: F401
    finally:
        for name, module in stand_ins.items():
            if sys.modules.get(name) is module:
                del sys.modules[name]


class _PlainParsing:
    """For a typer command or group: text, path and flag parameters coerced by `PlainText`, and
    the help renderer loaded without what it does not use (`load_help_renderer`)."""

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
        plain_parameters(self.get_params(ctx))  # type: ignore[attr-defined]
        return super().parse_args(ctx, args)  # type: ignore[misc]

    def format_help(self, ctx: Any, formatter: Any) -> Any:
        load_help_renderer()
        return super().format_help(ctx, formatter)  # type: ignore[misc]


class PlainCommand(_PlainParsing, TyperCommand):
    """typer's command with `_PlainParsing`."""


class OccplanGroup(_PlainParsing, TyperGroup):
    """typer's group (its own parameters) with `_PlainParsing`."""


class OccplanTyper(typer.Typer):
    """`typer.Typer` whose groups and commands are `OccplanGroup` and `PlainCommand`: help, usage
    errors and every value are typer's own; only their coercion skips pydantic where it can."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(cls=kwargs.pop("cls", OccplanGroup), **kwargs)

    def command(self, *args: Any, **kwargs: Any) -> Any:
        return super().command(*args, cls=kwargs.pop("cls", PlainCommand), **kwargs)


app = OccplanTyper(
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
