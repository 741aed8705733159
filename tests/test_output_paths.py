"""Every output path of every command is checked before any work starts (issue 12, section 2).

A missing folder, a type the command does not write, a folder where a file is wanted (or the
reverse) and a folder that cannot be written each give one line `error: OPTION PATH: REASON`,
exit code 2, nothing written, and no simulation started: the functions that do the work are
replaced by ones that fail the test if called, and the run must end within a generous bound
although the command asks for ten million steps.
"""

from __future__ import annotations

import json
import os
import pkgutil
import time
from pathlib import Path

import numpy as np
import pytest

import occplan
from occplan.cli import main
from occplan.cli.options import (
    FIGURE_SUFFIXES,
    animation_suffixes,
    check_output_dir,
    check_output_file,
)
from occplan.errors import InputError

ROOM = str(Path(__file__).resolve().parent.parent / "rooms" / "paper-sim-open.toml")
LONG = "10000000"  # steps: the work would take hours

#: The functions that start the work of each command: none may run for a refused path.
WORK = [
    ("occplan.model.world", "simulate_world"),
    ("occplan.engine.track", "track_runs"),
    ("occplan.model.visibility", "build_visibility"),
    ("occplan.planning.plan", "plan"),
    ("occplan.engine.sweep", "run_sweep"),
    ("occplan.output.paper_figures", "reproduce_figures"),
    ("occplan.model.importers", "read_floor_plan"),
    ("occplan.engine.store", "open_store"),
]

#: (command line before the option, option, kind, suffix of a good name, checks the suffix)
FILE_OPTIONS = [
    (["simulate", ROOM, "--steps", LONG], "-o", ".npz", True),
    (["simulate", ROOM, "--steps", LONG], "--plot", ".png", True),
    (["simulate", ROOM, "--steps", LONG], "--animate", ".gif", True),
    (["track", ROOM, "--steps", LONG, "--particles", "10"], "--plot", ".png", True),
    (["show", ROOM], "-o", ".png", True),
    (["import", "{src}"], "-o", ".toml", True),
    (["plan", ROOM, "--target-rmse", "5", "--fidelity", "quick"], "--store", ".sqlite", False),
    (["sweep", ROOM, "--runs", "1", "--steps", LONG], "--store", ".sqlite", False),
    (["reproduce", "fig10", "--quick"], "--store", ".sqlite", False),
    (["store", "export", "--store", "{store}"], "-o", ".csv", False),
    (["store", "prune", "--outdated"], "--store", ".sqlite", False),
]
DIR_OPTIONS = [
    (["plan", ROOM, "--target-rmse", "5", "--fidelity", "quick"], "--report"),
    (["sweep", ROOM, "--runs", "1", "--steps", LONG], "--out"),
    (["reproduce", "fig10", "--quick"], "--out"),
]


@pytest.fixture(scope="module", autouse=True)
def _every_module_imported_first():
    """Import the whole package before any work function is replaced, so that no module is first
    imported (binding the stand-in by `from ... import`) while it is."""
    for m in pkgutil.walk_packages(occplan.__path__, "occplan."):
        if not m.name.endswith("__main__"):
            __import__(m.name)


def _unwritable(tmp_path: Path) -> Path:
    """A folder this process cannot write: a read-only one, or, as root (whom permissions do not
    stop), /proc, where no file can be created."""
    if os.geteuid() == 0:
        if not Path("/proc/self").is_dir():
            pytest.skip("running as root without /proc: no unwritable folder to test with")
        return Path("/proc")
    d = tmp_path / "readonly"
    d.mkdir()
    d.chmod(0o555)
    return d


def _cases():
    for head, option, suffix, typed in FILE_OPTIONS:
        name = f"{head[0]}{'-' + head[1] if head[0] == 'store' else ''} {option}"
        yield pytest.param(
            head, option, "missing/x" + suffix, "does not exist", id=f"{name} missing"
        )
        yield pytest.param(head, option, "@dir:x" + suffix, "is a folder", id=f"{name} folder")
        yield pytest.param(head, option, "@ro:x" + suffix, "not writable", id=f"{name} unwritable")
        if typed:
            yield pytest.param(head, option, "x.txt", "unsupported file type", id=f"{name} type")
    for head, option in DIR_OPTIONS:
        name = f"{head[0]} {option}"
        yield pytest.param(head, option, "missing/out", "does not exist", id=f"{name} missing")
        yield pytest.param(head, option, "@file:out", "is a file", id=f"{name} file")
        yield pytest.param(head, option, "@ro:out", "not writable", id=f"{name} unwritable")


def _tree(root: Path) -> list[tuple[str, int, int]]:
    """Every path under root with, for files, size and modification time (a folder's own time
    moves when the writability probe creates and removes its file, which leaves nothing)."""
    return sorted(
        (
            str(p.relative_to(root)),
            *((p.stat().st_size, p.stat().st_mtime_ns) if p.is_file() else (-1, 0)),
        )
        for p in root.rglob("*")
    )


