"""`occplan plan`: recommend camera count, placement and prior mode (a thin layer over occplan.planning.plan).

Exit codes: 0 a recommendation was found, 3 nothing meets the target (the report is still written),
2 bad input, 130 interrupted (finished runs stay in the store).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import typer
from rich import box
from rich.markup import escape
from rich.table import Table

from occplan.cli.app import app, console, err_console
from occplan.cli.options import (
    ErfOpt,
    OcclusionRegionOpt,
    PerfectSoftnessOpt,
    RobustPriorsOpt,
    RoomArg,
    check_output_dir,
    check_store_path,
    cli_executor,
    tracker_options,
)
from occplan.output.format import (
    cost_header,
    format_cost,
    format_interval,
    format_money,
    format_number,
    plural,
)

EXIT_INFEASIBLE = 3


def _fmt(x: float | None) -> str:
    return format_number(x, missing="-")


def _interval(lo: float, hi: float) -> str:
    return format_interval(lo, hi, missing="-")


def _summary(plan: Any) -> None:
    """The rich terminal summary: recommendation (or best achievable and advice), one camera
    more and less, the refined configurations."""
    from occplan.cli.words import CLI_WORDING as words

    room, u, cur = plan.room, plan.room.units, plan.room.costs.currency
    conf = f"{plan.confidence:.0%}"
    rec = plan.recommendation
    if rec is not None:
        _, s, ub = rec.worst(plan.confidence)
        lo, hi = s.ci95()
        console.print(
            f"[bold green]Recommendation[/] for {escape(room.name)}: "
            f"[bold]{plural(rec.n_cameras, 'camera')}[/] at {escape(', '.join(rec.mounts))} with "
            f"{escape(words.prior_phrase(rec.prior.spec, u))}, "
            f"cost {escape(format_money(rec.cost, cur))}",
            highlight=False,
        )
        console.print(
            f"  RMSE_tr {_fmt(s.mean)} {escape(u)} (95% CI {_interval(lo, hi)}, {conf} upper "
            f"{_fmt(ub)}) <= target {plan.target_rmse:g} at M = {max(plan.crowd_levels)}",
            highlight=False,
        )
    else:
        what = (
            "every requirement (RMSE_tr <= " if plan.has_requirements else "the target (RMSE_tr <= "
        )
        console.print(
            f"[bold red]No configuration is shown to meet {what}{plan.target_rmse:g} "
            f"{escape(u)}{' and the rest' if plan.has_requirements else ''})[/] in "
            f"{escape(room.name)}.",
            highlight=False,
        )
        best = plan.best_achievable
        if best is not None:
            _, s, ub = best.worst(plan.confidence)
            console.print(
                f"  Best achievable: {plural(best.n_cameras, 'camera')} at {escape(', '.join(best.mounts))} "
                f"with {escape(words.prior_phrase(best.prior.spec, u))}: RMSE_tr {_fmt(s.mean)} ({conf} upper {_fmt(ub)}), "
                f"cost {escape(format_money(best.cost, cur))}",
                highlight=False,
            )
        for advice in plan.advice:
            console.print(f"  would need: {escape(words.advice_text(advice, u))}", highlight=False)
    _guarantees(plan)
    for key, what in (("one_less", "one camera less"), ("one_more", "one camera more")):
        nb = getattr(plan.neighbours, key)
        if nb is not None and plan.chosen is not None:
            console.print(
                f"  {what}: {escape(', '.join(nb.mounts))} + {escape(str(nb.prior.spec))}: RMSE_tr "
                f"{_fmt(nb.worst_mean())} ({conf} upper {_fmt(nb.upper(plan.confidence))}), "
                f"cost {escape(format_money(nb.cost - plan.chosen.cost, cur, signed=True))}",
                highlight=False,
            )
    _refined_table(plan)


_SHARES = ("blind_fraction", "k_coverage", "track_loss", "zone_dori")


def _guarantee_value(g: Any, x: float | None) -> str:
    """A guarantee's value (or its requirement) in its unit: shares as percentages."""
    if x is None or x != x:
        return "-"
    if g.kind in _SHARES:
        return f"{x:.1%}"
    return f"{_fmt(x)}{' ' + g.unit if g.unit else ''}"


