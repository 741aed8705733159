"""CLI commands on the simulated world: `simulate` (the world alone) and `priors` (RMSE_occ and
RMSE_max of an occluder-prior mode). Thin layer over occplan.model.world and occplan.priors.produce."""

from __future__ import annotations

import json
import math
from pathlib import Path

import typer
from rich.markup import escape
from rich.table import Table

from occplan.cli.app import app, console
from occplan.cli.options import (
    FIGURE_SUFFIXES,
    TRACE_SUFFIXES,
    CamerasOpt,
    OccludersOpt,
    RoomArg,
    animation_suffixes,
    check_output_file,
)

CAUSE_COLORS = {  # line-of-sight colours in the animation, by NaNCause
    0: "#2e7d32",  # seen
    2: "#202124",  # static occluder / wall
    3: "#e65100",  # people
    4: "#1565c0",  # missed
}


def _load(room_path: Path):
    """The room file, or the bundled room of that name."""
    from occplan.model.room import load_room

    return load_room(room_path)


@app.command("simulate")
def simulate(
    room_path: RoomArg,
    cameras: CamerasOpt = None,
    occluders: OccludersOpt = None,
    steps: int = typer.Option(4000, "--steps", "-t", help="Time steps T."),
    seed: int = typer.Option(0, "--seed", help="World seed."),
    output: Path = typer.Option(None, "-o", "--output", help="Write the trace (.npz)."),
    plot: Path = typer.Option(
        None, "--plot", help="Plot trajectories on the plan (.png, .svg, .pdf, .jpg, ...)."
    ),
    animate: Path = typer.Option(
        None, "--animate", help="Animate people, object and lines of sight (.gif, .webp, .apng)."
    ),
    frames: int = typer.Option(150, "--frames", help="Steps shown by --animate (from step 0)."),
    json_out: bool = typer.Option(False, "--json", help="Print the statistics as JSON."),
) -> None:
    """Run the world alone (paper section 5) and print how often each camera sees the object, and
    why it does not: outside its FOV or range, behind walls/static occluders, hidden by people, or
    missed (p_detect < 1)."""
    check_output_file(output, "-o", TRACE_SUFFIXES)  # every output path before any work
    check_output_file(plot, "--plot", FIGURE_SUFFIXES)
    if animate is not None:
        check_output_file(animate, "--animate", animation_suffixes())
    import numpy as np

    from occplan.errors import InputError
    from occplan.model.scene import Scene
    from occplan.model.world import simulate_world

    room = _load(room_path)
    m = room.crowd.count if occluders is None else occluders
    if steps < 1:
        raise InputError(f"--steps: must be at least 1, got {steps}")
    scene = Scene(room, cameras)  # the visibility map and free floor, built once
    cams = scene.cameras
    trace = simulate_world(room, cams, m, steps, seed, scene=scene)
    stats = trace.visibility_stats()
    if output is not None:
        trace.save_npz(output)
    if plot is not None:
        _plot_trajectories(room, cams, trace, plot)
    if animate is not None:
        if frames < 1:
            raise InputError(f"--frames: must be at least 1, got {frames}")
        _animate(room, cams, trace, animate, min(frames, steps))
    if json_out:
        console.print_json(
            json.dumps(
                {
                    "room": str(room_path),
                    "cameras": list(trace.camera_ids),
                    "occluders": m,
                    "steps": steps,
                    "seed": seed,
                    "unseen_by_all": trace.unseen_share(),
                    "visibility": stats,
                    "events": trace.events,
                }
            )
        )
        return
    table = Table(title=f"{room.name}: {m} people, {steps} steps, seed {seed}")
    table.add_column("camera")
    for col in ("seen", "FOV/range", "walls", "people", "missed"):
        table.add_column(col, justify="right")
    for cid, s in stats.items():
        table.add_row(
            cid, *(f"{100 * s[k]:.1f}%" for k in ("seen", "fov", "static", "people", "missed"))
        )
    console.print(table)
    console.print(
        f"object unseen by every camera: {100 * trace.unseen_share():.1f}% of steps; "
        f"seen by 2 or more: {100 * np.mean(trace.seen.sum(axis=1) >= 2):.1f}%",
        highlight=False,
    )
    for path, what in ((output, "trace"), (plot, "plot"), (animate, "animation")):
        if path is not None:
            console.print(f"wrote {what} {escape(str(path))}", highlight=False)


