"""The report's leading sections (issue 15), what an installer, a manager and a client read: the
recommendation in one sentence with its cost and the binding requirement, the bill of materials,
the camera schedule, the plan drawing, what the deployment guarantees (requirement by requirement,
the N-1 table, coverage always) and the pixel-density map.

Each section is a function `(plan, wording) -> list[Block]`; `report.blocks` reads them in order.
The guarantees come from the plan (`Plan.guarantees`, `Plan.camera_loss`, `Plan.binding`); a plan
without them (a planner that does not compute them) gets a sentence saying so.
"""

from __future__ import annotations

import math

from occplan.output.format import (
    INTERVAL_DASH,
    format_interval,
    format_money,
    format_number,
    plural,
)
from occplan.output.report_blocks import Block, Code, Figure, Heading, Para, Table
from occplan.output.schedule import bom_table, schedule_caption, schedule_table
from occplan.output.words import Wording
from occplan.planning.configuration import Configuration
from occplan.planning.guarantees import CameraLoss, Guarantee, Sense
from occplan.planning.plan import Plan

__all__ = ["LEADING", "ci_cells", "money", "tracker_sentence"]

#: Guarantee kinds whose values are shares of the floor, of steps or probabilities (printed in %).
SHARES = {"blind_fraction", "k_coverage", "track_loss", "zone_dori"}


def ci_cells(c: Configuration, plan: Plan) -> tuple[str, str, str, str]:
    """Mean, 95% CI, upper bound at the plan's confidence and runs at the worst crowd size."""
    m, s, ub = c.worst(plan.confidence)
    if not s.rmse_tr:
        return "n/a", "n/a", "n/a", "0"
    lo, hi = s.ci95()
    return format_number(s.mean), format_interval(lo, hi), format_number(ub), str(s.runs)


def money(x: float, plan: Plan) -> str:
    return format_money(x, plan.room.costs.currency)


def _guarantees(plan: Plan) -> tuple[Guarantee, ...]:
    return tuple(getattr(plan, "guarantees", None) or ())


def _camera_loss(plan: Plan) -> tuple[CameraLoss, ...]:
    return tuple(getattr(plan, "camera_loss", None) or ())


def _binding(plan: Plan) -> Guarantee | None:
    b = getattr(plan, "binding", None)
    if isinstance(b, Guarantee):
        return b
    return next((g for g in _guarantees(plan) if g.binding), None)


def _value(g: Guarantee, x: float | None) -> str:
    if x is None or not math.isfinite(x):
        return "n/a"
    if g.kind in SHARES:
        return f"{100 * x:.1f}%"
    return " ".join(s for s in (format_number(x), g.unit) if s)


def _required(g: Guarantee) -> str:
    if g.required is None:
        return "not required"
    sign = "≤" if g.sense is Sense.AT_MOST else "≥"
    return f"{sign} {_value(g, g.required)}"


def _margin(g: Guarantee) -> str:
    m = g.margin
    if not math.isfinite(m):
        return ""
    if g.kind in SHARES:
        return f"{100 * m:+.1f} points"
    return " ".join(s for s in (format_number(m), g.unit) if s)


def tracker_sentence(tracker: dict) -> str:
    """What the simulated tracker was (`Plan.tracker`), in one sentence."""
    parts = []
    if tracker["occlusion_region"] == "capsule":
        parts.append("occlusion over the capsule the world blocks (not the paper's rectangle)")
    if tracker["robust_priors"]:
        parts.append("robust priors (each prior mode mixed with the no-prior model)")
    if tracker["erf"] != "fast":
        parts.append(f"the {tracker['erf']} erf")
    if tracker["perfect_softness"] > 0:
        parts.append(f"perfect priors with soft edges ({tracker['perfect_softness']:g})")
    if not parts:
        return "Tracker: the paper's model (eqs. 3-6, the rectangle A_s(x))."
    return "Tracker: the paper's model with " + ", ".join(parts) + "."


