"""The experiments behind the paper's figures 9-13 and 15 (sections 5 and 6).

Each `figN(experiments)` builds the figure's sweep (`PaperExperiments.sweep`, the one place a
figure's effort comes from the `Fidelity`), runs it through the experiment engine (cached in the
results store, so a repeat or another figure sharing runs costs nothing) and returns the typed
analysis of `occplan.engine.paper_analysis`. Drawing and Markdown are the output layer's
(`occplan.output.paper_figures.reproduce_figures`).

    exp = PaperExperiments(fidelity_of("quick"), store=store)
    result = fig10(exp)            # Fig10Result: rows, crossing, ratios
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from occplan.engine.fidelity import Fidelity
from occplan.engine.paper_analysis import (
    FIG15_STEPS,
    PAPER,
    SQRT2,
    Fig9Result,
    Fig10Result,
    Fig11Result,
    Fig12Result,
    Fig13Result,
    Fig15Result,
    FigureResult,
    analyse_fig9,
    analyse_fig10,
    analyse_fig11,
    analyse_fig12,
    analyse_fig13,
    analyse_fig15,
)
from occplan.engine.store import ResultStore
from occplan.engine.sweep import Progress, Sweep, SweepResult, run_sweep
from occplan.model.bundled import rooms_dir
from occplan.model.room import Room, load_room, select_mounts
from occplan.model.scene import Scene
from occplan.model.world import simulate_motion, simulate_world
from occplan.prior_spec import NO_PRIORS, PERFECT_PRIORS, PriorSpec
from occplan.priors.produce import make_priors
from occplan.seeding import run_seed, stream

__all__ = [
    "FIGURES",
    "FIGURE_EXPERIMENTS",
    "PaperExperiments",
    "calibrate_sigma_v",
    "fig9",
    "fig10",
    "fig11",
    "fig12",
    "fig13",
    "fig15",
    "lab_path",
    "no_tracking_rmse",
    "sigma_priors",
]

FIGURES = ("fig9", "fig10", "fig11", "fig12", "fig13", "fig15")


@dataclass
class PaperExperiments:
    """Where the figures' runs come from: the effort (`fidelity.figures`), the sample rooms, the
    store and executor, and a progress bar per sweep (`progress(label)`, or None)."""

    fidelity: Fidelity
    store: ResultStore | None = None
    executor: Any = None
    progress: Callable[[str], Progress] | None = None
    rooms_dir: Path | None = None  # default: the bundled rooms
    run_fn: Callable[..., Any] | None = None
    result_type: Any = None
    base_seed: int = 0

    def room(self, name: str) -> Room:
        """A sample room by its stem (`paper-sim`)."""
        return load_room((self.rooms_dir or rooms_dir()) / f"{name}.toml")

    def sweep(
        self,
        room: Room,
        n_cameras: Sequence[int],
        priors: Sequence[PriorSpec],
        crowd_sizes: Sequence[int],
        *,
        runs: int | None = None,
        steps: int | None = None,
        particles: int | None = None,
        world_options: tuple[tuple[str, Any], ...] = (),
    ) -> Sweep:
        """The sweep of a figure: the room's first `n` mounts for each `n` of `n_cameras` (those it
        has) x `priors` x `crowd_sizes`, with the fidelity's runs, steps and particles unless given."""
        f = self.fidelity.figures
        sets = tuple(
            tuple(m.id for m in select_mounts(room, n)) for n in n_cameras if n <= len(room.mounts)
        )
        return Sweep(
            room=room,
            camera_sets=sets,
            priors=tuple(priors),
            crowd_sizes=tuple(crowd_sizes),
            runs=f.runs if runs is None else runs,
            steps=f.steps if steps is None else steps,
            particles=f.particles if particles is None else particles,
            base_seed=self.base_seed,
            world_options=world_options,
        )

    def run(self, sweep: Sweep, label: str) -> SweepResult:
        """Every run of `sweep` (those in the store are not recomputed)."""
        return run_sweep(
            sweep.room,
            sweep,
            store=self.store,
            executor=self.executor,
            run_fn=self.run_fn,
            result_type=self.result_type,
            progress=self.progress(label) if self.progress else None,
        )


