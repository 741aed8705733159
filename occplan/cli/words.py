"""The plan's sentences in the command line's terms: prior modes as `--prior` spells them, the
`occplan track` command that re-simulates a configuration, limits by their option."""

from __future__ import annotations

from occplan.cli.options import flag_for
from occplan.output.words import Wording
from occplan.planning.configuration import Configuration
from occplan.planning.plan import Plan
from occplan.prior_spec import PriorSpec


class CliWording(Wording):
    """`Wording` naming the CLI's options (the report and JSON of `occplan plan`)."""

    resimulate_hint = "To re-simulate it independently (e.g. at higher fidelity with --steps 4000):"

    def prior_setting(self, spec: PriorSpec) -> str:
        return f"--prior {spec}"

    def setting(self, parameter: str) -> str:
        return flag_for(parameter)

    def rerun(self, plan: Plan, c: Configuration) -> str:
        """The `occplan track` command of a configuration, with the plan's tracker settings."""
        tracker = "".join(_tracker_flag(k, v) for k, v in plan.tracker_options)
        return (
            f"occplan track {plan.room.source} --cameras {','.join(c.mounts)} "
            f"--prior {c.prior.spec} --occluders {plan.design_occluders}{tracker}"
        )


def _tracker_flag(parameter: str, value: object) -> str:
    """' --flag value' of one TrackerSettings field (a bool as its --x / --no-x switch)."""
    flag = flag_for(parameter)
    if isinstance(value, bool):
        return f" {flag}" if value else f" --no-{flag[2:]}"
    return f" {flag} {value}"


CLI_WORDING = CliWording()
