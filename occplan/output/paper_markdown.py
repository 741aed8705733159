"""The Markdown section and the one-line headline of each of the paper's figures 9-13 and 15: our
numbers (from the engine's typed results) beside every number the paper states.

occplan's RMSE is 2-D; the paper's lengths fit a per-axis RMSE (docs/reproduction.md), so each
comparison table shows lengths in 2-D and divided by √2. Ratios do not depend on it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from occplan.engine.paper_analysis import (
    PAPER,
    SQRT2,
    Fig9Result,
    Fig10Result,
    Fig11Result,
    Fig12Result,
    Fig13Result,
    Fig15Result,
    FigureResult,
    prior_of,
)
from occplan.engine.sweep import ConfigSummary
from occplan.output.format import format_interval, format_number
from occplan.prior_spec import PriorMode, PriorSpec

__all__ = ["HEADLINES", "MARKDOWN", "cell", "figure_headline", "figure_markdown", "md_table"]

VS_HEADERS = ["quantity", "ours (2-D RMSE)", "ours ÷ √2 (per axis)", "paper"]


def cell(x: float | None, digits: int = 2) -> str:
    """A table cell: `digits` decimals, `-` for a missing or infinite value."""
    return format_number(x, digits, fixed=True, missing="-")


def md_table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("-" * 3 for _ in headers) + "|"]
    for r in rows:
        lines.append("| " + " | ".join(str(c) for c in r) + " |")
    return "\n".join(lines)


def _vs(label: str, ours: float, paper: Any, *, length: bool = True, digits: int = 2) -> list[str]:
    """A row of a comparison table: ours in 2-D, ÷ √2 for lengths, the paper's."""
    p = paper if isinstance(paper, str) else cell(paper, digits)
    return [label, cell(ours, digits), cell(ours / SQRT2, digits) if length else "(ratio)", p]


def _lead(r: FigureResult, command: str | None, **extra: Any) -> str:
    """`Command: ...` (when the caller names one) and the settings of the figure's runs."""
    parts = [f"room `{Path(r.sweep.room.source).name}`", f"fidelity `{r.fidelity.name}`"]
    parts += [f"{k} = {v}" for k, v in extra.items()]
    settings = "Settings: " + ", ".join(parts) + "."
    return (f"Command: `{command}`. " if command else "") + settings


def _effort(r: FigureResult) -> dict[str, int]:
    return {"runs": r.sweep.runs, "steps": r.sweep.steps, "particles": r.sweep.particles}


def _by_n(r: FigureResult) -> str:
    """RMSE_tr per N (rows) and prior (columns)."""
    ns = sorted({s.n_cameras for s in r.summaries})
    return md_table(
        ["N", *r.priors],
        [[n, *[cell(r.rmse_tr(n_cameras=n, prior=p)) for p in r.priors]] for n in ns],
    )


def _per_run_table(summaries: Sequence[ConfigSummary]) -> str:
    return md_table(
        ["configuration", "runs", "RMSE_tr", "95% CI", "RMSE_occ", "RMSE_max", "recoveries/run"],
        [
            [
                prior_of(s),
                s.runs,
                cell(s.rmse_tr),
                format_interval(*s.rmse_tr_ci95, 2, fixed=True, missing="-"),
                cell(0.0 if s.prior.mode is PriorMode.PERFECT else s.rmse_occ),
                cell(s.rmse_max),
                cell(s.recoveries, 1),
            ]
            for s in summaries
        ],
    )


def markdown_fig9(r: Fig9Result, command: str | None) -> list[str]:
    return [
        "### Fig. 9: RMSE_tr vs the number of cameras (M = 40, one static occluder)",
        "",
        _lead(r, command, **_effort(r), M=40),
        "",
        md_table(
            VS_HEADERS,
            [
                _vs("RMSE_occ at σ_v = 8", r.rmse_occ_sigma8, PAPER["rmse_occ_sigma8"]),
                _vs("RMSE_max (static occluder)", r.rmse_max, PAPER["rmse_max_static"]),
                _vs("no-tracking RMSE (dotted line)", r.no_tracking, "drawn, not stated"),
            ],
        ),
        "",
        _by_n(r),
    ]