def sigma_priors(levels: Sequence[float]) -> tuple[PriorSpec, ...]:
    """Fig. 10's x axis: perfect, sensors at each σ_v level, none."""
    return (PERFECT_PRIORS, *(PriorSpec.sensors(s) for s in levels), NO_PRIORS)


# ---------------------------------------------------------------------------------------------
# Figs. 9 and 13: RMSE_tr and the likelihood's time vs N, static occluder, M = 40
# ---------------------------------------------------------------------------------------------


def no_tracking_rmse(room: Room, n_occluders: int, steps: int, seeds: Sequence[int]) -> float:
    """RMSE of guessing the free floor's centroid for the object on these runs' true paths (the
    dotted line of Fig. 9)."""
    scene = Scene(room)  # the free floor, built once for every seed
    sq = []
    for seed in seeds:
        obj = simulate_motion(room, n_occluders, steps, seed, scene=scene).object_positions
        sq.append(np.mean(np.sum((obj - room.free_centroid) ** 2, axis=1)))
    return float(np.sqrt(np.mean(sq)))


def fig9_sweep(exp: PaperExperiments, **effort: int) -> Sweep:
    """N = the fidelity's camera counts, perfect / σ_v = 8 / none, M = 40, static occluder."""
    room = exp.room("paper-sim")
    priors = (PERFECT_PRIORS, PriorSpec.sensors(8.0), NO_PRIORS)
    return exp.sweep(room, exp.fidelity.figures.n_cameras, priors, (40,), **effort)


def fig9(exp: PaperExperiments) -> Fig9Result:
    """Fig. 9: RMSE_tr vs N (M = 40, one static occluder) and the no-tracking line."""
    sw = fig9_sweep(exp)
    res = exp.run(sw, "fig9")
    seeds = sorted({r.config.seed for r in res.records})
    no_track = no_tracking_rmse(sw.room, 40, sw.steps, seeds)
    return analyse_fig9(sw, res.summaries(), exp.fidelity, no_track, len(seeds))


def fig13(exp: PaperExperiments) -> Fig13Result:
    """Fig. 13: the likelihood's CPU time per step vs N (Fig. 9's configurations, own effort)."""
    f = exp.fidelity.figures
    sw = fig9_sweep(exp, runs=f.fig13_runs, steps=f.fig13_steps)
    return analyse_fig13(sw, exp.run(sw, "fig13").summaries(), exp.fidelity)


# ---------------------------------------------------------------------------------------------
# Figs. 10-12: no static occluder
# ---------------------------------------------------------------------------------------------


def fig10_sweep(
    exp: PaperExperiments, n_cameras: Sequence[int] = (4,), levels: Sequence[float] | None = None
) -> Sweep:
    """N = 4 (or `n_cameras`), perfect / σ_v levels / none, M = 40, no static occluder."""
    f = exp.fidelity.figures
    priors = sigma_priors(f.sigma_levels if levels is None else levels)
    return exp.sweep(exp.room("paper-sim-open"), n_cameras, priors, (40,))


def fig10(exp: PaperExperiments) -> Fig10Result:
    """Fig. 10: RMSE_tr vs RMSE_occ (N = 4, M = 40, no static occluder)."""
    sw = fig10_sweep(exp)
    return analyse_fig10(sw, exp.run(sw, "fig10").summaries(), exp.fidelity)


def fig11(exp: PaperExperiments) -> Fig11Result:
    """Fig. 11: RMSE_occ needed for RMSE_tr = 3 vs N (M = 40, no static occluder)."""
    f = exp.fidelity.figures
    sw = fig10_sweep(exp, f.n_cameras, f.fig11_sigma_levels)
    return analyse_fig11(sw, exp.run(sw, "fig11").summaries(), exp.fidelity)