def _guarantees(plan: Any) -> None:
    """What the chosen deployment guarantees: each required value by its bound, the coverage,
    the binding requirement, and the N-1 table."""
    if plan.chosen is None:
        return
    conf = f"{plan.confidence:.0%}"
    for g in plan.guarantees:
        if g.kind == "rmse_tr":
            continue  # said above
        if g.required is None and g.kind not in ("p95_error", "blind_fraction", "k_coverage"):
            continue
        value = _guarantee_value(g, g.value)
        if g.required is None:
            verdict = "[dim](reported)[/]"
        else:
            mark = "[green]met[/]" if g.met else "[red]missed[/]"
            side = "upper" if g.sense.value == "<=" else "lower"
            bound = f" ({conf} {side} {_guarantee_value(g, g.judged)})" if g.simulated else ""
            verdict = f"{escape(g.sense.value)} {_guarantee_value(g, g.required)}: {mark}"
            value += bound
        console.print(f"  {escape(g.requirement)} {escape(value)} {verdict}", highlight=False)
    if plan.binding is not None:
        console.print(
            f"  binding requirement: {escape(plan.binding.requirement)} (smallest relative margin)",
            highlight=False,
        )
    for x in plan.camera_loss:
        how = "simulated" if x.simulated else "ranked by the model, not simulated"
        vals = (
            f"RMSE_tr {_fmt(x.rmse_tr)} (95% CI {_interval(x.rmse_lower, x.rmse_upper)}), "
            f"P95 {_fmt(x.p95_error)}"
            if x.simulated
            else f"predicted RMSE {_fmt(x.predicted_rmse)}"
        )
        ok = "[green]meets[/]" if x.meets else "[red]misses[/]"
        console.print(f"  without {escape(x.camera)}: {vals}: {ok} ({how})", highlight=False)


def _refined_table(plan: Any) -> None:
    """The refined configurations as a table, and what the race did."""
    cur, conf = plan.room.costs.currency, f"{plan.confidence:.0%}"
    t = Table(
        title="Configurations refined (the report lists every one)",
        title_justify="left",
        box=box.SIMPLE_HEAD,
        pad_edge=False,
    )
    shown = sorted(
        (c for c in plan.configurations if c.refined), key=lambda c: (c.cost, c.worst_mean())
    )
    # Ids and words are never split: the mounts wrap only after a comma, the status only between
    # its words; every other column keeps its cells whole (no_wrap).
    longest_id = max((len(m) + 1 for c in shown for m in c.mounts), default=1)
    longest_word = max((len(w) for c in shown for w in c.status.value.split()), default=1)
    t.add_column("N", justify="right", no_wrap=True)
    t.add_column("mounts", min_width=longest_id)
    t.add_column("priors", no_wrap=True)
    t.add_column(escape(cost_header(cur)), justify="right", no_wrap=True)
    t.add_column("RMSE_tr", justify="right", no_wrap=True)
    t.add_column("95% CI", justify="right", no_wrap=True)
    t.add_column(f"{conf} up", justify="right", no_wrap=True)
    t.add_column("runs", justify="right", no_wrap=True)
    t.add_column("status", min_width=longest_word)
    for c in shown:
        _, s, ub = c.worst(plan.confidence)
        lo, hi = s.ci95()
        style = "bold green" if c is plan.recommendation else None
        t.add_row(
            str(c.n_cameras),
            escape(", ".join(c.mounts)),
            escape(str(c.prior.spec)),
            format_cost(c.cost),
            _fmt(s.mean),
            _interval(lo, hi),
            _fmt(ub),
            str(s.runs),
            escape(c.status.value),
            style=style,
        )
    if console.width < 100:
        t.padding = (0, 0)  # a narrow terminal: one space between columns, not three
    console.print(t)
    if shown:
        from occplan.output.words import status_legend

        legend = status_legend(c.status for c in shown)
        console.print(f"[dim]status: {escape(legend)}[/]", highlight=False)
    total = len(plan.configurations)
    screened = sum(bool(c.screen) for c in plan.configurations)
    dropped = sum(c.status.dropped for c in plan.configurations)
    console.print(
        f"[dim]{plural(total, 'configuration')}, {screened} screened, {dropped} dropped by "
        f"confidence interval, {len(shown)} refined; {plural(plan.runs_computed, 'run')} "
        f"simulated, {plan.runs_cached} from the store; {plan.seconds:.1f} s[/]",
        highlight=False,
    )
    if plan.tracker_options:  # not the paper's model: say which tracker every run simulated
        from occplan.output.report_sections import tracker_sentence

        console.print(f"[dim]{escape(tracker_sentence(plan.tracker))}[/]", highlight=False)


