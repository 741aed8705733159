"""How hard occplan simulates: one `Fidelity` per level (quick, standard, paper), used by the planner
(`plan(..., fidelity=)`) and by the paper's figures (`reproduce_figures(..., fidelity=)`).

A level fixes both the planner's screening and refining runs and the reproduction's protocol, so
"standard" means the same effort wherever it is asked for.
"""

from __future__ import annotations

from dataclasses import dataclass

from occplan.errors import ParameterError

__all__ = ["FIDELITIES", "FigureEffort", "Fidelity", "PlannerEffort", "fidelity_of"]


@dataclass(frozen=True)
class PlannerEffort:
    """The planner's runs. Screening: `screen_runs` runs of `screen_steps` steps with
    `screen_particles` particles. Refining: `min_runs` runs of `steps` steps with `particles`
    particles, more runs (up to `max_runs`) while the confidence interval straddles the target, and
    for the recommendation until the 95% interval's half-width is at most `tight` x its mean.

    Short screening runs overstate RMSE_tr (the filter's start-up transient weighs more in a short
    run), so screening drops a configuration as infeasible only when its lower confidence bound
    exceeds the target by more than `screen_slack` (LCB > target x (1 + slack))."""

    screen_particles: int
    screen_steps: int
    screen_runs: int
    particles: int
    steps: int
    min_runs: int
    max_runs: int
    tight: float
    screen_slack: float
    sensitivity_extremes: bool  # also run `none` and `perfect` across the crowd sizes


@dataclass(frozen=True)
class FigureEffort:
    """The paper's figures (section 5-6): runs x steps x particles per point, and the grids."""

    runs: int
    steps: int
    particles: int
    n_cameras: tuple[int, ...]  # Figs. 9, 11, 13
    sigma_levels: tuple[float, ...]  # Figs. 10, 11
    fig11_sigma_levels: tuple[float, ...]
    crowd_sizes: tuple[int, ...]  # Fig. 12
    fig13_runs: int
    fig13_steps: int
    fig15_runs: int
    fig15_n_cameras: tuple[int, ...]
    fig15_particles: int


@dataclass(frozen=True)
class Fidelity:
    """A named level of effort: the planner's runs and the paper figures' protocol."""

    name: str
    planner: PlannerEffort
    figures: FigureEffort


QUICK = Fidelity(
    "quick",
    PlannerEffort(200, 250, 3, 300, 500, 3, 4, 0.25, 0.3, False),
    FigureEffort(
        runs=2,
        steps=200,
        particles=250,
        n_cameras=(2, 4, 6, 8),
        sigma_levels=(1.0, 2.0, 4.0, 8.0, 16.0, 32.0),
        fig11_sigma_levels=(4.0, 16.0),
        crowd_sizes=(0, 20, 40, 80),
        fig13_runs=2,
        fig13_steps=200,
        fig15_runs=3,
        fig15_n_cameras=(2, 4, 8, 16),
        fig15_particles=250,
    ),
)

STANDARD = Fidelity(
    "standard",
    PlannerEffort(300, 400, 3, 400, 1000, 4, 8, 0.15, 0.25, False),
    FigureEffort(
        runs=3,
        steps=1000,
        particles=1000,
        n_cameras=(2, 3, 4, 5, 6, 7, 8),
        sigma_levels=(1.0, 2.0, 4.0, 8.0, 16.0, 32.0),
        fig11_sigma_levels=(2.0, 8.0, 32.0),
        crowd_sizes=(0, 10, 20, 40, 60, 80),
        fig13_runs=2,
        fig13_steps=1000,
        fig15_runs=10,
        fig15_n_cameras=(2, 3, 4, 6, 8, 12, 16),
        fig15_particles=1000,
    ),
)

PAPER = Fidelity(
    "paper",
    PlannerEffort(500, 800, 3, 1000, 4000, 5, 10, 0.05, 0.15, True),
    FigureEffort(
        runs=5,
        steps=4000,
        particles=1000,
        n_cameras=(2, 3, 4, 5, 6, 7, 8),
        sigma_levels=(0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0),
        fig11_sigma_levels=(2.0, 8.0, 32.0),  # 7 N x 5 priors x 5 runs; N = 4 shared with Fig. 10
        crowd_sizes=(0, 10, 20, 30, 40, 60, 80, 100),
        fig13_runs=5,
        fig13_steps=4000,
        fig15_runs=40,
        fig15_n_cameras=tuple(range(2, 17)),
        fig15_particles=1000,
    ),
)

FIDELITIES: dict[str, Fidelity] = {f.name: f for f in (QUICK, STANDARD, PAPER)}


def fidelity_of(level: str | Fidelity) -> Fidelity:
    """The `Fidelity` of a level name (quick, standard, paper), or `level` itself."""
    if isinstance(level, Fidelity):
        return level
    try:
        return FIDELITIES[str(level)]
    except KeyError:
        raise ParameterError(
            "fidelity", f"{level!r} is not one of {', '.join(FIDELITIES)}"
        ) from None
