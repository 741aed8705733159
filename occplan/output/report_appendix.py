"""The report's appendix, the research material behind the recommendation: how the race ran, every
configuration with its status, the convex relaxation's placement and certificate, and the
predicted error map with how well it ranks camera sets. Each part is a `Details` block: collapsed
in the HTML page, a plain section in Markdown."""

from __future__ import annotations

from collections import Counter

from occplan.output.format import cost_header, format_cost, format_number
from occplan.output.report_blocks import Block, Details, Figure, Heading, Para, Table
from occplan.output.report_sections import ci_cells
from occplan.output.words import Wording, status_legend
from occplan.planning.plan import Plan

__all__ = ["appendix"]


def _method(plan: Plan, wording: Wording) -> Details:
    """How this was computed: the runs, the store, what the race did."""
    f = plan.fidelity.planner
    counts = Counter(c.status for c in plan.configurations)
    tally = ", ".join(f"{n} {s.value}" for s, n in sorted(counts.items(), key=lambda x: -x[1]))
    items: list[Block] = [
        Para(
            f"Every configuration was screened with {f.screen_runs} runs of {f.screen_steps} steps "
            f"({f.screen_particles} particles) at {plan.design_occluders} people; those clearly "
            "missing the target or clearly beaten by one costing no more (on the same simulated "
            f"crowds) were dropped; the rest were refined in order of cost with {f.min_runs} to "
            f"{f.max_runs} runs of {f.steps} steps ({f.particles} particles) at every crowd size. "
            f"{plan.runs_computed} runs were simulated and {plan.runs_cached} reused from the "
            f"results store, in {plan.seconds:.0f} s. Intervals of RMSE_tr are Student-t intervals "
            "of its mean over runs on the log scale (an error is never negative, nor is its "
            "interval); a paired comparison uses the t-interval of the per-run differences."
        ),
        Para(f"Outcome of the {len(plan.configurations)} configurations: {tally}."),
    ]
    return Details("How this was computed (the race)", tuple(items), "appendix-race")


def _configurations(plan: Plan, wording: Wording) -> Details:
    """Every configuration with its results and status."""
    conf = f"{plan.confidence:.0%}"
    rows = []
    for c in sorted(plan.configurations, key=lambda c: (c.n_cameras, c.cost, c.worst_mean())):
        mean, ci, ub, runs = ci_cells(c, plan)
        rows.append(
            (
                str(c.n_cameras),
                ",".join(c.mounts),
                "; ".join(c.cameras.sources),
                str(c.prior.spec),
                format_cost(c.cost),
                mean,
                ci,
                ub,
                runs,
                format_number(c.cameras.predicted_rmse),
                c.status.value,
            )
        )
    legend = status_legend(c.status for c in plan.configurations)
    cost, upper = cost_header(plan.room.costs.currency), f"{conf} upper"
    header = ("N", "mounts", "camera set", "priors", cost, "RMSE_tr", "95% CI", upper, "runs")
    items = (Table((*header, "predicted", "status"), tuple(rows)), Para(f"Status: {legend}."))
    return Details("All configurations", items, "appendix-configurations")


def _placement(plan: Plan, wording: Wording) -> Details:
    """The convex placement for each N with its certificate."""
    u = plan.room.units
    rows = tuple(
        (
            str(n),
            ",".join(s.mount_ids),
            f"{s.value:.4g}",
            f"{s.bound:.4g}",
            f"{s.gap:.3g}",
            str(s.swaps),
            format_number(plan.model.predicted_rmse(s.indices)),
        )
        for n, s in sorted(plan.selections.items())
    )
    header = ("N", "optimised mounts", "objective", "bound", "gap", "swaps")
    items: list[Block] = [
        Table((*header, f"predicted RMSE ({u})"), rows),
        Para(
            "Objective: mean over the floor of log det of the expected Fisher information. No set "
            "of N cameras can exceed the bound; a gap near 0 means the choice is provably (near) "
            "optimal for this criterion."
        ),
    ]
    if not plan.room.is_2d:
        items += _mount_heights(plan)
    return Details("Placement by convex optimisation", tuple(items), "appendix-placement")


def _mount_heights(plan: Plan) -> list[Block]:
    """Height and tilt of every mount the placement or the recommendation names (2.5-D rooms)."""
    named = [m for _, s in sorted(plan.selections.items()) for m in s.mount_ids]
    ids = dict.fromkeys(named + list(plan.chosen.mounts if plan.chosen is not None else ()))
    models = {mid: plan.room.mount(mid).model for mid in ids}
    rows = tuple((i, format_number(m.height), format_number(m.tilt_deg)) for i, m in models.items())
    return [Table(("mount", f"height ({plan.room.units})", "tilt (° down)"), rows)]


def _error_map(plan: Plan, wording: Wording) -> Details:
    """The predicted error map and how well the prediction ranks camera sets."""
    items: list[Block] = [
        Figure(
            "error_map",
            "Predicted error per floor point from the cameras' Fisher information and the chance "
            "that people block each view (a snapshot bound that ignores the tracker's memory of the "
            "motion: read it for where the weak spots are, not as the error to expect).",
        )
    ]
    pq = plan.prediction
    rows = []
    for p in plan.priors:
        q = pq.get(p.spec)
        if q is not None:
            rows.append((str(p.spec), format_number(q.spearman, 2), format_number(q.ratio, 3)))
    if rows:
        items += [
            Heading("Calibration of the prediction", 3),
            Table(("priors", "rank correlation (Spearman)", "simulated / predicted"), tuple(rows)),
            Para(
                "How well the predicted RMSE ranks the camera sets against the simulation (1 = "
                "same order), and the typical ratio of the simulated RMSE_tr to the prediction "
                "(below 1: the tracker's memory of the motion does better than the snapshot bound)."
            ),
        ]
    return Details("Predicted error map", tuple(items), "appendix-error-map")


def appendix(plan: Plan, wording: Wording) -> list[Block]:
    """The appendix: its heading and the collapsed parts."""
    parts = (_method, _configurations, _placement, _error_map)
    out: list[Block] = [Heading("Appendix: how the recommendation was found", anchor="appendix")]
    return out + [part(plan, wording) for part in parts]