@app.command("plan")
def plan_command(
    room_file: RoomArg,
    target_rmse: float = typer.Option(
        None,
        "--target-rmse",
        help="Required tracking RMSE (room units). Default: the room's [requirements] target_rmse.",
        show_default=False,
    ),
    p95: float = typer.Option(
        None,
        "--p95",
        help="Required 95th percentile of the per-step error (room units); overrides the room's.",
        show_default=False,
    ),
    max_blind: float = typer.Option(
        None,
        "--max-blind",
        help="Largest share of the free floor no camera may see (0-1); overrides the room's.",
        show_default=False,
    ),
    survive_camera_loss: bool = typer.Option(
        None,
        "--survive-camera-loss/--no-survive-camera-loss",
        help="Every requirement must hold with any one camera out. Default: the room's.",
        show_default=False,
    ),
    occluders: str = typer.Option(
        None,
        "--occluders",
        "-m",
        help="People in the room: M, or a range A:B (the worst case governs). Default: the room's.",
    ),
    max_cameras: int = typer.Option(
        None, "--max-cameras", help="Most cameras to consider (default: every mount)."
    ),
    confidence: float = typer.Option(
        0.95, "--confidence", help="Level of the upper confidence bound that must meet the target."
    ),
    fidelity: str = typer.Option(
        "standard", "--fidelity", help="quick, standard or paper (L 1000, T 4000, >= 5 runs)."
    ),
    executor: str = typer.Option("local", "--executor", help="local (process pool) or dask."),
    workers: int = typer.Option(
        None, "--workers", "-w", help="Worker processes (default: all cores)."
    ),
    scheduler: str = typer.Option(None, "--scheduler", help="Dask scheduler address."),
    store: Path = typer.Option(
        None, "--store", help="Results store (default .occplan/results.sqlite)."
    ),
    report: Path = typer.Option(
        None,
        "--report",
        help="Write report.html, .md, .json and .pdf, placement.csv, figures, deployment.toml (a "
        "room file of the recommended cameras), placement.dxf and placement.geojson.",
    ),
    seed: int = typer.Option(0, "--seed", help="Base seed; run r uses run_seed(seed, r)."),
    occlusion_region: str = OcclusionRegionOpt,
    robust_priors: bool = RobustPriorsOpt,
    erf: str = ErfOpt,
    perfect_softness: float = PerfectSoftnessOpt,
    json_out: bool = typer.Option(False, "--json", help="Print the plan as JSON on stdout."),
) -> None:
    """Recommend the cheapest cameras + occluder priors meeting every requirement (--target-rmse,
    --p95, --max-blind, --survive-camera-loss and the room's [requirements] and [[zones]]).

    Screens every camera set (named, evenly spaced, optimised) with every prior mode of the room's
    costs table, drops the clearly infeasible or dominated, refines the rest by cost; exit code 3 when
    nothing meets the target (the report still says what would be needed).
    """
    check_output_dir(report, "--report")  # a bad --report or --store fails now, not after hours
    check_store_path(store)
    options = tracker_options(occlusion_region, robust_priors, erf, perfect_softness)  # keyed
    from occplan.cli.words import CLI_WORDING
    from occplan.engine.config import model_version
    from occplan.engine.fidelity import fidelity_of
    from occplan.engine.placement_table import PlacementTable
    from occplan.engine.store import open_store
    from occplan.engine.sweep import SweepInterrupted
    from occplan.model.bundled import resolve_room_path
    from occplan.model.room import load_room
    from occplan.output.progress import RichProgress
    from occplan.output.report import write_report
    from occplan.output.serialise import plan_json
    from occplan.planning.evaluate import EngineEvaluator
    from occplan.planning.plan import parse_occluders, requirements_of
    from occplan.planning.plan import plan as make_plan

    room = load_room(resolve_room_path(room_file))
    levels = parse_occluders(occluders, room)
    requirements_of(room, target_rmse, p95, max_blind, survive_camera_loss)  # fail before work
    fid = fidelity_of(fidelity)
    ex = cli_executor(executor, workers, scheduler, (None, None, None))

    def stage(msg: str) -> None:
        err_console.print(f"[dim]{escape(msg)}[/]", highlight=False)

    with open_store(store) as st:
        evaluator = EngineEvaluator(
            store=st,
            executor=ex,
            progress=RichProgress("runs", console=err_console),
            base_seed=seed,
            tracker_options=options,
        )
        try:
            with ex:
                if not PlacementTable(st).holds_room(room.content_hash, model_version()):
                    # a new room: the workers load while the cameras are placed; a repeat starts
                    # them only when a run is missing (none when every run asked is stored)
                    getattr(ex, "start", lambda: None)()
                result = make_plan(
                    room,
                    target_rmse,
                    levels,
                    max_cameras=max_cameras,
                    confidence=confidence,
                    p95_error=p95,
                    max_blind_fraction=max_blind,
                    survive_camera_loss=survive_camera_loss,
                    fidelity=fid,
                    evaluator=evaluator,
                    on_stage=stage,
                )
        except SweepInterrupted as exc:
            err_console.print(f"[yellow]{escape(str(exc))}[/]", highlight=False, soft_wrap=True)
            raise typer.Exit(130) from None
    if report is not None:
        stage(f"writing the report to {report}")
        write_report(result, report, CLI_WORDING)
    if json_out:
        sys.stdout.write(plan_json(result, CLI_WORDING) + "\n")
    else:
        _summary(result)
        if report is not None:
            console.print(
                f"report: {escape(str(report / 'report.html'))} (and report.md, report.json, "
                "report.pdf, placement.csv, figures/"
                + (
                    ", deployment.toml, placement.dxf, placement.geojson)" if result.chosen else ")"
                ),
                highlight=False,
            )
    if not result.feasible:
        raise typer.Exit(EXIT_INFEASIBLE)