def _source(tmp_path: Path) -> Path:
    src = tmp_path / "plan.geojson"
    ring = [[0, 0], [10, 0], [10, 8], [0, 8], [0, 0]]
    feat = {"type": "Feature", "properties": {"role": "floor"}}
    feat["geometry"] = {"type": "Polygon", "coordinates": [ring]}
    src.write_text(json.dumps({"type": "FeatureCollection", "features": [feat]}))
    return src


@pytest.mark.parametrize(("head", "option", "target", "reason"), list(_cases()))
def test_a_bad_output_path_fails_first_in_one_line(
    head, option, target, reason, tmp_path, monkeypatch, capsys
):
    inputs = tmp_path / "inputs"
    inputs.mkdir()
    src = _source(inputs)
    store = inputs / "s.sqlite"
    from occplan.engine.store import ResultStore

    ResultStore(store).close()
    work = tmp_path / "work"
    work.mkdir()
    if target.startswith("@dir:"):
        path = work / target[5:]
        path.mkdir()
    elif target.startswith("@file:"):
        path = work / target[6:]
        path.write_text("keep me\n")
    elif target.startswith("@ro:"):
        path = _unwritable(tmp_path) / target[4:]
    else:
        path = work / target
    for module, name in WORK:

        def started(*a, _name=name, **k):
            raise AssertionError(f"{_name} ran before the output path was checked")

        monkeypatch.setattr(f"{module}.{name}", started)
    monkeypatch.chdir(work)
    before = _tree(tmp_path)
    argv = [a.format(src=src, store=store) for a in head] + [option, str(path)]
    t0 = time.perf_counter()
    code = 0
    try:
        main(argv)
    except SystemExit as exc:
        code = int(exc.code or 0)
    elapsed = time.perf_counter() - t0
    _, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1, err
    assert lines[0].startswith(f"error: {option} {path}: "), lines[0]
    assert reason in lines[0], lines[0]
    assert _tree(tmp_path) == before  # nothing written, not even an empty folder
    assert elapsed < 5.0  # generous: the check itself takes milliseconds


def test_simulate_writes_exactly_the_trace_path_given(tmp_path):
    """numpy appends `.npz` to a name without it; the trace goes where the user said, and a
    simulate -o without .npz is refused rather than written elsewhere."""
    from occplan.model.room import load_room
    from occplan.model.world import WorldTrace, simulate_world

    room = load_room(ROOM)
    trace = simulate_world(room, "c1", 3, 5, 0)
    target = tmp_path / "trace.bin"
    trace.save_npz(target)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trace.bin"]
    back = WorldTrace.load_npz(target)
    assert np.array_equal(back.object_positions, trace.object_positions)


def test_good_paths_pass_and_the_checks_write_nothing(tmp_path):
    (tmp_path / "existing.png").write_bytes(b"old")
    (tmp_path / "out").mkdir()
    before = _tree(tmp_path)
    check_output_file(tmp_path / "new.png", "--plot", FIGURE_SUFFIXES)
    check_output_file(tmp_path / "existing.png", "--plot", FIGURE_SUFFIXES)
    check_output_file(tmp_path / "EXISTING.PNG".lower(), "--plot", (".png",))
    check_output_dir(tmp_path / "out", "--out")
    check_output_dir(tmp_path / "new-out", "--out")
    check_output_file(None, "--plot")
    assert _tree(tmp_path) == before
    assert (tmp_path / "existing.png").read_bytes() == b"old"


def test_figure_types_are_what_matplotlib_saves():
    """The accepted figure types are the canvas's, less .pgf (it needs LaTeX)."""
    from matplotlib.backend_bases import FigureCanvasBase

    canvas = {f".{e}" for e in FigureCanvasBase.get_supported_filetypes()}
    assert set(FIGURE_SUFFIXES) == canvas - {".pgf"}
    with pytest.raises(InputError, match="unsupported file type '.pgf'"):
        check_output_file(Path("x.pgf"), "--plot", FIGURE_SUFFIXES)


def test_every_accepted_animation_type_is_written(tmp_path):
    """Each suffix --animate accepts is one the animation writer really writes (two frames)."""
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.figure import Figure

    assert ".gif" in animation_suffixes()
    for suffix in animation_suffixes():
        fig = Figure(figsize=(1, 1))
        fig.add_subplot().plot([0, 1])
        anim = FuncAnimation(fig, lambda t: (), frames=2)
        anim.save(tmp_path / f"a{suffix}", writer=PillowWriter(fps=2), dpi=20)
        assert (tmp_path / f"a{suffix}").stat().st_size > 0
