"""The planner's report: report.html (self-contained, figures embedded), report.md, report.json,
placement.csv and the figures as PNG and SVG (see docs/planner.md for how to read it).

The report is built once as a list of blocks (headings, paragraphs, tables, figures) and rendered to
Markdown and to HTML, so the two always say the same. Every string that comes from the user (room,
mount and occluder names, currency, units) is escaped: in the HTML with `html.escape`, in the
Markdown by `_md_text` (HTML-special characters as entities, Markdown punctuation with a backslash,
code in a fence longer than any backtick run it holds), so a viewer that renders raw HTML or links
still shows the strings as text.
"""

from __future__ import annotations

import base64
import csv
import html
import re
from dataclasses import dataclass
from pathlib import Path

from occplan.output.format import (
    cost_header,
    format_cost,
    format_interval,
    format_money,
    format_number,
    plural,
)
from occplan.output.serialise import placement_rows, plan_json
from occplan.output.words import API_WORDING, Wording, status_legend
from occplan.planning.configuration import Configuration
from occplan.planning.plan import Plan

# ---------------------------------------------------------------------------------------------
# Blocks
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Heading:
    text: str
    level: int = 2


@dataclass(frozen=True)
class Para:
    text: str
    css: str = ""


@dataclass(frozen=True)
class Code:
    text: str


@dataclass(frozen=True)
class Table:
    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]


@dataclass(frozen=True)
class Figure:
    name: str
    caption: str


Block = Heading | Para | Code | Table | Figure


def _ci(c: Configuration, plan: Plan) -> tuple[str, str, str, str]:
    m, s, ub = c.worst(plan.confidence)
    if not s.rmse_tr:
        return "n/a", "n/a", "n/a", "0"
    lo, hi = s.ci95()
    return (
        format_number(s.mean),
        format_interval(lo, hi),
        format_number(ub),
        str(s.runs),
    )


def _money(x: float, plan: Plan) -> str:
    return format_money(x, plan.room.costs.currency)


def _title(plan: Plan, wording: Wording) -> list[Block]:
    """The heading and the question asked."""
    room = plan.room
    u = plan.room.units
    conf = f"{plan.confidence:.0%}"
    crowd = (
        str(plan.crowd_levels[0])
        if len(plan.crowd_levels) == 1
        else f"{min(plan.crowd_levels)} to {max(plan.crowd_levels)} "
        f"(evaluated at {', '.join(map(str, plan.crowd_levels))})"
    )
    out: list[Block] = [
        Heading(f"Camera plan for {room.name}", 1),
        Para(
            f"Room file {room.source}. Target: tracking error RMSE_tr at most "
            f"{plan.target_rmse:g} {u} with {crowd} people in the room, judged by the "
            f"{conf} upper confidence bound of the simulated RMSE_tr (worst crowd size governs). "
            f"Fidelity '{plan.fidelity.name}'."
        ),
    ]
    return out


def _recommendation(plan: Plan, wording: Wording) -> list[Block]:
    """The recommendation, or the best achievable and what would be needed."""
    u = plan.room.units
    conf = f"{plan.confidence:.0%}"
    out: list[Block] = []
    out.append(Heading("Recommendation"))
    rec = plan.recommendation
    if rec is not None:
        mean, ci, ub, runs = _ci(rec, plan)
        out += [
            Para(
                f"Install {plural(rec.n_cameras, 'camera')} at mounts {', '.join(rec.mounts)}, with "
                f"{wording.prior_phrase(rec.prior.spec, u)}. Total cost {_money(rec.cost, plan)} "
                f"(cameras {format_cost(rec.cameras.camera_cost)}, priors "
                f"{format_cost(rec.prior.cost(rec.n_cameras))}).",
                "rec",
            ),
            Para(
                f"Simulated RMSE_tr {mean} {u} (95% CI {ci}; {conf} upper bound {ub}, {runs} runs "
                f"at the worst crowd size), target {plan.target_rmse:g} {u}."
            ),
            Para(wording.resimulate_hint),
            Code(wording.rerun(plan, rec)),
        ]
    else:
        best = plan.best_achievable
        out.append(
            Para(
                f"No configuration meets the target of {plan.target_rmse:g} {u}. ",
                "warn",
            )
        )
        if best is not None:
            mean, ci, ub, runs = _ci(best, plan)
            out.append(
                Para(
                    f"Best achievable: {plural(best.n_cameras, 'camera')} at {', '.join(best.mounts)} with "
                    f"{wording.prior_phrase(best.prior.spec, u)}, RMSE_tr {mean} {u} (95% CI {ci}; {conf} upper "
                    f"bound {ub}), cost {_money(best.cost, plan)}."
                )
            )
            out.append(Code(wording.rerun(plan, best)))
        if plan.advice:
            needed = "; ".join(wording.advice_text(a, u) for a in plan.advice)
            out.append(Para(f"What would be needed (any one of): {needed}."))

    out += [Figure("plan", "Floor plan: chosen cameras, their fields of view and coverage.")]
    return out