def fig12(exp: PaperExperiments) -> Fig12Result:
    """Fig. 12: RMSE_tr vs M, perfect and no priors (N = 4, no static occluder)."""
    f = exp.fidelity.figures
    sw = exp.sweep(exp.room("paper-sim-open"), (4,), (PERFECT_PRIORS, NO_PRIORS), f.crowd_sizes)
    return analyse_fig12(sw, exp.run(sw, "fig12").summaries(), exp.fidelity)


# ---------------------------------------------------------------------------------------------
# Fig. 15: the lab (section 6): a predefined closed path of 200 steps, M = 20, 40 runs
# ---------------------------------------------------------------------------------------------


def lab_path(room: Room, steps: int = FIG15_STEPS, inset_share: float = 0.16) -> np.ndarray:
    """A closed path like Fig. 14(b)'s: a rounded rectangle inset from the walls, around the static
    occluder, walked once at constant speed in `steps` steps (counter-clockwise)."""
    minx, miny, maxx, maxy = room.outline.bounds
    inset = inset_share * min(maxx - minx, maxy - miny)
    r = inset  # corner radius
    box = shapely.box(minx + 2 * inset, miny + 2 * inset, maxx - 2 * inset, maxy - 2 * inset)
    loop = box.buffer(r, quad_segs=16).exterior
    if room.static_occluders and loop.intersects(room.occluder_union):
        raise ValueError("lab_path: the loop crosses a static occluder")
    d = np.linspace(0.0, loop.length, steps, endpoint=False)
    pts = shapely.line_interpolate_point(loop, d)
    return np.column_stack([shapely.get_x(pts), shapely.get_y(pts)])


def calibrate_sigma_v(
    room: Room, target: float, n_occluders: int, steps: int, seeds: Sequence[int]
) -> float:
    """The σ_v (2 significant digits) whose Kalman-filter priors give RMSE_occ closest to `target`
    on these runs (log-linear interpolation over a grid)."""
    grid = np.array([2.0, 4.0, 8.0, 16.0, 32.0, 64.0])
    scene = Scene(room, room.mounts[:1])  # one camera: the priors do not depend on the cameras
    occ = np.zeros(len(grid))
    for seed in seeds:
        trace = simulate_world(room, scene.cameras, n_occluders, steps, seed, scene=scene)
        for i, s in enumerate(grid):
            priors = make_priors(
                trace, PriorSpec.sensors(s), room, stream(seed, "priors"), scene=scene
            )
            occ[i] += priors.rmse_occ
    occ /= len(seeds)
    order = np.argsort(occ)
    lg = float(np.interp(target, occ[order], np.log(grid[order])))
    return float(f"{math.exp(lg):.2g}")


def fig15(exp: PaperExperiments) -> Fig15Result:
    """Fig. 15: RMSE_tr vs N in the lab, the object on a closed path, 20 virtual people; σ_v
    calibrated on the first (up to 5) runs so that RMSE_occ ÷ √2 ≈ the paper's 14.2 in."""
    f = exp.fidelity.figures
    room = exp.room("paper-lab")
    path = lab_path(room)
    seeds = [run_seed(exp.base_seed, r) for r in range(min(f.fig15_runs, 5))]
    # the paper's 14.2 in read per axis, as its RMSE_max supports: 14.2 √2 in occplan's 2-D RMSE
    sigma = calibrate_sigma_v(room, PAPER["fig15_rmse_occ"] * SQRT2, 20, FIG15_STEPS, seeds)
    sw = exp.sweep(
        room,
        f.fig15_n_cameras,
        (PERFECT_PRIORS, PriorSpec.sensors(sigma), NO_PRIORS),
        (20,),
        runs=f.fig15_runs,
        steps=FIG15_STEPS,
        particles=f.fig15_particles,
        world_options=(("object_path", tuple(map(tuple, np.round(path, 6).tolist()))),),
    )
    return analyse_fig15(sw, exp.run(sw, "fig15").summaries(), exp.fidelity, path, sigma)


FIGURE_EXPERIMENTS: dict[str, Callable[[PaperExperiments], FigureResult]] = {
    "fig9": fig9,
    "fig10": fig10,
    "fig11": fig11,
    "fig12": fig12,
    "fig13": fig13,
    "fig15": fig15,
}
