"""The planner's report: report.html (self-contained, figures embedded), report.md, report.json,
report.pdf (`output.pdf_report`), placement.csv, the figures as PNG and SVG, and the deployment:
deployment.toml, placement.dxf and placement.geojson (see docs/planner.md, "Reading the report").

The report is built once as a list of blocks (`output.report_blocks`) and rendered to Markdown and
to HTML, so the two always say the same. It leads with what an engineer hands on
(`output.report_sections`: the recommendation, bill of materials, camera schedule, plan drawing,
guarantees, pixel density), then the trade-offs (`output.report_tradeoffs`), then the research
material in an appendix, collapsed in HTML (`output.report_appendix`).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

from occplan.model.options import deployment_room, deployment_toml
from occplan.model.room import Room
from occplan.output.report_appendix import appendix
from occplan.output.report_blocks import (
    Block,
    Code,
    Details,
    Figure,
    Heading,
    Para,
    Table,
    render_html,
    render_markdown,
)
from occplan.output.report_sections import LEADING
from occplan.output.report_tradeoffs import TRADEOFFS
from occplan.output.schedule import leading_dict, write_placement_csv
from occplan.output.serialise import plan_to_dict
from occplan.output.words import API_WORDING, Wording
from occplan.planning.plan import Plan

__all__ = [
    "DEPLOYMENT_FILE",
    "deployment_of",
    "Block",
    "Code",
    "Details",
    "Figure",
    "Heading",
    "Para",
    "Table",
    "blocks",
    "render_html",
    "render_markdown",
    "report_dict",
    "write_report",
]


def blocks(plan: Plan, wording: Wording = API_WORDING) -> list[Block]:
    """The report's content, in reading order: the leading sections, the trade-offs, the appendix;
    `wording` names the settings the way the reader sets them (the CLI passes its own)."""
    out = [b for section in LEADING for b in section(plan, wording)]
    out += [b for section in TRADEOFFS for b in section(plan, wording)]
    return out + appendix(plan, wording)


def report_dict(plan: Plan, wording: Wording = API_WORDING) -> dict:
    """report.json: the plan's JSON (`serialise.plan_to_dict`) with the report's leading data
    (bom, schedule, guarantees, binding, camera_loss) added where the plan's JSON lacks them."""
    doc = plan_to_dict(plan, wording)
    for key, value in leading_dict(plan, wording).items():
        doc.setdefault(key, value)
    return doc


#: The room file of the recommended cameras that `write_report` writes beside the report.
DEPLOYMENT_FILE = "deployment.toml"


def deployment_of(plan: Plan) -> Room:
    """A room whose mounts are exactly the chosen cameras, each at its physical mount with its
    chosen model, heading and height (`occplan.model.options.deployment_room`), carrying the
    requirements the plan was asked: re-tracking all its cameras re-simulates
    it and `occplan regions deployment.toml` checks its coverage."""
    assert plan.chosen is not None
    room = deployment_room(plan.site_room or plan.room, plan.chosen.mounts)
    return replace(room, requirements=plan.requirements)


#: How long the parent waits for the forked PDF writer (it takes 1-4 s) before it stops the child
#: and writes report.pdf itself: a forked child can deadlock on a lock another thread held.
PDF_CHILD_TIMEOUT_S = 120.0


def _start_pdf(plan: Plan, out: Path, wording: Wording) -> Any:
    """A forked process writing report.pdf (it shares the plan, nothing is pickled), or None on
    one core or where fork is missing; `write_report` writes the PDF itself if the child fails."""
    import multiprocessing as mp
    import os

    if "fork" not in mp.get_all_start_methods() or len(os.sched_getaffinity(0)) < 2:
        return None
    child = mp.get_context("fork").Process(
        target=_write_pdf_quietly, args=(plan, out, wording), daemon=True
    )
    child.start()
    return child


def _write_pdf_quietly(plan: Plan, out: Path, wording: Wording) -> None:
    """The forked child's work: report.pdf, or exit code 1 (the parent then writes it itself and
    raises whatever it raises there)."""
    import os

    from occplan.output.pdf_report import write_pdf

    try:
        write_pdf(plan, out, wording=wording)
    except BaseException:
        os._exit(1)


def write_report(
    plan: Plan, out_dir: str | Path, wording: Wording = API_WORDING
) -> dict[str, Path]:
    """Write report.html, report.md, report.json, report.pdf (A4), placement.csv,
    figures/*.png|svg and, when the plan chose cameras, deployment.toml (`deployment_of`) with
    placement.dxf and placement.geojson (`occplan.output.exports`) into out_dir
    (`wording`: how the report names settings; the CLI passes its own)."""
    from occplan.output.exports import write_exports
    from occplan.output.figures import save_figures
    from occplan.output.pdf_report import write_pdf
    from occplan.output.serialise import _json_clean

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    pdf_child = _start_pdf(plan, out, wording)  # the PDF beside the rest, on another core
    figs = save_figures(plan, out / "figures")
    items = blocks(plan, wording)
    files: dict[str, Path] = {}
    md = render_markdown(items, {k: f"figures/{v['png'].name}" for k, v in figs.items()})
    files["report.md"] = out / "report.md"
    files["report.md"].write_text(md, encoding="utf-8")
    images = {k: v["png"].read_bytes() for k, v in figs.items()}
    files["report.html"] = out / "report.html"
    files["report.html"].write_text(
        render_html(items, images, f"Camera plan for {plan.room.name}"), encoding="utf-8"
    )
    files["report.json"] = out / "report.json"
    text = json.dumps(_json_clean(report_dict(plan, wording)), indent=2)
    files["report.json"].write_text(text, encoding="utf-8")
    files["placement.csv"] = write_placement_csv(plan, out / "placement.csv")
    if pdf_child is not None:
        pdf_child.join(PDF_CHILD_TIMEOUT_S)
        if pdf_child.is_alive():  # stuck (a lock held by another thread at the fork): stop it
            pdf_child.kill()
            pdf_child.join()
    if pdf_child is None or pdf_child.exitcode != 0:  # one core, no fork, failed or stuck: here
        write_pdf(plan, out, wording=wording)
    files["report.pdf"] = out / "report.pdf"
    if plan.chosen is not None:
        deployment = deployment_of(plan)
        files[DEPLOYMENT_FILE] = out / DEPLOYMENT_FILE
        files[DEPLOYMENT_FILE].write_text(deployment_toml(deployment), encoding="utf-8")
        files.update(write_exports(deployment, deployment.mount_ids, out))
    for name, v in figs.items():
        files[f"figures/{name}.png"] = v["png"]
        files[f"figures/{name}.svg"] = v["svg"]
    return files