def _neighbours(plan: Plan, wording: Wording) -> list[Block]:
    """One camera more or less, with the same priors."""
    room = plan.room
    conf = f"{plan.confidence:.0%}"
    out: list[Block] = []
    chosen = plan.chosen
    if chosen is not None:
        out.append(Heading("One camera more or less"))
        rows = []
        for key, what in (("one_less", "one camera less"), ("one_more", "one camera more")):
            nb = getattr(plan.neighbours, key)
            if nb is None:
                rows.append((what, "not possible", "", "", "", ""))
                continue
            mean, ci, ub, _ = _ci(nb, plan)
            meets = ub != "n/a" and nb.upper(plan.confidence) <= plan.target_rmse
            verdict = "meets" if meets else "misses"
            rows.append(
                (
                    what,
                    f"{','.join(nb.mounts)} + {nb.prior.spec}",
                    format_cost(nb.cost - chosen.cost, signed=True),
                    mean,
                    ub,
                    verdict,
                )
            )
        out.append(
            Table(
                (
                    "change",
                    "configuration",
                    cost_header(room.costs.currency) + " change",
                    "RMSE_tr",
                    f"{conf} upper",
                    "target",
                ),
                tuple(rows),
            )
        )
    return out


def _sensitivity(plan: Plan, wording: Wording) -> list[Block]:
    """RMSE_tr against the crowd size for the chosen cameras (Fig. 12)."""
    conf = f"{plan.confidence:.0%}"
    out: list[Block] = []
    out.append(Heading("Sensitivity to the crowd"))
    if plan.sensitivity:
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
        out.append(
            Table(("priors", "people M", "RMSE_tr", "95% CI", f"{conf} upper", "runs"), tuple(rows))
        )
        out.append(
            Para(
                "The chosen cameras with the chosen priors and with the two extremes (no priors, "
                "perfect priors): their difference is what occluder priors can buy at each crowd "
                "size (the paper's Fig. 12)."
            )
        )
    out.append(Figure("crowd_sensitivity", "RMSE_tr against the number of people."))
    return out


def _tradeoffs(plan: Plan, wording: Wording) -> list[Block]:
    """RMSE_tr against N and cost, and the Pareto front."""
    room = plan.room
    out: list[Block] = []
    out.append(Heading("Trade-offs"))
    out.append(
        Figure(
            "rmse_vs_cameras",
            "RMSE_tr against the number of cameras for each way of obtaining occluder priors "
            "(best camera set of each size; bars: 95% CI; filled: refined runs, hollow: screening).",
        )
    )
    out.append(
        Figure("pareto", "Cost against RMSE_tr of every configuration, with the Pareto front.")
    )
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
    out.append(Heading("Pareto front", 3))
    out.append(
        Table(("N", "mounts", "priors", cost_header(room.costs.currency), "RMSE_tr", "stage"), rows)
    )
    return out


def _required(plan: Plan, wording: Wording) -> list[Block]:
    """The RMSE_occ needed with N cameras (Fig. 11)."""
    u = plan.room.units
    out: list[Block] = []
    out.append(Heading("Occluder-prior accuracy needed (Fig. 11)", 3))
    rows = []
    for r in plan.required:
        if r.rmse_occ_needed is None:
            need = "not reachable, even with perfect priors"
        elif r.no_priors_needed:
            need = "no priors needed"
        else:
            need = f"RMSE_occ ≤ {format_number(r.rmse_occ_needed)} {u}"
        rows.append((str(r.n_cameras), ",".join(r.mounts), need))
    out.append(Table(("N", "mounts", "needed"), tuple(rows)))
    out.append(
        Figure(
            "required_rmse_occ",
            "How accurate occluder priors must be (RMSE_occ) to reach the target with N cameras, "
            "interpolated across the prior modes' screening runs.",
        )
    )
    return out


