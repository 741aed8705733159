"""How the planner's results read to a command-line user: the prior modes with the spelling the
track command takes, the command that re-simulates a configuration, and the planner's advice.

The planner states its results as data (`PriorSpec`, `planning.tradeoffs.Advice`); this is the
one module of the output layer that words them with the command line's options, for the report,
the plan's JSON and the terminal alike.
"""

from __future__ import annotations

from occplan.planning.configuration import Configuration
from occplan.planning.plan import Plan
from occplan.planning.tradeoffs import Advice, Need
from occplan.prior_spec import PriorMode, PriorSpec

__all__ = ["RESIMULATE_HINT", "advice_text", "prior_phrase", "track_command"]

RESIMULATE_HINT = "To re-simulate it independently (e.g. at higher fidelity with --steps 4000):"


def prior_phrase(spec: PriorSpec, units: str = "") -> str:
    """A prior mode in words, with its spelling as the track command's prior option."""
    if spec.mode is PriorMode.NONE:
        return "no occluder priors (--prior none)"
    if spec.mode is PriorMode.PERFECT:
        return "perfect occluder priors, the people's true positions (--prior perfect)"
    if spec.mode is PriorMode.VISUAL_HULL:
        return "occluder priors from the cameras' own visual hull (--prior visual-hull)"
    accuracy = " ".join(x for x in (f"{spec.sigma_v:g}", units) if x)
    return f"occluder priors from position sensors of accuracy {accuracy} (--prior {spec})"


def track_command(plan: Plan, c: Configuration) -> str:
    """The command that re-simulates a configuration."""
    m = plan.design_occluders
    return (
        f"occplan track {plan.room.source} --cameras {','.join(c.mounts)} "
        f"--prior {c.prior.spec} --occluders {m}"
    )


def advice_text(a: Advice, units: str) -> str:
    """One piece of the planner's advice in words (the camera limit named by its option)."""
    if a.need is Need.LOOSER_TARGET:
        return (
            f"a target of at least {a.target:.3g} {units} "
            "(the best configuration's upper confidence bound)"
        )
    if a.need is Need.SMALLER_CROWD:
        if a.crowd is None:
            return "a smaller crowd than any evaluated"
        return f"a crowd of at most about {a.crowd} people (meets the target there)"
    if a.need is Need.MORE_CAMERAS:
        return f"more than {a.max_cameras} cameras (--max-cameras; the room has {a.mounts} mounts)"
    if a.need is Need.MORE_MOUNTS:
        return f"more camera mounts than the room's {a.mounts}, or better-placed ones"
    return "more accurate occluder priors than the room's costs list"