def markdown_fig10(r: Fig10Result, command: str | None) -> list[str]:
    implied_none = PAPER["fig10_crossing"] * PAPER["fig10_ratio_none_crossing"]
    implied_perfect = implied_none / PAPER["fig10_ratio_none_perfect"]
    return [
        "### Fig. 10: RMSE_tr vs RMSE_occ (N = 4, M = 40, no static occluder)",
        "",
        _lead(r, command, cameras=",".join(r.cameras), **_effort(r), M=40),
        "",
        md_table(
            VS_HEADERS,
            [
                _vs("RMSE_max (no static occluder)", r.rmse_max, PAPER["rmse_max_open"]),
                _vs(
                    "RMSE_tr none / perfect",
                    r.ratio_none_perfect,
                    PAPER["fig10_ratio_none_perfect"],
                    length=False,
                ),
                _vs("RMSE_tr = RMSE_occ at", r.crossing, PAPER["fig10_crossing"]),
                _vs(
                    "RMSE_tr none / at the crossing",
                    r.ratio_none_crossing,
                    PAPER["fig10_ratio_none_crossing"],
                    length=False,
                ),
                _vs(
                    "RMSE_tr, perfect priors", r.rmse_tr_perfect, f"{implied_perfect:.2f} (implied)"
                ),
                _vs("RMSE_tr, no priors", r.rmse_tr_none, f"{implied_none:.2f} (implied)"),
            ],
        ),
        "",
        _per_run_table(r.curve),
    ]


def markdown_fig11(r: Fig11Result, command: str | None) -> list[str]:
    target = r.target
    claims = [
        f"{c.reading} reading: needed RMSE_occ non-decreasing in N (paper: yes): "
        f"{'yes' if c.non_decreasing else 'no'}; no prior needed from N = "
        f"{c.no_prior_from if c.no_prior_from is not None else '-'} on "
        "(paper: with enough cameras)."
        for c in r.readings
    ]
    levels = ", ".join(f"{s:g}" for s in r.fidelity.figures.fig11_sigma_levels)
    return [
        f"### Fig. 11: RMSE_occ needed for RMSE_tr = {target:g} vs N (M = 40, no static occluder)",
        "",
        _lead(r, command, sigma_v=levels, **_effort(r)),
        "",
        "The paper states no numbers for this figure; its claims are that the prior accuracy "
        "needed falls as cameras are added and that with enough cameras no prior is needed. "
        f"The target is read per axis ({target:g}√2 = {target * SQRT2:.2f} in occplan's 2-D RMSE) "
        "and as 2-D; RMSE_occ values are 2-D.",
        "",
        md_table(
            ["N", "reading", "RMSE_occ needed", "status", "RMSE_tr perfect", "RMSE_tr none"],
            [
                [
                    row.n_cameras,
                    row.reading,
                    cell(row.required_rmse_occ),
                    row.status,
                    cell(row.rmse_tr_perfect),
                    cell(row.rmse_tr_none),
                ]
                for row in r.rows
            ],
        ),
        "",
        *claims,
    ]


def markdown_fig12(r: Fig12Result, command: str | None) -> list[str]:
    where = (
        "inside the range, as the paper says" if r.largest_gain_inside else "at an end of the range"
    )
    return [
        "### Fig. 12: RMSE_tr vs the number of moving occluders (N = 4, no static occluder)",
        "",
        _lead(r, command, **_effort(r)),
        "",
        "The paper states no numbers here; its claim is that the gain from priors (none minus "
        "perfect) is small with few occluders, grows, then shrinks when too many are present.",
        "",
        md_table(
            ["M", "perfect", "none", "gain from priors"],
            [
                [g.occluders, cell(g.rmse_tr_perfect), cell(g.rmse_tr_none), cell(g.gain)]
                for g in r.gains
            ],
        ),
        "",
        f"Largest gain at M = {r.largest_gain_at} ({where}).",
    ]