@app.command("priors")
def priors(
    room_path: RoomArg,
    occluders: OccludersOpt = None,
    sigma_v: float = typer.Option(
        None, "--sigma-v", help="Virtual-measurement noise σ_v of the prior KF (section 5)."
    ),
    mode: str = typer.Option(
        None, "--mode", help="Prior mode: none, perfect, sigma-v=S or visual-hull."
    ),
    steps: int = typer.Option(4000, "--steps", "-t", help="Time steps T."),
    seed: int = typer.Option(0, "--seed", help="World seed."),
    cameras: CamerasOpt = None,
    json_out: bool = typer.Option(False, "--json", help="Print the result as JSON."),
) -> None:
    """Accuracy of occluder priors: RMSE_occ of a prior mode and RMSE_max (every person at the
    free-floor centroid), as root mean square 2-D errors over all steps and people. The cameras
    matter to the visual hull only."""
    from occplan.errors import InputError, ParameterError
    from occplan.model.scene import Scene
    from occplan.model.world import simulate_world
    from occplan.prior_spec import PriorSpec, parse_prior
    from occplan.priors.produce import make_priors
    from occplan.seeding import streams

    if (sigma_v is None) == (mode is None):
        raise InputError("give exactly one of --sigma-v S and --mode MODE")
    if sigma_v is not None:
        if not (math.isfinite(sigma_v) and sigma_v > 0):
            raise InputError(f"--sigma-v: must be positive and finite, got {sigma_v:g}")
        spec = PriorSpec.sensors(float(sigma_v))
    else:
        try:
            spec = parse_prior(mode)
        except ParameterError as exc:  # the prior, given here as --mode
            raise InputError(f"--mode: {exc.reason}") from None
    if steps < 1:
        raise InputError(f"--steps: must be at least 1, got {steps}")
    room = _load(room_path)
    m = room.crowd.count if occluders is None else occluders
    scene = Scene(room, cameras)  # one visibility map and free floor for the world and the priors
    trace = simulate_world(room, scene.cameras, m, steps, seed, scene=scene)
    result = make_priors(trace, spec, room, streams(seed)["priors"], scene=scene)
    if json_out:
        console.print_json(
            json.dumps(
                {
                    "rmse_occ": result.rmse_occ,
                    "rmse_max": result.rmse_max,
                    "occluders": m,
                    "steps": steps,
                    "sigma_v": spec.sigma_v,
                    "seed": seed,
                    "prior": str(spec),
                    "room": str(room_path),
                }
            )
        )
        return
    u = room.units
    console.print(
        f"{escape(room.name)}: prior {spec}, {m} people, {steps} steps, seed {seed}\n"
        f"RMSE_occ = {result.rmse_occ:.3f} {u}   RMSE_max = {result.rmse_max:.3f} {u}   "
        f"(2-D RMS; per axis ÷√2: {result.rmse_occ / math.sqrt(2):.3f} and "
        f"{result.rmse_max / math.sqrt(2):.3f})",
        highlight=False,
    )


# ---------------------------------------------------------------------------------------------
# Figures (presentation only)
# ---------------------------------------------------------------------------------------------


def _plan_axes(room, cams):
    from occplan.output.plot import trace_figure

    return trace_figure(room, cams)


def _plot_trajectories(room, cams, trace, path: Path) -> None:
    import numpy as np

    from occplan.output.plot import save_trace_figure, trace_legend

    fig, ax = _plan_axes(room, cams)
    occ = trace.occluder_positions
    for k in range(trace.n_occluders):
        ax.plot(occ[:, k, 0], occ[:, k, 1], lw=0.4, alpha=0.35, color="#7e57c2", zorder=5)
    x = trace.object_positions
    ax.plot(x[:, 0], x[:, 1], lw=0.9, color="#c62828", zorder=7, label="object")
    unseen = ~trace.seen.any(axis=1) if trace.n_cameras else np.ones(len(x), bool)
    if unseen.any():
        ax.scatter(*x[unseen].T, s=4, color="black", zorder=8, label="unseen by every camera")
    ax.plot([], [], lw=0.8, color="#7e57c2", label=f"people (M = {trace.n_occluders})")
    trace_legend(ax, cams)
    ax.set_title(
        f"{room.name}\n{trace.steps} time steps, M = {trace.n_occluders} people, seed "
        f"{trace.seed} (lengths in {room.units})",
        fontsize=9,
    )
    save_trace_figure(fig, path)


def _animate(room, cams, trace, path: Path, frames: int) -> None:
    import numpy as np
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.collections import EllipseCollection, LineCollection

    fig, ax = _plan_axes(room, cams)
    D = trace.diameter
    occ = trace.occluder_positions
    people = EllipseCollection(
        np.full(trace.n_occluders, D),
        np.full(trace.n_occluders, D),
        np.zeros(trace.n_occluders),
        units="xy",
        offsets=occ[0] if trace.n_occluders else np.empty((0, 2)),
        offset_transform=ax.transData,
        facecolor="#b39ddb",
        edgecolor="#4527a0",
        linewidth=0.5,
        zorder=6,
    )
    ax.add_collection(people)
    sight = LineCollection([], linewidths=0.8, zorder=5)
    ax.add_collection(sight)
    (obj,) = ax.plot([], [], marker="*", ms=10, color="#c62828", ls="none", zorder=8)
    title = ax.set_title("", fontsize=9)
    cam_xy = cams.positions

    def update(t: int):
        if trace.n_occluders:
            people.set_offsets(occ[t])
        x = trace.object_positions[t]
        obj.set_data([x[0]], [x[1]])
        causes = trace.causes[t]
        keep = [i for i in range(len(cam_xy)) if int(causes[i]) in CAUSE_COLORS]
        sight.set_segments([[cam_xy[i], x] for i in keep])
        sight.set_color([CAUSE_COLORS[int(causes[i])] for i in keep])
        title.set_text(
            f"step {t}: seen by {int(trace.seen[t].sum())} of {trace.n_cameras} cameras "
            "(green seen, orange people, black walls, blue missed)"
        )
        return people, sight, obj, title

    anim = FuncAnimation(fig, update, frames=frames, blit=False)
    anim.save(path, writer=PillowWriter(fps=10), dpi=80)
