"""CLI command `track`: R full runs (world, priors, ASIR tracker) and their RMSE_tr. Thin layer over
occplan.engine.track (parse, call `track_runs`, print the table or JSON, draw run 0)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import typer
from rich.markup import escape
from rich.table import Table

from occplan.cli.app import app, console, err_console
from occplan.cli.options import (
    FIGURE_SUFFIXES,
    CamerasOpt,
    ErfOpt,
    OccludersOpt,
    OcclusionRegionOpt,
    PerfectSoftnessOpt,
    RobustPriorsOpt,
    RoomArg,
    check_output_file,
    tracker_options,
)
from occplan.output.format import format_interval, format_number


@app.command("track")
def track_command(
    room_path: RoomArg,
    cameras: CamerasOpt = None,
    occluders: OccludersOpt = None,
    prior: str = typer.Option(
        "none", "--prior", "-p", help="Occluder priors: none, perfect, sigma-v=S or visual-hull."
    ),
    particles: int = typer.Option(1000, "--particles", "-l", help="Particles L."),
    steps: int = typer.Option(4000, "--steps", "-t", help="Time steps T per run."),
    runs: int = typer.Option(1, "--runs", "-r", help="Runs R (run r uses seed run_seed(K, r))."),
    seed: int = typer.Option(0, "--seed", help="Base seed K."),
    resampler: str = typer.Option(
        "systematic", "--resampler", help="systematic, stratified, residual or multinomial."
    ),
    occlusion_region: str = OcclusionRegionOpt,
    robust_priors: bool = RobustPriorsOpt,
    erf: str = ErfOpt,
    perfect_softness: float = PerfectSoftnessOpt,
    json_out: bool = typer.Option(False, "--json", help="Print the result as JSON."),
    plot: Path = typer.Option(
        None, "--plot", help="Plot run 0: plan, true path, estimate, unseen steps (PNG, SVG, PDF)."
    ),
) -> None:
    """Track the object through R simulated runs (paper sections 4-5) and report RMSE_tr, the RMS of
    the 2-D tracking error over all steps, with a 95% interval over runs."""
    check_output_file(plot, "--plot", FIGURE_SUFFIXES)  # before any work
    options = tracker_options(occlusion_region, robust_priors, erf, perfect_softness)
    from occplan.engine.track import track_runs
    from occplan.model.bundled import resolve_room_path
    from occplan.model.room import load_room
    from occplan.output.progress import TrackBars
    from occplan.tracking.filter import MODEL_FIELDS, TrackerSettings

    room = load_room(resolve_room_path(room_path))
    settings = TrackerSettings(n_particles=particles, resampler=resampler, **options)
    with TrackBars(runs, err_console, disable=json_out and not err_console.is_terminal) as bars:
        summary = track_runs(
            room, cameras, occluders, prior, steps, runs, seed, settings, progress=bars
        )
    mean, lo, hi = summary.rmse_tr
    out = {
        "rmse_tr": mean,
        "rmse_tr_runs": summary.rmse_tr_runs,
        "rmse_tr_ci95": [_finite(lo), _finite(hi)],
        "rmse_occ": summary.rmse_occ,
        "rmse_max": summary.rmse_max,
        "prior": str(summary.prior),
        "cameras": list(summary.cameras),
        "occluders": summary.n_occluders,
        "particles": particles,
        "steps": steps,
        "runs": runs,
        "seed": seed,
        **{k: getattr(settings, k) for k in MODEL_FIELDS},  # the tracker's model (issue 16)
        "derived_seeds": [int(s) for s in summary.seeds],  # run r's world seed, run_seed(seed, r)
        "recoveries": summary.recoveries,
        "seconds": summary.seconds,
        "ms_per_step": summary.ms_per_step,
        "p95_error": _finite(summary.p95_error),
        "track_loss": _finite(summary.track_loss),
        "track_loss_distance": _finite(summary.track_loss_distance),
        "anees": _finite(summary.anees),
        "anees_bounds": [_finite(b) for b in summary.anees_bounds],
        "zones": {
            name: {k: _finite(v) if k != "steps" else v for k, v in z.items()}
            for name, z in summary.zones.items()
        },
    }
    if plot is not None:
        _plot_run(room, summary.first, plot)
    if json_out:
        console.print_json(json.dumps(out))
        return
    table = Table(
        title=f"{room.name}: cameras {','.join(summary.cameras)}, M = {summary.n_occluders}, "
        f"prior {summary.prior}, L = {particles}, T = {steps}, seed {seed}"
    )
    cols = ("run", "RMSE_tr", "P95", "track loss", "ANEES", "RMSE_occ", "unseen", "recoveries")
    for col in (*cols, "ms/step"):
        table.add_column(col, justify="right")
    for r, x in enumerate(summary.results):
        table.add_row(
            str(r),
            f"{x.rmse_tr:.3f}",
            _num(x.p95_error, 3),
            _pct(x.track_loss),
            format_number(x.anees, 3, missing="-"),
            f"{x.rmse_occ:.3f}",
            f"{100 * x.unseen_share:.1f}%",
            str(x.recoveries),
            f"{x.ms_per_step:.2f}",
        )
    console.print(table)
    ci = format_interval(lo, hi, 3, fixed=True)
    ci_txt = f" (95% CI {ci} over {runs} runs)" if math.isfinite(hi) else ""
    console.print(
        f"RMSE_tr = {mean:.3f}{ci_txt}; RMSE_occ = {summary.rmse_occ:.3f}, "
        f"RMSE_max = {summary.rmse_max:.3f} ({room.units})",
        highlight=False,
    )
    lo_a, hi_a = summary.anees_bounds
    console.print(
        f"P95 = {_num(summary.p95_error, 3)}; track loss (error > "
        f"{_num(summary.track_loss_distance, 2)}) = {_pct(summary.track_loss)}; "
        f"ANEES = {format_number(summary.anees, 3, missing='-')} (1 = consistent filter; 95% band "
        f"{format_interval(lo_a, hi_a, 2, fixed=True, missing='-')})",
        highlight=False,
    )
    if summary.zones:
        console.print(_zone_table(summary.zones, room.units))
    if plot is not None:
        console.print(f"wrote plot {escape(str(plot))}", highlight=False)


def _finite(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _num(v: float, digits: int) -> str:
    return format_number(v, digits, fixed=True, missing="-")


def _pct(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{100 * v:.1f}%"


def _zone_table(zones: dict[str, dict[str, float]], units: str) -> Table:
    """One row per zone: mean over runs of its RMSE, P95, DORI probability and steps inside."""
    t = Table(title=f"zones (means over runs, {units})", title_justify="left")
    t.add_column("zone", justify="left")
    for col in ("steps", "RMSE", "P95", "DORI probability"):
        t.add_column(col, justify="right")
    for name, z in zones.items():
        t.add_row(
            escape(name),
            _num(z.get("steps", math.nan), 0),
            _num(z.get("rmse", math.nan), 3),
            _num(z.get("p95", math.nan), 3),
            _pct(z.get("dori_probability", math.nan)),
        )
    return t


def _plot_run(room: Any, detail: Any, path: Path) -> None:
    import numpy as np

    from occplan.output.plot import save_trace_figure, trace_figure, trace_legend

    trace, est = detail.trace, detail.track.estimates
    fig, ax = trace_figure(room, detail.cameras)
    x = trace.object_positions
    ax.plot(x[:, 0], x[:, 1], lw=0.8, color="#c62828", zorder=7, label="true path")
    ax.plot(est[:, 0], est[:, 1], lw=0.8, color="#1565c0", alpha=0.85, zorder=8, label="estimate")
    unseen = ~trace.seen.any(axis=1) if trace.n_cameras else np.ones(len(x), bool)
    if unseen.any():
        ax.scatter(*x[unseen].T, s=5, color="black", zorder=9, label="unseen by every camera")
    trace_legend(ax, detail.cameras)
    r = detail.result
    ax.set_title(
        f"{room.name}\nprior {detail.priors.spec}, M = {trace.n_occluders} people: "
        f"RMSE_tr {r.rmse_tr:.2f} {room.units} over {trace.steps} time steps (run 0)",
        fontsize=9,
    )
    save_trace_figure(fig, path)