def markdown_fig13(r: Fig13Result, command: str | None) -> list[str]:
    n0, nmax = r.n_min, r.n_max
    ns = sorted({s.n_cameras for s in r.summaries})
    table = [
        [s.prior, cell(s.growth), f"{2.0 ** (nmax - n0):g}", cell(s.linear_slope, 3)]
        for s in r.slopes
    ]
    return [
        "### Fig. 13: likelihood CPU time per step vs N (M = 40, one static occluder)",
        "",
        _lead(r, command, **_effort(r), timing=r.timing_field),
        "",
        f"The paper: the time with priors grows far slower than 2^N, close to linearly in N, like "
        f"the no-prior case. Ours, from N = {n0} to N = {nmax}:",
        "",
        md_table(
            ["prior", f"time ratio N={nmax} / N={n0}", "2^N ratio", "linear slope per camera"],
            table,
        ),
        "",
        md_table(
            ["N", *r.priors],
            [[n, *[cell(r.relative_time(n, p)) for p in r.priors]] for n in ns],
        ),
    ]


def markdown_fig15(r: Fig15Result, command: str | None) -> list[str]:
    room = r.sweep.room
    ns = sorted(r.gain)
    g0, g1 = r.gain[ns[0]], r.gain[ns[-1]]
    lead = _lead(
        r,
        command,
        **_effort(r),
        M=20,
        sigma_v=f"{r.sigma_v:g} in (chosen so that RMSE_occ ÷ √2 ≈ 14.2 in)",
    )
    return [
        "### Fig. 15: the lab experiment (section 6), RMSE_tr vs N (M = 20, one static occluder)",
        "",
        lead + f" The object walks a rounded rectangle of {len(r.path)} steps "
        f"({r.path_length:.0f} {room.units}); "
        "the people are virtual and do not avoid it, as in the paper.",
        "",
        md_table(
            VS_HEADERS,
            [
                _vs("RMSE_max (in)", r.rmse_max, PAPER["fig15_rmse_max"], digits=1),
                _vs(
                    "RMSE_occ of the middle curve (in)",
                    r.rmse_occ_mid,
                    PAPER["fig15_rmse_occ"],
                    digits=1,
                ),
                [
                    f"gain from priors (none - perfect) at N = {ns[0]} vs N = {ns[-1]}",
                    f"{cell(g0, 1)} vs {cell(g1, 1)}",
                    f"{cell(g0 / SQRT2, 1)} vs {cell(g1 / SQRT2, 1)}",
                    "larger at small N",
                ],
            ],
        ),
        "",
        _by_n(r),
    ]


MARKDOWN: dict[str, Callable[[Any, str | None], list[str]]] = {
    "fig9": markdown_fig9,
    "fig10": markdown_fig10,
    "fig11": markdown_fig11,
    "fig12": markdown_fig12,
    "fig13": markdown_fig13,
    "fig15": markdown_fig15,
}


def figure_markdown(result: FigureResult, command: str | None = None) -> str:
    """The figure's Markdown section; `command` (if given) is how the reader reruns it."""
    return "\n".join(MARKDOWN[result.name](result, command)).rstrip() + "\n"


HEADLINES: dict[str, Callable[[Any], str]] = {
    "fig9": lambda r: (
        f"per axis: RMSE_occ(σ_v=8) {r.rmse_occ_sigma8 / SQRT2:.2f} (paper 6.67), "
        f"RMSE_max {r.rmse_max / SQRT2:.1f} (paper 25.0)"
    ),
    "fig10": lambda r: (
        f"none/perfect {r.ratio_none_perfect:.2f} (paper 2.35), "
        f"crossing {cell(r.crossing / SQRT2)} per axis (paper 3.72)"
    ),
    "fig11": lambda r: (
        f"per-axis target: "
        f"{sum(row.status != 'unreachable' for row in r.reading_rows('per-axis'))} of "
        f"{len(r.reading_rows('per-axis'))} N reachable"
    ),
    "fig12": lambda r: f"largest gain from priors at M = {r.largest_gain_at}",
    "fig13": lambda r: (
        f"σ_v=8 time x{r.growth(PriorSpec.sensors(8.0)):.1f} from N={r.n_min} to {r.n_max} "
        f"(2^N: x{2.0 ** (r.n_max - r.n_min):g})"
    ),
    "fig15": lambda r: (
        f"per axis: RMSE_max {r.rmse_max / SQRT2:.1f} in (paper 61.8), "
        f"RMSE_occ {r.rmse_occ_mid / SQRT2:.1f} in (paper 14.2)"
    ),
}


def figure_headline(result: FigureResult) -> str:
    """One line of the figure's main numbers beside the paper's (printed by the CLI)."""
    return HEADLINES[result.name](result)