def _title(plan: Plan, wording: Wording) -> list[Block]:
    """The heading and the question asked."""
    room = plan.room
    u = room.units
    conf = f"{plan.confidence:.0%}"
    crowd = (
        str(plan.crowd_levels[0])
        if len(plan.crowd_levels) == 1
        else f"{min(plan.crowd_levels)} to {max(plan.crowd_levels)} "
        f"(evaluated at {', '.join(map(str, plan.crowd_levels))})"
    )
    return [
        Heading(f"Camera plan for {room.name}", 1),
        Para(
            f"Room file {room.source}. Target: tracking error RMSE_tr at most "
            f"{plan.target_rmse:g} {u} with {crowd} people in the room, judged by the "
            f"{conf} upper confidence bound of the simulated RMSE_tr (worst crowd size governs). "
            f"Fidelity '{plan.fidelity.name}'. {tracker_sentence(plan.tracker)}"
        ),
    ]


def _binding_phrase(plan: Plan) -> str:
    g = _binding(plan)
    if g is None:
        return (
            f"the binding requirement is RMSE_tr ≤ {plan.target_rmse:g} {plan.room.units} "
            "(the only one set)"
        )
    judged = _value(g, g.judged)
    bound = "upper" if g.sense is Sense.AT_MOST else "lower"
    return (
        f"the binding requirement is {g.requirement} {_required(g)} (its {bound} bound "
        f"{judged}, margin {_margin(g) or 'n/a'})"
    )


def _recommendation(plan: Plan, wording: Wording) -> list[Block]:
    """The recommendation in one sentence (cameras, priors, cost, binding requirement), or the
    best achievable and what would be needed."""
    u = plan.room.units
    conf = f"{plan.confidence:.0%}"
    out: list[Block] = [Heading("Recommendation", anchor="recommendation")]
    rec = plan.recommendation
    if rec is not None:
        mean, ci, ub, runs = ci_cells(rec, plan)
        out += [
            Para(
                f"Install {plural(rec.n_cameras, 'camera')} at mounts {', '.join(rec.mounts)}, with "
                f"{wording.prior_phrase(rec.prior.spec, u)}, for {money(rec.cost, plan)}; "
                f"{_binding_phrase(plan)}.",
                "rec",
            ),
            Para(
                f"Simulated RMSE_tr {mean} {u} (95% CI {ci}; {conf} upper bound {ub}, {runs} runs "
                f"at the worst crowd size), target {plan.target_rmse:g} {u}."
            ),
            Para(wording.resimulate_hint),
            Code(wording.rerun(plan, rec)),
        ]
        return out
    what = (
        f"every requirement (RMSE_tr at most {plan.target_rmse:g} {u} and the rest; see what it"
        " guarantees below)"
        if plan.has_requirements
        else f"the target of {plan.target_rmse:g} {u}"
    )
    out.append(Para(f"No configuration is shown to meet {what}.", "warn"))
    best = plan.best_achievable
    if best is not None:
        mean, ci, ub, runs = ci_cells(best, plan)
        out.append(
            Para(
                f"Best achievable: {plural(best.n_cameras, 'camera')} at {', '.join(best.mounts)} with "
                f"{wording.prior_phrase(best.prior.spec, u)}, RMSE_tr {mean} {u} (95% CI {ci}; {conf} "
                f"upper bound {ub}), cost {money(best.cost, plan)}."
            )
        )
        out.append(Code(wording.rerun(plan, best)))
    if plan.advice:
        needed = "; ".join(wording.advice_text(a, u) for a in plan.advice)
        out.append(Para(f"What would be needed (any one of): {needed}."))
    return out


def _what(plan: Plan) -> str:
    return "recommended" if plan.feasible else "best achievable"


def _bom(plan: Plan, wording: Wording) -> list[Block]:
    """What to buy: camera models x count x unit price, the priors, the total."""
    if plan.chosen is None:
        return []
    header, rows = bom_table(plan, wording)
    return [
        Heading("Bill of materials", anchor="bill-of-materials"),
        Table(
            header,
            rows,
            f"What to buy for the {_what(plan)} deployment; occluder priors cost a fixed part "
            "plus a part per installed camera.",
        ),
    ]


def _schedule(plan: Plan, wording: Wording) -> list[Block]:
    """Where to mount each camera (the same table as placement.csv)."""
    if plan.chosen is None:
        return []
    header, rows = schedule_table(plan)
    return [
        Heading("Camera schedule", anchor="camera-schedule"),
        Table(header, rows, schedule_caption(plan) + " The same table is in placement.csv."),
    ]


