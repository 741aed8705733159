"""CLI command `track`: R full runs (world, priors, ASIR tracker) and their RMSE_tr. Thin layer over
occplan.engine.run."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import typer
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from occplan.cli.app import app, console, err_console


@app.command("track")
def track_command(
    room_path: Path = typer.Argument(..., metavar="ROOM", help="Room file.", show_default=False),
    cameras: str = typer.Option(
        None, "--cameras", "-c", help="Camera set id, a count N, or mount ids a,b,c (default: all)."
    ),
    occluders: int = typer.Option(
        None, "--occluders", "-m", help="Moving occluders M (default: the room's crowd.count)."
    ),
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
    json_out: bool = typer.Option(False, "--json", help="Print the result as JSON."),
    plot: Path = typer.Option(
        None, "--plot", help="Plot run 0: plan, true path, estimate, unseen steps (PNG, SVG, PDF)."
    ),
) -> None:
    """Track the object through R simulated runs (paper sections 4-5) and report RMSE_tr, the RMS of
    the 2-D tracking error over all steps, with a 95% interval over runs."""
    from occplan.engine.run import run_detailed
    from occplan.engine.stats import t_interval
    from occplan.errors import InputError
    from occplan.model.room import load_room
    from occplan.model.visibility import build_visibility
    from occplan.model.world import resolve_cameras
    from occplan.priors.produce import parse_prior
    from occplan.seeding import run_seed
    from occplan.tracking.filter import TrackerSettings

    room = load_room(room_path)
    m = room.crowd.count if occluders is None else occluders
    if m < 0:
        raise InputError(f"--occluders: must not be negative, got {m}")
    if steps < 1:
        raise InputError(f"--steps: must be at least 1, got {steps}")
    if runs < 1:
        raise InputError(f"--runs: must be at least 1, got {runs}")
    spec = parse_prior(prior)
    settings = TrackerSettings(n_particles=particles, resampler=resampler)
    cams = resolve_cameras(room, cameras)
    vis = build_visibility(room, cams)

    results, first = [], None
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        console=err_console,
        transient=True,
        disable=json_out and not err_console.is_terminal,
    ) as bar:
        all_runs = bar.add_task("runs", total=runs)
        for r in range(runs):
            task = bar.add_task(f"run {r + 1}/{runs} steps", total=steps)
            detail = run_detailed(
                room,
                cams,
                m,
                spec,
                steps,
                run_seed(seed, r),
                settings,
                visibility=vis,
                progress=lambda n, task=task: bar.update(task, advance=n),
            )
            bar.remove_task(task)
            bar.update(all_runs, advance=1)
            results.append(detail.result)
            if r == 0:
                first = detail
    rmse_runs = [x.rmse_tr for x in results]
    mean, lo, hi = t_interval(rmse_runs)
    ci = (lo, hi)
    out = {
        "rmse_tr": mean,
        "rmse_tr_runs": rmse_runs,
        "rmse_tr_ci95": [_finite(ci[0]), _finite(ci[1])],
        "rmse_occ": float(np.mean([x.rmse_occ for x in results])),
        "rmse_max": float(np.mean([x.rmse_max for x in results])),
        "prior": str(spec),
        "cameras": list(cams.ids),
        "occluders": m,
        "particles": particles,
        "steps": steps,
        "runs": runs,
        "seed": seed,
        "recoveries": int(sum(x.recoveries for x in results)),
        "seconds": float(sum(x.seconds for x in results)),
        "ms_per_step": float(np.mean([x.ms_per_step for x in results])),
    }
    if plot is not None:
        _plot_run(room, first, plot)
    if json_out:
        console.print_json(json.dumps(out))
        return
    table = Table(
        title=f"{room.name}: cameras {','.join(cams.ids)}, M = {m}, prior {spec}, "
        f"L = {particles}, T = {steps}"
    )
    for col in ("run", "seed", "RMSE_tr", "RMSE_occ", "unseen", "recoveries", "ms/step"):
        table.add_column(col, justify="right")
    for r, x in enumerate(results):
        table.add_row(
            str(r),
            str(run_seed(seed, r)),
            f"{x.rmse_tr:.3f}",
            f"{x.rmse_occ:.3f}",
            f"{100 * x.unseen_share:.1f}%",
            str(x.recoveries),
            f"{x.ms_per_step:.2f}",
        )
    console.print(table)
    ci_txt = (
        f" (95% CI {ci[0]:.3f} .. {ci[1]:.3f} over {runs} runs)" if math.isfinite(ci[0]) else ""
    )
    console.print(
        f"RMSE_tr = {mean:.3f}{ci_txt}; RMSE_occ = {out['rmse_occ']:.3f}, "
        f"RMSE_max = {out['rmse_max']:.3f} ({room.units})",
        highlight=False,
    )
    if plot is not None:
        console.print(f"wrote plot {escape(str(plot))}", highlight=False)


def _finite(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _plot_run(room, detail, path: Path) -> None:
    from matplotlib.figure import Figure

    from occplan.output.plot import draw_plan

    trace, est = detail.trace, detail.track.estimates
    fig = Figure(figsize=(8.0, 6.2), dpi=150)
    ax = fig.add_axes((0.02, 0.03, 0.70, 0.90))
    draw_plan(ax, room, detail.cameras, show_regions=False, show_legend=False)
    x = trace.object_positions
    ax.plot(x[:, 0], x[:, 1], lw=0.8, color="#c62828", zorder=7, label="true path")
    ax.plot(est[:, 0], est[:, 1], lw=0.8, color="#1565c0", alpha=0.85, zorder=8, label="estimate")
    unseen = ~trace.seen.any(axis=1) if trace.n_cameras else np.ones(len(x), bool)
    if unseen.any():
        ax.scatter(*x[unseen].T, s=5, color="black", zorder=9, label="unseen by every camera")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, fontsize=8)
    r = detail.result
    ax.set_title(
        f"{room.name}\nprior {detail.priors.spec}, RMSE_tr {r.rmse_tr:.2f}, {trace.steps} steps (run 0)",
        fontsize=9,
    )
    fig.savefig(path, dpi=150)
