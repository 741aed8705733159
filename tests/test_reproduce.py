"""The paper's figures: curve helpers, the lab path, and quick reproductions end to end."""

from __future__ import annotations

import csv
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import shapely

from occplan.cli import main
from occplan.engine.paper import (
    COLUMNS,
    FIG15_STEPS,
    QUICK_FIDELITY,
    Context,
    crossing_with_diagonal,
    fig15,
    lab_path,
    required_rmse_occ,
)
from occplan.engine.store import ResultStore
from occplan.model.room import load_room

ROOMS = Path(__file__).resolve().parent.parent / "rooms"


def cli(*args: str) -> int:
    """Run the occplan command in this process; its exit code."""
    try:
        main(list(args))
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


def test_crossing_with_the_diagonal_interpolates_the_first_crossing():
    x = np.array([0.0, 2.0, 4.0, 8.0, 20.0])
    y = 3.0 + 0.25 * x  # meets y = x at x = 4 exactly
    assert crossing_with_diagonal(x, y) == pytest.approx(4.0)
    y2 = np.array([3.0, 3.5, 3.9, 5.0, 7.0])  # crosses between x = 2 and x = 4
    g0, g1 = 3.5 - 2.0, 3.9 - 4.0
    assert crossing_with_diagonal(x, y2) == pytest.approx(2.0 + 2.0 * g0 / (g0 - g1))
    assert math.isnan(crossing_with_diagonal(x, x + 1.0))


def test_required_prior_accuracy():
    x = np.array([0.0, 2.0, 6.0, 21.0])
    assert required_rmse_occ(x, np.array([2.0, 2.5, 3.5, 6.0]), 3.0) == pytest.approx(
        (4.0, "reached")
    )
    assert required_rmse_occ(x, np.array([3.2, 4, 5, 6]), 3.0)[1] == "unreachable"
    assert required_rmse_occ(x, np.array([1.0, 1.5, 2, 2.5]), 3.0) == (21.0, "no-prior-needed")


def test_the_lab_path_is_a_closed_walkable_loop():
    room = load_room(ROOMS / "paper-lab.toml")
    path = lab_path(room)
    assert path.shape == (FIG15_STEPS, 2)
    assert shapely.contains_xy(room.free_floor, path[:, 0], path[:, 1]).all()
    steps = np.linalg.norm(np.diff(np.r_[path, path[:1]], axis=0), axis=1)
    assert steps.max() < 1.05 * steps.mean()  # constant speed, and the last step closes the loop
    loop = shapely.LineString(np.r_[path, path[:1]])
    assert not loop.intersects(room.occluder_union)
    assert shapely.Polygon(path).contains(room.occluder_union)  # it goes around the occluder


def _check_outputs(out: Path, name: str) -> list[dict[str, str]]:
    for ext in ("csv", "png", "md"):
        assert (out / f"{name}.{ext}").stat().st_size > 0
    assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with (out / f"{name}.csv").open() as fh:
        reader = csv.DictReader(fh)
        assert tuple(reader.fieldnames) == COLUMNS[name]
        rows = list(reader)
    assert rows
    return rows


def test_reproduce_fig10_quick_from_the_cli(tmp_path, capsys):
    out = tmp_path / "figs"
    store = tmp_path / "r.sqlite"
    assert cli("reproduce", "fig10", "--quick", "--out", str(out), "--store", str(store)) == 0
    rows = _check_outputs(out, "fig10")
    for r in rows:
        for k in ("rmse_occ", "rmse_tr", "ci95_lo", "ci95_hi"):
            assert math.isfinite(float(r[k])), (k, r)
    assert {r["prior"] for r in rows} >= {"perfect", "none", "sigma-v=8"}
    occ = [float(r["rmse_occ"]) for r in rows]
    assert occ == sorted(occ) and occ[0] == 0.0
    md = (out / "fig10.md").read_text()
    assert "2.35" in md and "3.72" in md and "21.3" in md  # the paper's numbers beside ours
    assert "fig10" in capsys.readouterr().out
    # everything is in the store now: a repeat computes nothing
    with ResultStore(store) as s:
        n = len(s)
    assert cli("reproduce", "fig10", "--quick", "--out", str(out), "--store", str(store)) == 0
    with ResultStore(store) as s:
        assert len(s) == n


def test_reproduce_fig15_smaller_still(tmp_path):
    fid = replace(QUICK_FIDELITY, fig15_runs=1, fig15_n_cameras=(2, 8), fig15_particles=100)
    ctx = Context(out=tmp_path, fidelity=fid)
    res = fig15(ctx)
    rows = _check_outputs(tmp_path, "fig15")
    assert len(rows) == 2 * 3
    for r in rows:
        for k in ("rmse_tr", "rmse_occ", "rmse_max"):
            assert math.isfinite(float(r[k]))
    assert "61.8" in res.markdown.read_text()
