"""An instant CLI (issue 17): `occplan --help`, every command's help and `occplan validate ROOM`
start without loading the numerical stack they do not use (numba, matplotlib, dask, cvxpy,
scipy.stats, trimesh, ezdxf), each of which costs a user a tenth of a second or more per call.

The check is what the interpreter itself reports (`python -X importtime`), in a fresh process of
this source tree: not a timing, so it cannot flake on a loaded machine.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Packages a start-up that does not simulate, optimise, draw or import CAD must not load.
HEAVY = ("numba", "matplotlib", "dask", "distributed", "cvxpy", "scipy.stats", "trimesh", "ezdxf")
#: Help reads no room either: nothing numerical at all.
HELP_ALSO = ("numpy", "shapely", "scipy")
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