def _error_map(plan: Plan, wording: Wording) -> list[Block]:
    """The predicted error map and how well the prediction ranks camera sets."""
    out: list[Block] = []
    out.append(Heading("Predicted error map"))
    out.append(
        Figure(
            "error_map",
            "Predicted error per floor point from the cameras' Fisher information and the chance "
            "that people block each view (a snapshot bound that ignores the tracker's memory of the "
            "motion: read it for where the weak spots are, not as the error to expect).",
        )
    )
    pq = plan.prediction
    if pq:
        rows = []
        for p in plan.priors:
            q = pq.get(p.spec)
            if q is not None:
                rows.append((str(p.spec), format_number(q.spearman, 2), format_number(q.ratio, 3)))
        out.append(
            Table(("priors", "rank correlation (Spearman)", "simulated / predicted"), tuple(rows))
        )
        out.append(
            Para(
                "How well the predicted RMSE ranks the camera sets against the simulation (1 = same "
                "order), and the typical ratio of the simulated RMSE_tr to the prediction (below 1: "
                "the tracker's memory of the motion does better than the snapshot bound)."
            )
        )
    return out


def _placement(plan: Plan, wording: Wording) -> list[Block]:
    """The convex placement for each N with its certificate."""
    u = plan.room.units
    out: list[Block] = []
    out.append(Heading("Placement by convex optimisation"))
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
    out.append(
        Table(
            (
                "N",
                "optimised mounts",
                "objective",
                "bound",
                "gap",
                "swaps",
                f"predicted RMSE ({u})",
            ),
            rows,
        )
    )
    out.append(
        Para(
            "Objective: mean over the floor of log det of the expected Fisher information. No set "
            "of N cameras can exceed the bound; a gap near 0 means the choice is provably (near) "
            "optimal for this criterion."
        )
    )
    if not plan.room.is_2d:
        out += _mount_heights(plan)
    return out


def _mount_heights(plan: Plan) -> list[Block]:
    """Height and tilt of every mount the placement or the recommendation names (2.5-D rooms)."""
    named = [m for _, s in sorted(plan.selections.items()) for m in s.mount_ids]
    ids = dict.fromkeys(named + list(plan.chosen.mounts if plan.chosen is not None else ()))
    models = {mid: plan.room.mount(mid).model for mid in ids}
    rows = tuple((i, format_number(m.height), format_number(m.tilt_deg)) for i, m in models.items())
    return [Table(("mount", f"height ({plan.room.units})", "tilt (° down)"), rows)]


def _configurations(plan: Plan, wording: Wording) -> list[Block]:
    """Every configuration with its results and status."""
    conf = f"{plan.confidence:.0%}"
    out: list[Block] = []
    out.append(Heading("All configurations"))
    rows = []
    for c in sorted(plan.configurations, key=lambda c: (c.n_cameras, c.cost, c.worst_mean())):
        mean, ci, ub, runs = _ci(c, plan)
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
    out.append(Table((*header, "predicted", "status"), tuple(rows)))
    out.append(Para(f"Status: {legend}."))
    return out


def _method(plan: Plan, wording: Wording) -> list[Block]:
    """How this was computed: the runs and the store."""
    out: list[Block] = []
    f = plan.fidelity.planner
    out += [
        Heading("How this was computed"),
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
    ]
    return out


_SECTIONS = (
    _title,
    _recommendation,
    _neighbours,
    _sensitivity,
    _tradeoffs,
    _required,
    _error_map,
    _placement,
    _configurations,
    _method,
)


def blocks(plan: Plan, wording: Wording = API_WORDING) -> list[Block]:
    """The report's content, in reading order: one function per section; `wording` names the
    settings the way the reader sets them (the CLI passes its own)."""
    return [b for section in _SECTIONS for b in section(plan, wording)]


# ---------------------------------------------------------------------------------------------
# Rendering
# ---------------------------------------------------------------------------------------------


_MD_PUNCT = re.compile(r"([\\`*\[\]#~])|(?<![A-Za-z0-9])_|_(?![A-Za-z0-9])")
_MD_ENTITIES = {"&": "&amp;", "<": "&lt;", ">": "&gt;"}


def _md_text(s: str) -> str:
    """Text as Markdown that renders to exactly this text: no raw HTML, link, image or emphasis
    (underscores inside words, as in RMSE_tr, are left alone: they emphasise nothing)."""
    s = _MD_PUNCT.sub(lambda m: "\\" + m.group(0), s)
    return re.sub(r"[&<>]", lambda m: _MD_ENTITIES[m.group(0)], s)


def _md_cell(s: str) -> str:
    return _md_text(s).replace("|", "\\|").replace("\n", " ")


def _md_fence(text: str) -> str:
    """A backtick fence longer than any run of backticks in the text (CommonMark 4.5)."""
    longest = max((len(r) for r in re.findall(r"`+", text)), default=0)
    return "`" * max(3, longest + 1)


