"""The paper's figures 9-13 and 15 as files: `figN.csv`, `figN.png` (drawn like the paper's) and
`figN.md` (our numbers beside every number the paper states), from the engine's experiments.

    from occplan.output.paper_figures import reproduce_figures
    done = reproduce_figures(["fig10"], "out", fidelity="quick")   # [FigureOutput]

The experiments and their analysis are `occplan.engine.paper`; drawing `paper_drawing`; Markdown
and headlines `paper_markdown`.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from occplan.engine.executors import LocalExecutor
from occplan.engine.fidelity import Fidelity, fidelity_of
from occplan.engine.paper import FIGURE_EXPERIMENTS, FIGURES, PaperExperiments
from occplan.engine.paper_analysis import FigureResult
from occplan.engine.store import ResultStore
from occplan.errors import ParameterError
from occplan.output.paper_drawing import draw_figure
from occplan.output.paper_markdown import figure_headline, figure_markdown
from occplan.output.progress import RichProgress

__all__ = ["COLUMNS", "FIGURES", "FigureOutput", "reproduce_figures", "write_figure"]

_CURVE = ("n_cameras", "prior", "rmse_tr", "ci95_lo", "ci95_hi", "rmse_occ", "rmse_max", "runs")

#: Columns of each figure's CSV (fields of the result's rows).
COLUMNS: dict[str, tuple[str, ...]] = {
    "fig9": _CURVE,
    "fig10": ("prior", "sigma_v", "rmse_occ", "rmse_tr", "ci95_lo", "ci95_hi", "runs"),
    "fig11": (
        "reading",
        "target_rmse_tr",
        "n_cameras",
        "required_rmse_occ",
        "status",
        "rmse_tr_perfect",
        "rmse_tr_none",
        "rmse_max",
    ),
    "fig12": ("occluders", "prior", "rmse_tr", "ci95_lo", "ci95_hi", "runs"),
    "fig13": (
        "n_cameras",
        "prior",
        "likelihood_ms_per_step",
        "relative_time",
        "two_pow_n_relative",
    ),
    "fig15": _CURVE,
}


@dataclass(frozen=True)
class FigureOutput:
    """The files written for one figure, its headline and the analysis they show."""

    name: str
    csv: Path
    png: Path
    markdown: Path
    headline: str
    result: FigureResult


def _csv_value(v: Any) -> Any:
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.6g}"
    return v


def write_csv(path: Path, columns: Sequence[str], rows: Sequence[Any]) -> None:
    """One line per row dataclass, `columns` of it; floats with 6 significant digits, NaN empty."""
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(columns), extrasaction="ignore")
        w.writeheader()
        for row in rows:
            d = dataclasses.asdict(row)
            w.writerow({k: _csv_value(d.get(k)) for k in columns})


def write_figure(result: FigureResult, out: str | Path, command: str | None = None) -> FigureOutput:
    """Write `result`'s CSV, PNG and Markdown into `out`; `command` (e.g. how the CLI reruns it)
    goes into the Markdown."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    name = result.name
    csv_path, png, md = out / f"{name}.csv", out / f"{name}.png", out / f"{name}.md"
    write_csv(csv_path, COLUMNS[name], result.rows)
    draw_figure(result).savefig(png, dpi=120)
    md.write_text(figure_markdown(result, command))
    return FigureOutput(name, csv_path, png, md, figure_headline(result), result)


def reproduce_figures(
    names: Sequence[str],
    out: str | Path,
    *,
    fidelity: str | Fidelity | None = None,
    quick: bool = False,
    store: ResultStore | None = None,
    executor: Any = None,
    workers: int | None = None,
    progress: bool = False,
    console: Any = None,
    rooms_dir: str | Path | None = None,
    base_seed: int = 0,
    command: str | None = None,
) -> list[FigureOutput]:
    """Reproduce the named figures (of `FIGURES`) into `out`, one executor for all of them.

    `fidelity` is a level (quick, standard, paper) or a `Fidelity`; None means "paper", or "quick"
    with `quick=True`. Without an `executor`, a local pool of `workers` processes is made and
    closed here. `progress` shows a rich bar per sweep on `console`. `command` is a template with
    `{fig}` naming how to rerun a figure, written into its Markdown."""
    unknown = [n for n in names if n not in FIGURE_EXPERIMENTS]
    if unknown:
        raise ParameterError("names", f"unknown figure {unknown[0]!r}; use {', '.join(FIGURES)}")
    fid = fidelity_of(("quick" if quick else "paper") if fidelity is None else fidelity)
    own = executor is None
    ex = LocalExecutor(workers) if own else executor
    exp = PaperExperiments(
        fidelity=fid,
        store=store,
        executor=ex,
        progress=(lambda label: RichProgress(label, console)) if progress else None,
        rooms_dir=Path(rooms_dir) if rooms_dir else None,
        base_seed=base_seed,
    )
    try:
        outputs = []
        for n in names:
            result = FIGURE_EXPERIMENTS[n](exp)
            outputs.append(write_figure(result, out, command.format(fig=n) if command else None))
    finally:
        if own:
            ex.close()
    return outputs
