"""How the planner's results read to a person: the prior modes, the call that re-simulates a
configuration, and the planner's advice.

The planner states its results as data (`PriorSpec`, `planning.tradeoffs.Advice`). A `Wording`
turns them into sentences; this default one speaks the Python API (`prior='sigma-v=8'`, the
`max_cameras` limit, a `run_once(...)` call), so nothing below the CLI knows a flag. The command
line passes its own wording (`occplan.cli.words.CLI_WORDING`), which names its options instead,
for the report, the plan's JSON and the terminal alike.
"""

from __future__ import annotations

from collections.abc import Iterable

from occplan.planning.configuration import Configuration
from occplan.planning.plan import Plan
from occplan.planning.status import Status
from occplan.planning.tradeoffs import Advice, Need
from occplan.prior_spec import PriorMode, PriorSpec

__all__ = ["API_WORDING", "STATUS_MEANING", "Wording", "status_legend"]


class Wording:
    """Sentences about a plan, naming settings the way the reader sets them (here: the API)."""

    resimulate_hint = "To re-simulate it independently (e.g. at higher fidelity, steps=4000):"

    def prior_setting(self, spec: PriorSpec) -> str:
        """How the reader asks for this prior mode."""
        return f"prior={str(spec)!r}"

    def setting(self, parameter: str) -> str:
        """How the reader names one of the planner's parameters (e.g. `max_cameras`)."""
        return parameter

    def rerun(self, plan: Plan, c: Configuration) -> str:
        """The call that re-simulates a configuration on new seeds."""
        mounts = ", ".join(repr(m) for m in c.mounts)
        return (
            f"run_once(load_room({plan.room.source!r}), [{mounts}], {plan.design_occluders}, "
            f"{str(c.prior.spec)!r}, steps=4000, seed=1)"
        )

    def prior_phrase(self, spec: PriorSpec, units: str = "") -> str:
        """A prior mode in words, with how to ask for it."""
        how = self.prior_setting(spec)
        if spec.mode is PriorMode.NONE:
            return f"no occluder priors ({how})"
        if spec.mode is PriorMode.PERFECT:
            return f"perfect occluder priors, the people's true positions ({how})"
        if spec.mode is PriorMode.VISUAL_HULL:
            return f"occluder priors from the cameras' own visual hull ({how})"
        accuracy = " ".join(x for x in (f"{spec.sigma_v:g}", units) if x)
        return f"occluder priors from position sensors of accuracy {accuracy} ({how})"

    def advice_text(self, a: Advice, units: str) -> str:
        """One piece of the planner's advice in words (the camera limit named as it is set)."""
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
            return (
                f"more than {a.max_cameras} cameras ({self.setting('max_cameras')}; "
                f"the room has {a.mounts} mounts)"
            )
        if a.need is Need.OTHER_REQUIREMENT:
            what = a.requirement or "a requirement beyond RMSE_tr"
            if a.undecided:
                return (
                    f"more runs per configuration to decide {what} (a higher fidelity): "
                    "RMSE_tr is met"
                )
            return f"a deployment that meets {what} (RMSE_tr is met)"
        if a.need is Need.MORE_MOUNTS:
            return f"more camera mounts than the room's {a.mounts}, or better-placed ones"
        return "more accurate occluder priors than the room's costs list"


API_WORDING = Wording()


#: What each status word means to a reader, one phrase per `Status` (the report and the terminal
#: print a legend of the words a table shows).
STATUS_MEANING: dict[Status, str] = {
    Status.PENDING: "not yet simulated",
    Status.SCREENED: "simulated briefly, not yet judged",
    Status.NOT_SCREENED: "not simulated: decided without it (by the extreme prior modes, a better camera set, or cost)",
    Status.INFEASIBLE: "dropped at screening: its lower confidence bound is above the target",
    Status.DOMINATED: "dropped: another configuration costs no more and is better",
    Status.FINALIST: "passed screening, waiting to be refined",
    Status.REFINED: "simulated at full fidelity",
    Status.NOT_REFINED: "passed screening, not refined: it costs more than the recommendation",
    Status.MEETS_TARGET: "its upper confidence bound meets the target",
    Status.MISSES_TARGET: "a requirement is missed by its own confidence bound (the note names it)",
    Status.RECOMMENDED: "the cheapest configuration that meets the target",
    Status.BEST_ACHIEVABLE: "nothing meets the target; this one comes closest",
    Status.SENSITIVITY: "the recommendation simulated at another crowd size",
}


def status_legend(shown: Iterable[Status]) -> str:
    """One line explaining the status words a table shows, in the enum's order."""
    present = set(shown)
    return "; ".join(f"{s.value}: {STATUS_MEANING[s]}" for s in Status if s in present)
