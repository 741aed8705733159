"""Every script in examples/ runs to completion (exit 0) with its default arguments."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).resolve().parent.parent / "examples").glob("*.py"))

#: What a user must see in an example's output, and the files it must leave (relative to its cwd).
EXPECTED = {
    "plan_and_check": (
        ("recommended: ", "planner's estimate", "re-simulated on 3 new worlds", "meets the target"),
        ("plan-example/report/report.html", "plan-example/report/placement.csv"),
    ),
}


def test_there_are_examples() -> None:
    assert any(p.name == "room_regions.py" for p in EXAMPLES)


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs(script: Path, tmp_path: Path) -> None:
    out = subprocess.run(
        [sys.executable, str(script)],
        capture_output=True,
        text=True,
        cwd=tmp_path,  # examples must not depend on the working directory
        timeout=300,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip(), "an example should print what it shows"
    assert "Traceback" not in out.stderr
    lines, files = EXPECTED.get(script.stem, ((), ()))
    for text in lines:
        assert text in out.stdout, (text, out.stdout[-2000:])
    for name in files:
        assert (tmp_path / name).is_file(), name


def test_room_regions_example_on_every_sample_room(monkeypatch, capsys) -> None:
    """The regions example on every bundled room, by name (in-process: the subprocess test above
    covers the script as a user runs it)."""
    import runpy

    from occplan.model.bundled import bundled_rooms
    from occplan.model.room import load_room

    script = next(p for p in EXAMPLES if p.name == "room_regions.py")
    for name in bundled_rooms():
        monkeypatch.setattr(sys, "argv", [str(script), name, "--cameras", "4"])
        runpy.run_path(str(script), run_name="__main__")
        out = capsys.readouterr().out
        assert out.startswith(repr(load_room(name).name)), name
        assert "seen by 0 / 1 / 2 / 3+ cameras" in out, name