def _drawing(plan: Plan, wording: Wording) -> list[Block]:
    return [
        Heading("Plan drawing", anchor="plan-drawing"),
        Figure(
            "plan",
            f"Floor plan: the {_what(plan)} cameras, their fields of view and how many of them "
            "see each point of the floor.",
        ),
    ]


def _guarantee_rows(plan: Plan) -> tuple[tuple[str, ...], ...]:
    rows = []
    binding = _binding(plan)
    for g in _guarantees(plan):
        if not g.simulated:
            interval = "exact (floor grid)"
        elif not (math.isfinite(g.lower) and math.isfinite(g.upper)):
            interval = "n/a"
        elif g.kind in SHARES:
            interval = f"{_value(g, g.lower)}{INTERVAL_DASH}{_value(g, g.upper)}"
        else:
            interval = format_interval(g.lower, g.upper)
        met = "" if g.required is None else ("yes" if g.met else "NO")
        name = g.requirement + (" (binding)" if g is binding or g.binding else "")
        rows.append((name, _required(g), _value(g, g.value), interval, _margin(g), met))
    return tuple(rows)


def _coverage_sentence(plan: Plan) -> str:
    gs = {g.kind: g for g in _guarantees(plan)}
    parts = []
    blind = gs.get("blind_fraction")
    if blind is not None:
        parts.append(f"{_value(blind, blind.value)} of the free floor is seen by no camera")
    k = [g for g in _guarantees(plan) if g.kind == "k_coverage"]
    parts += [f"{g.requirement}: {_value(g, g.value)}" for g in k]
    if not parts:
        return "Coverage of the floor was not computed for this plan."
    return "Coverage (walls and static occluders, people not counted): " + "; ".join(parts) + "."


def _guarantees_section(plan: Plan, wording: Wording) -> list[Block]:
    """Requirement by requirement, the N-1 table, coverage always."""
    if plan.chosen is None:
        return []
    conf = f"{plan.confidence:.0%}"
    out: list[Block] = [Heading("What it guarantees", anchor="guarantees")]
    rows = _guarantee_rows(plan)
    if rows:
        out.append(
            Table(
                ("requirement", "required", "value", f"{conf} bounds", "margin", "met"),
                rows,
                f"Simulated values are means over runs with their one-sided {conf} lower and "
                "upper confidence bounds; a requirement is judged by one of them (an error's "
                "upper, a probability's lower bound) and the margin is how far that bound is "
                "inside the requirement. Geometric values (blind floor, K-coverage) are exact on "
                "the floor grid.",
            )
        )
    else:
        mean, ci, ub, _ = ci_cells(plan.chosen, plan)
        out.append(
            Para(
                f"RMSE_tr {mean} {plan.room.units} (95% CI {ci}); required ≤ "
                f"{plan.target_rmse:g}, {conf} upper bound {ub}."
            )
        )
    out.append(Para(_coverage_sentence(plan)))
    losses = _camera_loss(plan)
    if losses:
        u = plan.room.units
        out.append(Heading("One camera lost (N-1)", 3))
        out.append(
            Table(
                (
                    "camera lost",
                    f"RMSE_tr ({u})",
                    "95% CI",
                    f"P95 error ({u})",
                    "95% CI",
                    "still meets",
                ),
                tuple(
                    (
                        x.camera,
                        format_number(x.rmse_tr),
                        format_interval(x.rmse_lower, x.rmse_upper),
                        format_number(x.p95_error),
                        format_interval(x.p95_lower, x.p95_upper),
                        ("yes" if x.meets else "no")
                        + ("" if x.simulated else " (model ranking, not simulated)"),
                    )
                    for x in losses
                ),
                "The deployment with each one of its cameras out of service.",
            )
        )
    return out


def _density(plan: Plan, wording: Wording) -> list[Block]:
    return [
        Figure(
            "pixel_density",
            "Pixel density on a person at each floor point from the best-placed chosen camera, in "
            "the DORI bands (detect, observe, recognise, identify) of the edition named in the "
            "legend.",
        )
    ]


#: The leading sections, in reading order.
LEADING = (_title, _recommendation, _bom, _schedule, _drawing, _guarantees_section, _density)
