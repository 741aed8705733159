"""The planner report's figures: one function per figure, each returning a `matplotlib.figure.Figure`
(drawn without pyplot, so a caller's matplotlib state and backend are left alone).

- `plan_figure`: the floor plan, every candidate mount, the chosen cameras with their FOVs and the
  floor coloured by how many chosen cameras see it (static occluders and walls included).
- `rmse_vs_cameras`: RMSE_tr against N for each prior mode (best camera set per N), 95% CIs, target.
- `pareto_figure`: cost against worst-case RMSE_tr of every configuration, with the Pareto front.
- `required_prior_figure`: the RMSE_occ needed against N to reach the target (the paper's Fig. 11).
- `error_map_figure`: the predicted error map (information bound) of the chosen cameras.
- `sensitivity_figure`: RMSE_tr against the crowd size M (the paper's Fig. 12 question).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import shapely
from matplotlib.axes import Axes
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter, ScalarFormatter

from occplan.model.camera import Cameras
from occplan.output.density_figure import density_figure
from occplan.output.format import cost_header
from occplan.output.plan_drawing import plan_drawing
from occplan.planning import placement
from occplan.planning.plan import Configuration, Plan
from occplan.prior_spec import PriorMode, PriorSpec

PRIOR_STYLE = {
    PriorMode.NONE: ("tab:red", "o"),
    PriorMode.PERFECT: ("tab:green", "s"),
    PriorMode.VISUAL_HULL: ("tab:purple", "D"),
}


def _axes(figsize: tuple[float, float]) -> tuple[Figure, Axes]:
    fig = Figure(figsize=figsize)
    return fig, fig.subplots()


def _prior_style(spec: PriorSpec, i: int) -> tuple[str, str]:
    if spec.mode in PRIOR_STYLE:
        return PRIOR_STYLE[spec.mode]
    colours = ["tab:blue", "tab:orange", "tab:cyan", "tab:olive", "tab:brown", "tab:pink"]
    return colours[i % len(colours)], "^"


def _log_y(ax) -> None:
    """Log y axis with plain-number tick labels."""
    ax.set_yscale("log")
    fmt = ScalarFormatter()
    fmt.set_scientific(False)
    ax.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 3.0, 5.0)))
    ax.yaxis.set_major_formatter(fmt)
    ax.yaxis.set_minor_formatter(NullFormatter())


def _draw_geometry(ax, geom: shapely.Geometry, **kw) -> None:
    for poly in getattr(geom, "geoms", [geom]):
        if poly.is_empty or poly.geom_type != "Polygon":
            continue
        x, y = poly.exterior.xy
        ax.fill(x, y, **kw)
        for hole in poly.interiors:
            hx, hy = hole.xy
            ax.fill(hx, hy, color="white")


def _floor(ax, plan: Plan) -> None:
    room = plan.room
    x, y = room.outline.exterior.xy
    ax.plot(x, y, color="black", lw=1.5)
    for o in room.static_occluders:
        _draw_geometry(ax, o.polygon, color="0.25", zorder=3)
    ax.set_aspect("equal")
    ax.set_xlabel(f"x ({room.units})")
    ax.set_ylabel(f"y ({room.units})")


def plan_figure(plan: Plan) -> Figure:
    """The plan drawing of the chosen cameras (`occplan.output.plan_drawing`): coverage count to
    the largest count drawn, FOV clipped by walls, labels that do not collide, zones, north, scale."""
    room = plan.room
    chosen = plan.chosen
    ids = chosen.mounts if chosen else ()
    cams = Cameras.from_mounts([room.mount(m) for m in ids]) if ids else None
    title = "Recommended cameras" if plan.feasible else "Best achievable cameras (target not met)"
    fig, _ = plan_drawing(room, cams, title=f"{title}: {len(ids)}, {room.name}")
    return fig


def _best_per_n_and_prior(plan: Plan) -> dict[str, dict[int, Configuration]]:
    out: dict[str, dict[int, Configuration]] = {}
    for c in plan.configurations:
        if not c.results():
            continue
        d = out.setdefault(c.prior.spec, {})
        cur = d.get(c.n_cameras)
        key = (not c.refined, c.worst_mean())
        if cur is None or key < (not cur.refined, cur.worst_mean()):
            d[c.n_cameras] = c
    return out


def rmse_vs_cameras(plan: Plan) -> Figure:
    """RMSE_tr vs N per prior mode: the best camera set of each size; filled = refined runs."""
    fig, ax = _axes((6.4, 4.4))
    best = _best_per_n_and_prior(plan)
    for i, p in enumerate(plan.priors):
        pts = best.get(p.spec, {})
        if not pts:
            continue
        colour, marker = _prior_style(p.spec, i)
        ns = sorted(pts)
        means, lo, hi, filled = [], [], [], []
        for n in ns:
            _, s, _ = pts[n].worst(plan.confidence)
            a, b = s.ci95()
            means.append(s.mean)
            lo.append(s.mean - a if math.isfinite(a) else 0.0)
            hi.append(b - s.mean if math.isfinite(b) else 0.0)
            filled.append(bool(pts[n].refined))
        ax.plot(ns, means, color=colour, lw=1, alpha=0.8)
        ax.errorbar(ns, means, yerr=[lo, hi], fmt="none", ecolor=colour, capsize=3, lw=1)
        for n, m, f in zip(ns, means, filled, strict=True):
            ax.plot(n, m, marker=marker, color=colour, mfc=colour if f else "white", ms=6)
        ax.plot([], [], marker=marker, color=colour, label=p.spec)
    ax.axhline(plan.target_rmse, color="black", ls="dashed", lw=1, label="target")
    ns_all = sorted({n for d in best.values() for n in d})
    if ns_all:
        ax.set_xticks(ns_all)
    ax.set_xlabel("number of cameras N")
    ax.set_ylabel(f"RMSE_tr ({plan.room.units}), worst crowd size")
    ax.set_title("Tracking error vs number of cameras (filled: refined runs)")
    _log_y(ax)
    ax.legend(fontsize=8, ncols=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def pareto_figure(plan: Plan) -> Figure:
    """Cost vs worst-case RMSE_tr of every configuration; the Pareto front as a staircase."""
    fig, ax = _axes((6.4, 4.4))
    for i, p in enumerate(plan.priors):
        cs = [c for c in plan.configurations if c.prior.spec == p.spec and c.results()]
        if not cs:
            continue
        colour, marker = _prior_style(p.spec, i)
        ax.scatter(
            [c.cost for c in cs],
            [c.worst_mean() for c in cs],
            marker=marker,
            facecolors=[colour if c.refined else "white" for c in cs],
            edgecolors=colour,
            s=24,
            label=p.spec,
            zorder=3,
        )
    front = plan.pareto
    if front:
        xs = [c.cost for c in front]
        ys = [c.worst_mean() for c in front]
        ax.step(xs, ys, where="post", color="black", lw=1, label="Pareto front", zorder=2)
    ch = plan.chosen
    if ch is not None:
        ax.scatter(
            [ch.cost],
            [ch.worst_mean()],
            s=160,
            facecolors="none",
            edgecolors="tab:red",
            lw=2,
            label="recommended" if plan.feasible else "best achievable",
            zorder=4,
        )
    ax.axhline(plan.target_rmse, color="black", ls="dashed", lw=1, label="target")
    ax.set_xlabel(cost_header(plan.room.costs.currency))
    ax.set_ylabel(f"RMSE_tr ({plan.room.units})")
    _log_y(ax)
    ax.set_title("Cost vs tracking error (filled: refined runs)")
    ax.legend(fontsize=8, ncols=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def required_prior_figure(plan: Plan) -> Figure:
    """The RMSE_occ needed against N for the target (Fig. 11): above RMSE_max = no priors needed."""
    fig, ax = _axes((6.4, 4.2))
    req = plan.required
    ns = [r.n_cameras for r in req]
    rmax = max((r.rmse_max for r in req if math.isfinite(r.rmse_max)), default=math.nan)
    ok = [(r.n_cameras, r.rmse_occ_needed) for r in req if r.rmse_occ_needed is not None]
    if ok:
        ax.plot(*zip(*ok, strict=True), marker="o", color="tab:blue", label="RMSE_occ needed")
    for r in req:
        if r.rmse_occ_needed is None:
            ax.plot(r.n_cameras, 0, marker="x", color="tab:red", ms=9, ls="none")
        elif r.no_priors_needed:
            ax.plot(r.n_cameras, r.rmse_occ_needed, marker="^", color="tab:green", ms=9, ls="none")
    ax.plot(
        [],
        [],
        marker="x",
        color="tab:red",
        ls="none",
        label="not reachable even with perfect priors",
    )
    ax.plot([], [], marker="^", color="tab:green", ls="none", label="no priors needed")
    if math.isfinite(rmax):
        ax.axhline(rmax, color="0.4", ls=":", lw=1, label=f"RMSE_max = {rmax:.3g}")
    ax.set_xlabel("number of cameras N")
    ax.set_ylabel(f"RMSE_occ needed ({plan.room.units})")
    ax.set_title(f"Occluder-prior accuracy needed for RMSE_tr = {plan.target_rmse:g}")
    if ns:
        ax.set_xticks(ns)
    ax.set_ylim(bottom=-0.5)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def error_map_figure(plan: Plan, n_grid: int = 2500) -> Figure:
    """The predicted error map sqrt(trace(J^-1)) of the chosen cameras at the design crowd size."""
    fig, ax = _axes((6.4, 5.4))
    _floor(ax, plan)
    ch = plan.chosen
    if ch is not None:
        mounts = [plan.room.mount(m) for m in ch.mounts]
        model = placement.information_model(
            plan.room, plan.design_occluders, n_grid=n_grid, mounts=mounts
        )
        err = model.error_map(range(len(mounts)))
        spacing = math.sqrt(plan.room.free_floor.area / max(len(model.points), 1))
        sc = ax.scatter(
            model.points[:, 0],
            model.points[:, 1],
            c=err,
            cmap="viridis",
            marker="s",
            s=(72 * spacing / _data_per_inch(ax, fig)) ** 2,
            norm=LogNorm(vmin=max(err.min(), 1e-3), vmax=err.max()),
            zorder=1,
            rasterized=True,
        )
        cb = fig.colorbar(sc, ax=ax, shrink=0.8)
        cb.set_label(f"predicted error ({plan.room.units})")
        _plain_log_ticks(cb.ax.yaxis, err.max() / max(err.min(), 1e-3))
        for m in mounts:
            ax.plot(*m.position, marker="o", color="tab:red", ms=7, zorder=5)
        ax.set_title(
            f"Predicted error map (information bound)\nM = {plan.design_occluders} people: "
            f"RMS {model.predicted_rmse(range(len(mounts))):.3g} {plan.room.units}"
        )
    fig.tight_layout()
    return fig


def _plain_log_ticks(axis, span: float) -> None:
    """A log colour scale's ticks as plain numbers (3, not 3 x 10^0): within one decade every
    tick is labelled, over a wider range the 1-2-5 ticks only."""
    plain = FuncFormatter(lambda v, _: f"{v:.3g}")
    axis.set_major_formatter(plain)
    if span < 10:
        axis.set_minor_formatter(plain)
    else:
        lead = FuncFormatter(lambda v, _: f"{v:.3g}" if f"{v:.1e}"[0] in "125" else "")
        axis.set_minor_formatter(lead)


def _data_per_inch(ax, fig) -> float:
    """Data units per inch of the axes (for square markers that tile the grid)."""
    fig.draw_without_rendering()
    bbox = ax.get_window_extent().transformed(fig.dpi_scale_trans.inverted())
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    return max((x1 - x0) / bbox.width, (y1 - y0) / bbox.height)


def sensitivity_figure(plan: Plan) -> Figure:
    """RMSE_tr vs crowd size for the chosen configuration (and the none / perfect extremes)."""
    fig, ax = _axes((6.4, 4.2))
    for i, c in enumerate(plan.sensitivity):
        items = sorted(c.refined.items())
        if not items:
            continue
        ms = [m for m, _ in items]
        means = [s.mean for _, s in items]
        cis = [s.ci95() for _, s in items]
        lo = [mu - a if math.isfinite(a) else 0 for mu, (a, _) in zip(means, cis, strict=True)]
        hi = [b - mu if math.isfinite(b) else 0 for mu, (_, b) in zip(means, cis, strict=True)]
        colour, marker = _prior_style(c.prior.spec, i)
        main = i == 0
        ax.errorbar(
            ms,
            means,
            yerr=[lo, hi],
            marker=marker,
            color=colour,
            capsize=3,
            lw=2 if main else 1,
            label=f"{c.prior.spec}" + (" (chosen)" if main else ""),
        )
    lv = plan.crowd_levels
    if len(lv) > 1:
        ax.axvspan(min(lv), max(lv), color="0.9", zorder=0, label="design crowd range")
    else:
        ax.axvline(lv[0], color="0.6", ls=":", lw=1, label="design crowd")
    ax.axhline(plan.target_rmse, color="black", ls="dashed", lw=1, label="target")
    ax.set_xlabel("people in the room M")
    ax.set_ylabel(f"RMSE_tr ({plan.room.units})")
    ch = plan.chosen
    ax.set_title(f"Sensitivity to the crowd: {len(ch.mounts) if ch else 0} cameras")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def pixel_density_figure(plan: Plan) -> Figure:
    """The chosen cameras' pixel-density map in DORI bands (`output.density_figure`); a figure
    saying so when this build has no coverage map yet (`occplan.model.coverage`)."""
    room = plan.room
    ch = plan.chosen
    fig = None
    if ch is not None and ch.mounts:
        fig = density_figure(room, Cameras.from_mounts([room.mount(m) for m in ch.mounts]))
    if fig is None:
        fig = Figure(figsize=(6.4, 1.2))
        fig.text(
            0.02,
            0.5,
            "Pixel-density map not available (no chosen cameras or no coverage map in this build).",
            fontsize=9,
            va="center",
        )
    return fig


FIGURES: dict[str, Callable[[Plan], Figure]] = {
    "plan": plan_figure,
    "pixel_density": pixel_density_figure,
    "rmse_vs_cameras": rmse_vs_cameras,
    "pareto": pareto_figure,
    "required_rmse_occ": required_prior_figure,
    "error_map": error_map_figure,
    "crowd_sensitivity": sensitivity_figure,
}


def save_figures(plan: Plan, out_dir: str | Path, dpi: int = 150) -> dict[str, dict[str, Path]]:
    """Write every figure as PNG and SVG into `out_dir`; returns name -> {"png": path, "svg": path}."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: dict[str, dict[str, Path]] = {}
    for name, make in FIGURES.items():
        fig = make(plan)
        png, svg = out / f"{name}.png", out / f"{name}.svg"
        fig.savefig(png, dpi=dpi)
        fig.savefig(svg)
        paths[name] = {"png": png, "svg": svg}
    return paths
