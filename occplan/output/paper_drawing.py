"""The paper's figures 9-13 and 15 drawn like the paper's, from the engine's typed results.

Each `draw_figN(result)` returns a `matplotlib.figure.Figure` (no pyplot, no global state):
mean RMSE_tr over runs as lines with markers, their 95% Student-t intervals as light bands.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from occplan.engine.paper_analysis import (
    FIG11_READINGS,
    FIG15_STEPS,
    Fig9Result,
    Fig10Result,
    Fig11Result,
    Fig12Result,
    Fig13Result,
    Fig15Result,
    FigureResult,
    mean_rmse_occ,
    occ_of,
    series,
)
from occplan.engine.sweep import ConfigSummary
from occplan.prior_spec import PriorMode, PriorSpec

__all__ = ["DRAWINGS", "draw_figure"]

PRIOR_STYLE = {
    PriorMode.PERFECT: dict(marker="o", linestyle="-", label="RMSE$_{occ}$ = 0 (perfect priors)"),
    PriorMode.NONE: dict(
        marker="s", linestyle="-", label="RMSE$_{occ}$ = RMSE$_{max}$ (no priors)"
    ),
}


def _prior_label(prior: str, rmse_occ: float) -> dict[str, Any]:
    mode = PriorSpec.of(prior).mode
    if mode in PRIOR_STYLE:
        return PRIOR_STYLE[mode]
    return dict(marker="^", linestyle="-", label=f"RMSE$_{{occ}}$ = {rmse_occ:.2f} ({prior})")


def _axes(figsize: tuple[float, float] = (5.5, 4.2)) -> tuple[Figure, Axes]:
    fig = Figure(figsize=figsize)
    return fig, fig.subplots()


def _curve(ax: Axes, xs: Sequence[float], ss: Sequence[ConfigSummary], **style: Any) -> None:
    """Mean RMSE_tr over runs as a line with markers, and its 95% CI as a light band (clipped to
    the axes; a band with one run, or an unbounded one, is not drawn)."""
    xs = np.asarray(xs, dtype=float)
    y = np.array([s.rmse_tr for s in ss], dtype=float)
    (line,) = ax.plot(xs, y, **style)
    lo = np.array([s.rmse_tr_ci95[0] for s in ss], dtype=float)
    hi = np.array([s.rmse_tr_ci95[1] for s in ss], dtype=float)
    ok = np.isfinite(lo) & np.isfinite(hi)
    if ok.any():
        ax.fill_between(
            xs[ok], np.maximum(lo[ok], 0.0), hi[ok], color=line.get_color(), alpha=0.12, lw=0
        )


def _curves_vs(ax: Axes, result: FigureResult, by: str) -> None:
    """One `_curve` per prior of the sweep, against `by` (n_cameras or n_occluders)."""
    for prior in result.priors:
        ss = series(result.summaries, prior, by)
        occ = float(np.mean([s.rmse_occ for s in ss]))
        _curve(ax, [getattr(s, by) for s in ss], ss, **_prior_label(prior, occ))


def _ylim_to_means(ax: Axes, means: Sequence[float], extra: float = 0.0) -> None:
    top = max([float(np.nanmax(means)) if len(means) else 1.0, extra])
    ax.set_ylim(0, top * 1.2 if top > 0 else 1.0)


def _integer_x(ax: Axes) -> None:
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))


def _finish(ax: Axes, xlabel: str, ylabel: str, title: str) -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


def draw_fig9(r: Fig9Result) -> Figure:
    fig, ax = _axes()
    _curves_vs(ax, r, "n_cameras")
    ax.axhline(r.no_tracking, linestyle=":", color="k", label="no tracking (room centre)")
    _ylim_to_means(ax, [s.rmse_tr for s in r.summaries], r.no_tracking)
    _integer_x(ax)
    _finish(
        ax,
        "Number of cameras N",
        "Average RMSE$_{tr}$ (2-D)",
        "Fig. 9: M = 40, 1 static occluder",
    )
    return fig


def draw_fig10(r: Fig10Result) -> Figure:
    fig, ax = _axes()
    x = np.array([occ_of(s) for s in r.curve], float)
    y = np.array([s.rmse_tr for s in r.curve], float)
    _curve(ax, x, r.curve, marker="o", label="tracker, N = 4")
    lim = max(float(np.max(x)), float(np.max(y))) * 1.05
    ax.plot([0, lim], [0, lim], ":", color="k", label="RMSE$_{tr}$ = RMSE$_{occ}$")
    cross = r.crossing
    if np.isfinite(cross):
        ax.plot([cross], [cross], "x", color="r", markersize=9, label=f"crossing {cross:.2f}")
    ax.set_xlim(0, lim)
    ax.set_ylim(0, max(float(np.max(y)) * 1.3, 1.0))
    _finish(
        ax,
        "RMSE$_{occ}$ (2-D)",
        "Average RMSE$_{tr}$ (2-D)",
        "Fig. 10: N = 4, M = 40, no static occluder",
    )
    return fig


def draw_fig11(r: Fig11Result) -> Figure:
    fig, ax = _axes()
    target = r.target
    for (reading, scale), style in zip(FIG11_READINGS, ("o-", "o--"), strict=True):
        rr = [row for row in r.reading_rows(reading) if row.status != "unreachable"]
        ax.plot(
            [row.n_cameras for row in rr],
            [row.required_rmse_occ for row in rr],
            style,
            label=f"RMSE$_{{tr}}$ = {target:g} {reading} ({target * scale:.2f} 2-D)",
        )
    ax.axhline(r.rmse_max, linestyle=":", color="k", label="RMSE$_{max}$: no prior needed")
    ax.set_xlabel("Number of cameras N")
    ax.set_ylabel("RMSE$_{occ}$ needed (2-D)")
    _integer_x(ax)
    ax.set_title(f"Fig. 11: target RMSE$_{{tr}}$ = {target:g}, M = 40, no static occluder")
    ax.set_ylim(0, r.rmse_max * 1.1)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def draw_fig12(r: Fig12Result) -> Figure:
    fig, ax = _axes()
    for prior in r.priors:
        ss = series(r.summaries, prior, "n_occluders")
        _curve(ax, [s.n_occluders for s in ss], ss, **_prior_label(prior, 0.0))
    _ylim_to_means(ax, [s.rmse_tr for s in r.summaries])
    _finish(
        ax,
        "Number of moving occluders M",
        "Average RMSE$_{tr}$ (2-D)",
        "Fig. 12: N = 4, no static occluder",
    )
    return fig


def draw_fig13(r: Fig13Result) -> Figure:
    fig, ax = _axes()
    for prior in r.priors:
        rr = [row for row in r.rows if row.prior == prior]
        occ = mean_rmse_occ(r.summaries, prior)
        ax.plot(
            [row.n_cameras for row in rr],
            [row.relative_time for row in rr],
            **_prior_label(prior, occ),
        )
    n0 = r.n_min
    ns = sorted({s.n_cameras for s in r.summaries})
    ax.plot(ns, [2.0 ** (n - n0) for n in ns], "k--", label=f"2$^N$ / 2$^{{{n0}}}$")
    ax.set_yscale("log")
    _integer_x(ax)
    ax.set_xlabel("Number of cameras N")
    what = "tracker" if r.timing_field == "ms_per_step" else "likelihood"
    ax.set_ylabel(f"{what} CPU time per step / (N = {n0}, no priors)")
    ax.set_title("Fig. 13: M = 40, 1 static occluder")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return fig


def draw_fig15(r: Fig15Result) -> Figure:
    room, path = r.sweep.room, r.path
    fig = Figure(figsize=(10, 4.2))
    ax0, ax = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.3]})
    ox, oy = room.outline.exterior.xy
    ax0.plot(ox, oy, "k-")
    for o in room.static_occluders:
        px, py = o.polygon.exterior.xy
        ax0.fill(px, py, color="0.4")
    ax0.plot(
        np.r_[path[:, 0], path[0, 0]], np.r_[path[:, 1], path[0, 1]], "b-", label="object path"
    )
    for m in room.mounts:
        ax0.plot(*m.position, "r^")
    ax0.set_aspect("equal")
    ax0.set_title(f"lab: path of {FIG15_STEPS} steps")
    ax0.legend(fontsize=8, loc="upper right")
    _curves_vs(ax, r, "n_cameras")
    _ylim_to_means(ax, [s.rmse_tr for s in r.summaries])
    _integer_x(ax)
    _finish(
        ax,
        "Number of cameras N",
        f"Average RMSE$_{{tr}}$ ({room.units}, 2-D)",
        "Fig. 15: M = 20, 1 static occluder",
    )
    return fig


DRAWINGS: dict[str, Callable[[Any], Figure]] = {
    "fig9": draw_fig9,
    "fig10": draw_fig10,
    "fig11": draw_fig11,
    "fig12": draw_fig12,
    "fig13": draw_fig13,
    "fig15": draw_fig15,
}


def draw_figure(result: FigureResult) -> Figure:
    """The figure of `result` (its `name` picks the drawing), laid out tight."""
    fig = DRAWINGS[result.name](result)
    fig.tight_layout()
    return fig
