"""The paper's figures: curve helpers, the lab path, and quick reproductions end to end (the
Markdown and the headline say what the CSV holds)."""

from __future__ import annotations

import csv
import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import shapely

import occplan
from occplan.cli import main
from occplan.engine.fidelity import FIDELITIES
from occplan.engine.paper import PaperExperiments, fig15, lab_path
from occplan.engine.paper_analysis import (
    FIG15_STEPS,
    crossing_with_diagonal,
    required_rmse_occ,
)
from occplan.engine.store import ResultStore
from occplan.model.room import load_room
from occplan.output.paper_figures import COLUMNS, write_figure

SQRT2 = math.sqrt(2.0)


def cli(*args: str) -> int:
    """Run the occplan command in this process; its exit code."""
    try:
        main(list(args))
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


def md_tables(text: str) -> list[list[dict[str, str]]]:
    """Every Markdown table of `text`, as rows of header -> cell."""
    tables, lines = [], text.splitlines()
    i = 0
    while i < len(lines):
        if lines[i].startswith("|") and i + 1 < len(lines) and lines[i + 1].startswith("|---"):
            head = [c.strip() for c in lines[i].strip("|").split("|")]
            rows, i = [], i + 2
            while i < len(lines) and lines[i].startswith("|"):
                cells = [c.strip() for c in lines[i].strip("|").split("|")]
                rows.append(dict(zip(head, cells, strict=True)))
                i += 1
            tables.append(rows)
        else:
            i += 1
    return tables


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
    # the target met exactly at a level is still met there; the curve leaves it just after
    assert required_rmse_occ(x, np.array([2.0, 3.0, 4.0, 6.0]), 3.0) == pytest.approx(
        (2.0, "reached")
    )


def test_the_lab_path_is_a_closed_walkable_loop(rooms_dir):
    room = load_room(rooms_dir / "paper-lab.toml")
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


def _num(text: str) -> float:
    return float(re.match(r"-?[0-9.]+", text).group(0))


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
    by_prior = {r["prior"]: r for r in rows}

    md = (out / "fig10.md").read_text()
    assert "Command: `occplan reproduce fig10 --quick`" in md and "fidelity `quick`" in md
    versus, per_run = md_tables(md)
    # the per-configuration table shows the CSV's numbers
    assert [r["configuration"] for r in per_run] == [r["prior"] for r in rows]
    for m, c in zip(per_run, rows, strict=True):
        assert int(m["runs"]) == int(c["runs"])
        assert float(m["RMSE_tr"]) == pytest.approx(float(c["rmse_tr"]), abs=0.0051)
        assert float(m["RMSE_occ"]) == pytest.approx(float(c["rmse_occ"]), abs=0.0051)
        # one way to write an interval: `lo–hi` with an en dash, both bounds at or above zero
        lo, hi = (
            float(v) for v in re.fullmatch(r"(\d+\.\d\d)\u2013(\d+\.\d\d)", m["95% CI"]).groups()
        )
        assert (lo, hi) == pytest.approx((float(c["ci95_lo"]), float(c["ci95_hi"])), abs=0.0051)
        assert 0.0 <= float(c["ci95_lo"]) <= float(c["rmse_tr"]) <= float(c["ci95_hi"])
    # the comparison with the paper is computed from the same curve
    ours = {r["quantity"]: r for r in versus}
    perfect, none = float(by_prior["perfect"]["rmse_tr"]), float(by_prior["none"]["rmse_tr"])
    ratio = none / perfect
    cross = crossing_with_diagonal(np.array(occ), np.array([float(r["rmse_tr"]) for r in rows]))
    assert float(ours["RMSE_tr none / perfect"]["ours (2-D RMSE)"]) == pytest.approx(
        ratio, abs=0.006
    )
    assert float(ours["RMSE_tr, no priors"]["ours (2-D RMSE)"]) == pytest.approx(none, abs=0.006)
    rmse_max = float(by_prior["none"]["rmse_occ"])  # no priors sit at RMSE_max
    assert float(ours["RMSE_max (no static occluder)"]["ours ÷ √2 (per axis)"]) == pytest.approx(
        rmse_max / SQRT2, abs=0.006
    )
    crossing_cell = ours["RMSE_tr = RMSE_occ at"]["ours (2-D RMSE)"]
    if math.isfinite(cross):
        assert float(crossing_cell) == pytest.approx(cross, abs=0.006)
    else:
        assert crossing_cell == "-"
    # and so is the headline the command prints
    printed = " ".join(capsys.readouterr().out.split())  # the console wraps long lines
    head = re.search(r"none/perfect (\S+) \(paper 2.35\), crossing (\S+) per axis", printed)
    assert head, printed
    assert float(head.group(1)) == pytest.approx(ratio, abs=0.006)
    if math.isfinite(cross):
        assert float(head.group(2)) == pytest.approx(cross / SQRT2, abs=0.006)

    # everything is in the store now: a repeat computes nothing
    with ResultStore(store) as s:
        n = len(s)
    assert cli("reproduce", "fig10", "--quick", "--out", str(out), "--store", str(store)) == 0
    with ResultStore(store) as s:
        assert len(s) == n


