"""The report's trade-offs (after the leading sections): one camera more or less, the sensitivity
to the crowd, RMSE_tr against the number of cameras and cost (the Pareto front), and the accuracy
of occluder priors needed. Each caption says what its figure draws, from the same data."""

from __future__ import annotations

from occplan.output.format import cost_header, format_cost, format_interval, format_number
from occplan.output.report_blocks import Block, Figure, Heading, Para, Table
from occplan.output.report_sections import ci_cells
from occplan.output.words import Wording
from occplan.planning.configuration import Configuration
from occplan.planning.plan import Plan
from occplan.planning.status import Status
from occplan.prior_spec import PriorMode

__all__ = ["TRADEOFFS", "sensitivity_drawn"]


def _neighbours(plan: Plan, wording: Wording) -> list[Block]:
    """One camera more or less, with the same priors."""
    conf = f"{plan.confidence:.0%}"
    chosen = plan.chosen
    if chosen is None:
        return []
    rows = []
    for key, what in (("one_less", "one camera less"), ("one_more", "one camera more")):
        nb = getattr(plan.neighbours, key)
        if nb is None:
            rows.append((what, "not possible", "", "", "", ""))
            continue
        mean, ci, ub, _ = ci_cells(nb, plan)
        rows.append(
            (
                what,
                f"{','.join(nb.mounts)} + {nb.prior.spec}",
                format_cost(nb.cost - chosen.cost, signed=True),
                mean,
                ub,
                _verdict(nb, plan, ub),
            )
        )
    cost = cost_header(plan.room.costs.currency) + " change"
    header = ("change", "configuration", cost, "RMSE_tr", f"{conf} upper", "requirements")
    return [Heading("One camera more or less", 3), Table(header, tuple(rows))]


def _verdict(nb: Configuration, plan: Plan, ub: str) -> str:
    """Whether a neighbour meets every requirement, as the race judged it (RMSE_tr, the other
    requirements by their own bounds, camera loss), naming what it misses; RMSE_tr alone when the
    race did not judge it."""
    if nb.status is Status.MISSES_TARGET:
        missed = [p.strip() for p in nb.note.split(";") if p.strip().startswith("misses ")]
        return "; ".join(missed) if missed else "misses"
    if nb.status in (Status.MEETS_TARGET, Status.RECOMMENDED):
        return "meets all"
    meets = ub != "n/a" and nb.upper(plan.confidence) <= plan.target_rmse
    return "meets RMSE_tr" if meets else "misses RMSE_tr"


def sensitivity_drawn(plan: Plan) -> list[str]:
    """The prior modes the crowd-sensitivity figure draws (those with refined runs), chosen first."""
    return [str(c.prior.spec) for c in plan.sensitivity if c.refined]


def _sensitivity(plan: Plan, wording: Wording) -> list[Block]:
    """RMSE_tr against the crowd size for the chosen cameras (Fig. 12)."""
    conf = f"{plan.confidence:.0%}"
    out: list[Block] = [Heading("Sensitivity to the crowd", 3)]
    rows = []
    for c in plan.sensitivity:
        for m, s in sorted(c.refined.items()):
            lo, hi = s.ci95()
            rows.append(
                (
                    str(c.prior.spec),
                    str(m),
                    format_number(s.mean),
                    format_interval(lo, hi),
                    format_number(s.bounds(plan.confidence)[1]),
                    str(s.runs),
                )
            )
    if rows:
        header = ("priors", "people M", "RMSE_tr", "95% CI", f"{conf} upper", "runs")
        out.append(Table(header, tuple(rows)))
    drawn = sensitivity_drawn(plan)
    modes = {c.prior.spec.mode for c in plan.sensitivity if c.refined}
    if not drawn:
        return out + [Para("The chosen configuration was not simulated at other crowd sizes.")]
    others = drawn[1:]
    what = f"the chosen priors ({drawn[0]})" + (f" and {', '.join(others)}" if others else "")
    if {PriorMode.NONE, PriorMode.PERFECT} <= modes:
        out.append(
            Para(
                "The gap between no priors and perfect priors is the most that occluder priors "
                "can buy at each crowd size (the paper's Fig. 12)."
            )
        )
    out.append(
        Figure(
            "crowd_sensitivity",
            f"RMSE_tr against the number of people for the chosen cameras with {what}; bars: 95% "
            "CI; dashed: the target; shaded or dotted: the crowd sizes planned for.",
        )
    )
    return out


def _tradeoffs(plan: Plan, wording: Wording) -> list[Block]:
    """RMSE_tr against N and cost, and the Pareto front."""
    modes = sorted({str(c.prior.spec) for c in plan.configurations if c.results()})
    out: list[Block] = [
        Heading("Cameras, priors and cost", 3),
        Figure(
            "rmse_vs_cameras",
            "RMSE_tr against the number of cameras, one line per way of obtaining occluder priors "
            f"simulated ({', '.join(modes)}): the best camera set of each size; bars: 95% CI; "
            "filled: refined runs, hollow: screening only; dashed: the target.",
        ),
        Figure(
            "pareto",
            "Cost against RMSE_tr of every simulated configuration; the staircase is the Pareto "
            "front (nothing is both cheaper and better), the circled point the chosen one.",
        ),
    ]
    rows = tuple(
        (
            str(c.n_cameras),
            ",".join(c.mounts),
            str(c.prior.spec),
            format_cost(c.cost),
            format_number(c.worst_mean()),
            c.stage,
        )
        for c in plan.pareto
    )
    cost = cost_header(plan.room.costs.currency)
    out.append(Heading("Pareto front", 3))
    out.append(Table(("N", "mounts", "priors", cost, "RMSE_tr", "stage"), rows))
    return out


def _required(plan: Plan, wording: Wording) -> list[Block]:
    """The RMSE_occ needed with N cameras (Fig. 11)."""
    u = plan.room.units
    rows = []
    for r in plan.required:
        if r.rmse_occ_needed is None:
            need = "not reachable, even with perfect priors"
        elif r.no_priors_needed:
            need = "no priors needed"
        else:
            need = f"RMSE_occ ≤ {format_number(r.rmse_occ_needed)} {u}"
        rows.append((str(r.n_cameras), ",".join(r.mounts), need))
    return [
        Heading("Occluder-prior accuracy needed (Fig. 11)", 3),
        Table(("N", "mounts", "needed"), tuple(rows)),
        Figure(
            "required_rmse_occ",
            "How accurate occluder priors must be (RMSE_occ) to reach the target with N cameras, "
            "interpolated across the prior modes' screening runs.",
        ),
    ]


def _heading(plan: Plan, wording: Wording) -> list[Block]:
    return [
        Heading("Trade-offs", anchor="tradeoffs"),
        Para(
            "What changes with one camera more or less, with the crowd, with the way occluder "
            "priors are obtained and with the money spent."
        ),
    ]


TRADEOFFS = (_heading, _neighbours, _sensitivity, _tradeoffs, _required)