def render_markdown(items: list[Block], figure_files: dict[str, str] | None = None) -> str:
    lines: list[str] = []
    for b in items:
        if isinstance(b, Heading):
            lines += ["#" * b.level + " " + _md_text(b.text).replace("\n", " "), ""]
        elif isinstance(b, Para):
            text = _md_text(b.text)
            lines += [("**" + text.strip() + "**") if b.css else text, ""]
        elif isinstance(b, Code):
            fence = _md_fence(b.text)
            lines += [fence, b.text, fence, ""]
        elif isinstance(b, Table):
            lines.append("| " + " | ".join(_md_cell(h) for h in b.header) + " |")
            lines.append("|" + ("-" * 3 + "|") * len(b.header))
            for r in b.rows:
                lines.append("| " + " | ".join(_md_cell(c) for c in r) + " |")
            lines.append("")
        elif isinstance(b, Figure):
            if figure_files and b.name in figure_files:
                cap = _md_text(b.caption).replace("\n", " ")
                lines += [f"![{cap}](<{figure_files[b.name]}>)", "", f"*{cap}*", ""]
    return "\n".join(lines)


_CSS = """
body { font-family: -apple-system, 'Segoe UI', Helvetica, Arial, sans-serif; max-width: 60rem;
       margin: 2rem auto; padding: 0 1rem; color: #222; line-height: 1.45; }
h1 { font-size: 1.6rem; } h2 { font-size: 1.25rem; border-bottom: 1px solid #ccc; margin-top: 2rem; }
table { border-collapse: collapse; font-size: 0.85rem; margin: 0.5rem 0 1rem; }
th, td { border: 1px solid #ccc; padding: 0.2rem 0.45rem; text-align: left; vertical-align: top; }
th { background: #f0f0f0; }
figure { margin: 1rem 0; } figure img { max-width: 100%; height: auto; }
figcaption { font-size: 0.85rem; color: #555; }
pre { background: #f6f6f6; padding: 0.5rem; overflow-x: auto; white-space: pre-wrap; }
p.rec { font-size: 1.1rem; font-weight: bold; } p.warn { font-size: 1.1rem; font-weight: bold;
       color: #a00; }
@media print { body { margin: 0; max-width: none; } figure, table { page-break-inside: avoid; }
               h2 { page-break-after: avoid; } }
"""


def render_html(items: list[Block], images: dict[str, bytes], title: str) -> str:
    """One self-contained HTML page: PNG figures embedded as base64 data URIs; text escaped."""
    e = html.escape
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{e(title)}</title>",
        f"<style>{_CSS}</style></head><body>",
    ]
    for b in items:
        if isinstance(b, Heading):
            parts.append(f"<h{b.level}>{e(b.text)}</h{b.level}>")
        elif isinstance(b, Para):
            cls = f' class="{e(b.css)}"' if b.css else ""
            parts.append(f"<p{cls}>{e(b.text)}</p>")
        elif isinstance(b, Code):
            parts.append(f"<pre><code>{e(b.text)}</code></pre>")
        elif isinstance(b, Table):
            head = "".join(f"<th>{e(h)}</th>" for h in b.header)
            body = "".join(
                "<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>" for r in b.rows
            )
            parts.append(f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")
        elif isinstance(b, Figure):
            png = images.get(b.name)
            if png is None:
                continue
            data = base64.b64encode(png).decode("ascii")
            parts.append(
                f'<figure><img alt="{e(b.caption)}" src="data:image/png;base64,{data}">'
                f"<figcaption>{e(b.caption)}</figcaption></figure>"
            )
    parts.append("</body></html>")
    return "\n".join(parts)


def write_report(
    plan: Plan, out_dir: str | Path, wording: Wording = API_WORDING
) -> dict[str, Path]:
    """Write report.html, report.md, report.json, placement.csv and figures/*.png|svg into out_dir
    (`wording`: how the report names settings; the CLI passes its own)."""
    from occplan.output.figures import save_figures

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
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
    files["report.json"].write_text(plan_json(plan, wording), encoding="utf-8")
    files["placement.csv"] = out / "placement.csv"
    with files["placement.csv"].open("w", newline="", encoding="utf-8") as fh:
        fields = ["mount", "x", "y", "heading_deg", "fov_deg"]
        if not plan.room.is_2d:  # mounting heights (issue 13); a 2-D room's file is as it was
            fields += ["height", "tilt_deg"]
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(placement_rows(plan))
    for name, v in figs.items():
        files[f"figures/{name}.png"] = v["png"]
        files[f"figures/{name}.svg"] = v["svg"]
    return files