def test_reproduce_fig15_smaller_still(tmp_path):
    quick = FIDELITIES["quick"]
    effort = replace(quick.figures, fig15_runs=1, fig15_n_cameras=(2, 8), fig15_particles=100)
    result = fig15(PaperExperiments(replace(quick, figures=effort)))
    done = write_figure(result, tmp_path)
    rows = _check_outputs(tmp_path, "fig15")
    assert len(rows) == 2 * 3
    for r in rows:
        for k in ("rmse_tr", "rmse_occ", "rmse_max"):
            assert math.isfinite(float(r[k]))
    md = done.markdown.read_text()
    assert "Command:" not in md  # no command line through the Python API
    versus, by_n = md_tables(md)
    # the N x prior table holds the CSV's RMSE_tr
    csv_tr = {(int(r["n_cameras"]), r["prior"]): float(r["rmse_tr"]) for r in rows}
    assert {int(m["N"]) for m in by_n} == {2, 8}
    for m in by_n:
        for prior in result.priors:
            assert float(m[prior]) == pytest.approx(csv_tr[(int(m["N"]), prior)], abs=0.0051)
    # RMSE_max beside the paper's and in the headline: the mean over the CSV's configurations
    rmax = float(np.mean([float(r["rmse_max"]) for r in rows]))
    assert float(versus[0]["ours (2-D RMSE)"]) == pytest.approx(rmax, abs=0.051)
    head = re.match(r"per axis: RMSE_max (\S+) in", done.headline)
    assert float(head.group(1)) == pytest.approx(rmax / SQRT2, abs=0.051)
    assert result.sigma_v > 0 and f"sigma-v={result.sigma_v:g}" in {r["prior"] for r in rows}


PYPLOT_OR_BACKEND = re.compile(
    r"^\s*(import matplotlib\.pyplot|from matplotlib import .*\bpyplot\b|from matplotlib\.pyplot "
    r"import)|\bmatplotlib\.use\(",
    re.MULTILINE,
)


def test_no_module_sets_the_matplotlib_backend_or_uses_pyplot():
    """Importing occplan leaves a caller's matplotlib alone: no `matplotlib.use`, no pyplot (its
    figure manager is global state); figures are `matplotlib.figure.Figure` objects."""
    package = Path(occplan.__file__).parent
    offenders = [
        f"{path.relative_to(package)}: {m.group(0).strip()}"
        for path in sorted(package.rglob("*.py"))
        for m in PYPLOT_OR_BACKEND.finditer(path.read_text(encoding="utf-8"))
    ]
    assert not offenders
    assert PYPLOT_OR_BACKEND.search('import matplotlib\nmatplotlib.use("Agg")\n')
    assert PYPLOT_OR_BACKEND.search("    import matplotlib.pyplot as plt\n")
