"""An instant CLI (issue 17): `occplan --help`, every command's help and `occplan validate ROOM`
start without loading the numerical stack they do not use (numba, matplotlib, dask, cvxpy,
scipy.stats, trimesh, ezdxf), each of which costs a user a tenth of a second or more per call, nor
pydantic (typer 0.29 coerces parameters through pydantic; occplan's `PlainText` does it without
for text, paths and flags, with typer's own values and errors, checked here against typer's).

The check is what the interpreter itself reports (`python -X importtime`), in a fresh process of
this source tree: not a timing, so it cannot flake on a loaded machine.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Packages a start-up that does not simulate, optimise, draw or import CAD must not load.
HEAVY = (
    "numba",
    "matplotlib",
    "dask",
    "distributed",
    "cvxpy",
    "scipy.stats",
    "trimesh",
    "ezdxf",
    "pydantic",
)
#: Help reads no room either: nothing numerical at all; nor what typer's help renderer imports but
#: does not use for rich-markup help without pretty tracebacks (markdown, syntax highlighting).
HELP_ALSO = (
    "numpy",
    "shapely",
    "scipy",
    "rich.markdown",
    "markdown_it",
    "rich.syntax",
    "pygments",
    "rich.traceback",
)
COMMANDS = (
    "validate",
    "rooms",
    "import",
    "show",
    "regions",
    "sweep",
    "store",
    "store info",
    "store export",
    "store prune",
    "export",
    "reproduce",
    "plan",
    "track",
    "simulate",
    "priors",
)


def _imported(*args: str, tmp_path: Path) -> tuple[set[str], str]:
    """The modules a fresh `python -X importtime ARGS` imports, and what it printed."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "COLUMNS": "120"}
    p = subprocess.run(
        [sys.executable, "-X", "importtime", *args],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    names = {
        line.rsplit("|", 1)[-1].strip()
        for line in p.stderr.splitlines()
        if line.startswith("import time:")
    }
    return names, p.stdout


def _loaded(names: set[str], packages: tuple[str, ...]) -> list[str]:
    return [pkg for pkg in packages if any(n == pkg or n.startswith(pkg + ".") for n in names)]


def test_help_loads_nothing_numerical(tmp_path: Path) -> None:
    names, out = _imported("-m", "occplan", "--help", tmp_path=tmp_path)
    assert "Usage: occplan" in out and "validate" in out
    assert _loaded(names, HEAVY + HELP_ALSO) == []


def test_every_commands_help_loads_nothing_numerical(tmp_path: Path) -> None:
    """One process renders every command's help (typer builds them all on each call)."""
    calls = "; ".join(f"main({c.split() + ['--help']!r})" for c in COMMANDS)
    names, out = _imported("-c", f"from occplan.cli import main; {calls}", tmp_path=tmp_path)
    assert out.count("Usage: occplan") == len(COMMANDS)
    assert _loaded(names, HEAVY + HELP_ALSO) == []


@pytest.mark.parametrize("room", ["rooms/paper-sim.toml", "paper-sim"])
def test_validate_loads_only_the_room_loader(tmp_path: Path, room: str) -> None:
    """`validate` needs the room loader (shapely) and nothing that simulates or optimises."""
    arg = str(ROOT / room) if room.endswith(".toml") else room
    names, out = _imported("-m", "occplan", "validate", arg, tmp_path=tmp_path)
    assert out.startswith("OK ") and "8 mounts" in out
    assert "shapely" in names  # the loader did run: the check below is not vacuous
    assert _loaded(names, HEAVY) == []


def _outcome(runtime_param, value, param):  # noqa: ANN001
    """What a coercion gives: the value, or the error's type and message."""
    try:
        return ("value", runtime_param.coerce(value, param=param, ctx=None))
    except Exception as exc:  # noqa: BLE001  any error must match typer's own
        return (type(exc).__name__, str(exc))


def test_plain_coercion_gives_typers_values_and_errors(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """`PlainText` (no pydantic) against typer's own pydantic coercion: same values, same errors,
    for text, paths and lists of them, with the path checks typer offers."""
    from typer._coercion import build_runtime_param, resolve_type_descriptor
    from typer.models import ArgumentInfo, OptionInfo

    from occplan.cli.app import plain_text

    (tmp_path / "room.toml").write_text("x")
    (tmp_path / "sub").mkdir()
    paths = [
        "room.toml",
        "./room.toml",
        "sub",
        "sub/",
        "sub/.",
        "room.toml/",
        "nope.toml",
        "sub//../room.toml",
        "",
        ".",
        "-",
        "a\x00b",
        Path("room.toml"),
        Path("sub"),
    ]
    infos = [
        ArgumentInfo(),
        OptionInfo(),
        OptionInfo(exists=True),
        OptionInfo(dir_okay=False),
        OptionInfo(file_okay=False),
        OptionInfo(resolve_path=True),
        OptionInfo(allow_dash=True, exists=True),
    ]
    cases = [(str, ["x", "", "room.toml"]), (Path, paths)]
    monkeypatch.chdir(tmp_path)
    kinds = set()
    for leaf, values in cases:
        for annotation, wrap in ((leaf, lambda v: v), (list[leaf], lambda v: (v, v))):
            for info in infos:
                desc = resolve_type_descriptor(annotation, info)
                plain, typers = plain_text(desc), build_runtime_param(desc)
                param = SimpleNamespace(multiple=False, nargs=-1 if desc.is_list else 1)
                assert plain is not None
                for v in values:
                    got = _outcome(plain, wrap(v), param)
                    want = _outcome(typers, wrap(v), param)
                    assert got == want, (annotation, vars(info), v)
                    kinds.add(got[0])
    assert kinds == {"value", "BadParameter"}, kinds  # both were compared


def test_help_renderer_stand_ins_leave_rich_whole(tmp_path: Path) -> None:
    """After `occplan --help` (typer's renderer loaded with stand-ins), rich's markdown and
    traceback modules still import as rich's own, and typer's renderer still makes real ones."""
    code = """
from occplan.cli import main
main(["--help"])
import rich.markdown, rich.traceback, typer.rich_utils as ru
assert type(ru.Markdown("**x**")) is rich.markdown.Markdown
try:
    1 / 0
except ZeroDivisionError as exc:
    assert type(ru.Traceback.from_exception(type(exc), exc, None)) is rich.traceback.Traceback
print("rich whole")
"""
    names, out = _imported("-c", code, tmp_path=tmp_path)
    assert "rich whole" in out and "markdown_it" in names
