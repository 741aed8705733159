"""The paper's figures 9-13 and 15 (sections 5 and 6), reproduced through the experiment engine.

Each `figN` runs its sweeps (cached in the results store, so a repeat or another figure sharing runs
costs nothing), then writes `figN.csv`, `figN.png` (matplotlib, drawn like the paper's) and `figN.md`
(a Markdown section setting our numbers beside every number the paper states). `--quick` shrinks
runs, steps, particles and grids so that `reproduce all --quick` takes a few minutes on 2 cores.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from occplan.engine.store import ResultStore
from occplan.engine.sweep import (
    ConfigSummary,
    RichProgress,
    Sweep,
    SweepResult,
    prior_sigma_v,
    run_sweep,
)
from occplan.errors import InputError
from occplan.model.room import Room, load_room, select_mounts

FIGURES = ("fig9", "fig10", "fig11", "fig12", "fig13", "fig15")
ROOMS_DIR = Path(__file__).resolve().parent.parent.parent / "rooms"

#: Columns of each figure's CSV (tests check them).
COLUMNS: dict[str, tuple[str, ...]] = {
    "fig9": (
        "n_cameras",
        "prior",
        "rmse_tr",
        "ci95_lo",
        "ci95_hi",
        "rmse_occ",
        "rmse_max",
        "runs",
    ),
    "fig10": ("prior", "sigma_v", "rmse_occ", "rmse_tr", "ci95_lo", "ci95_hi", "runs"),
    "fig11": (
        "reading",
        "target_rmse_tr",
        "n_cameras",
        "required_rmse_occ",
        "status",
        "rmse_tr_perfect",
        "rmse_tr_none",
        "rmse_max",
    ),
    "fig12": ("occluders", "prior", "rmse_tr", "ci95_lo", "ci95_hi", "runs"),
    "fig13": (
        "n_cameras",
        "prior",
        "likelihood_ms_per_step",
        "relative_time",
        "two_pow_n_relative",
    ),
    "fig15": (
        "n_cameras",
        "prior",
        "rmse_tr",
        "ci95_lo",
        "ci95_hi",
        "rmse_occ",
        "rmse_max",
        "runs",
    ),
}

#: Numbers the paper states (sections 5 and 6); every one is shown beside ours.
PAPER = {
    "rmse_occ_sigma8": 6.67,
    "rmse_max_static": 25.0,
    "rmse_max_open": 21.3,
    "fig10_ratio_none_perfect": 2.35,
    "fig10_crossing": 3.72,
    "fig10_ratio_none_crossing": 1.94,
    "fig15_rmse_max": 61.8,
    "fig15_rmse_occ": 14.2,
    "fig11_target": 3.0,
}


@dataclass(frozen=True)
class Fidelity:
    """How much simulation a reproduction spends (the paper's protocol, or --quick)."""

    name: str
    runs: int
    steps: int
    particles: int
    n_cameras: tuple[int, ...]  # Figs. 9, 11, 13
    sigma_levels: tuple[float, ...]  # Figs. 10, 11
    fig11_sigma_levels: tuple[float, ...]
    crowd_sizes: tuple[int, ...]  # Fig. 12
    fig13_runs: int
    fig13_steps: int
    fig15_runs: int
    fig15_n_cameras: tuple[int, ...]
    fig15_particles: int


PAPER_FIDELITY = Fidelity(
    name="paper",
    runs=5,
    steps=4000,
    particles=1000,
    n_cameras=(2, 3, 4, 5, 6, 7, 8),
    sigma_levels=(0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0),
    fig11_sigma_levels=(2.0, 8.0, 32.0),  # 7 N x 5 priors x 5 runs; N = 4 shared with Fig. 10
    crowd_sizes=(0, 10, 20, 30, 40, 60, 80, 100),
    fig13_runs=5,
    fig13_steps=4000,
    fig15_runs=40,
    fig15_n_cameras=tuple(range(2, 17)),
    fig15_particles=1000,
)

QUICK_FIDELITY = Fidelity(
    name="quick",
    runs=2,
    steps=200,
    particles=250,
    n_cameras=(2, 4, 6, 8),
    sigma_levels=(1.0, 2.0, 4.0, 8.0, 16.0, 32.0),
    fig11_sigma_levels=(4.0, 16.0),
    crowd_sizes=(0, 20, 40, 80),
    fig13_runs=2,
    fig13_steps=200,
    fig15_runs=3,
    fig15_n_cameras=(2, 4, 8, 16),
    fig15_particles=250,
)


STANDARD_FIDELITY = Fidelity(
    name="standard",
    runs=3,
    steps=1000,
    particles=1000,
    n_cameras=(2, 3, 4, 5, 6, 7, 8),
    sigma_levels=(1.0, 2.0, 4.0, 8.0, 16.0, 32.0),
    fig11_sigma_levels=(2.0, 8.0, 32.0),
    crowd_sizes=(0, 10, 20, 40, 60, 80),
    fig13_runs=2,
    fig13_steps=1000,
    fig15_runs=10,
    fig15_n_cameras=(2, 3, 4, 6, 8, 12, 16),
    fig15_particles=1000,
)

FIDELITIES = {f.name: f for f in (QUICK_FIDELITY, STANDARD_FIDELITY, PAPER_FIDELITY)}


@dataclass(frozen=True)
class FigureOutput:
    name: str
    csv: Path
    png: Path
    markdown: Path
    headline: str
    rows: list[dict[str, Any]] = field(default_factory=list)


@dataclass
class Context:
    out: Path
    fidelity: Fidelity
    store: ResultStore | None = None
    executor: Any = None
    progress: bool = False
    console: Any = None
    rooms_dir: Path = ROOMS_DIR
    run_fn: Callable[..., Any] | None = None
    result_type: Any = None
    base_seed: int = 0

    def room(self, name: str) -> Room:
        return load_room(self.rooms_dir / name)

    def run(self, sweep: Sweep, label: str) -> SweepResult:
        bar = RichProgress(label, self.console) if self.progress else False
        return run_sweep(
            sweep.room,
            sweep,
            store=self.store,
            executor=self.executor,
            run_fn=self.run_fn,
            result_type=self.result_type,
            progress=bar,
        )

    @property
    def command(self) -> str:
        name = self.fidelity.name
        return "occplan reproduce {fig}" + {"quick": " --quick", "paper": ""}.get(
            name, f" --fidelity {name}"
        )


# ---------------------------------------------------------------------------------------------
# Small helpers: sets, curves, files
# ---------------------------------------------------------------------------------------------


def _sets(room: Room, ns: Sequence[int]) -> tuple[tuple[str, ...], ...]:
    return tuple(tuple(m.id for m in select_mounts(room, n)) for n in ns if n <= len(room.mounts))


def _sigma_priors(levels: Sequence[float]) -> tuple[str, ...]:
    return ("perfect", *(f"sigma-v={s:g}" for s in levels), "none")


def _by(summaries: list[ConfigSummary], **match: Any) -> list[ConfigSummary]:
    out = []
    for s in summaries:
        if all(getattr(s, k) == v for k, v in match.items()):
            out.append(s)
    return out


def _one(summaries: list[ConfigSummary], **match: Any) -> ConfigSummary:
    found = _by(summaries, **match)
    if len(found) != 1:
        raise LookupError(f"expected one configuration for {match}, found {len(found)}")
    return found[0]


def occ_of(s: ConfigSummary) -> float:
    """Where a configuration sits on Fig. 10's x axis: 0 for `perfect`, RMSE_max for `none`, else
    its RMSE_occ."""
    if s.prior == "perfect":
        return 0.0
    return s.rmse_max if s.prior == "none" else s.rmse_occ


def curve_points(summaries: list[ConfigSummary]) -> tuple[np.ndarray, np.ndarray]:
    """(RMSE_occ, RMSE_tr) of the prior levels of one camera set, sorted by RMSE_occ (`occ_of`)."""
    ss = sorted((s for s in summaries if prior_sigma_v(s.prior) is not None), key=occ_of)
    return np.array([occ_of(s) for s in ss], float), np.array([s.rmse_tr for s in ss], float)


def crossing_with_diagonal(x: np.ndarray, y: np.ndarray) -> float:
    """First RMSE_occ where the curve meets RMSE_tr = RMSE_occ (linear interpolation); NaN when the
    curve stays above the diagonal."""
    g = y - x
    for i in range(1, len(x)):
        if g[i - 1] > 0 >= g[i]:
            t = g[i - 1] / (g[i - 1] - g[i])
            return float(x[i - 1] + t * (x[i] - x[i - 1]))
    return math.nan


def required_rmse_occ(x: np.ndarray, y: np.ndarray, target: float) -> tuple[float, str]:
    """Largest RMSE_occ before the curve first exceeds `target` (linear interpolation) and a status:
    `reached`, `unreachable` (even perfect priors miss it) or `no-prior-needed` (no priors meet it)."""
    if len(x) == 0 or y[0] > target:
        return math.nan, "unreachable"
    for i in range(1, len(x)):
        if y[i] > target:
            t = (target - y[i - 1]) / (y[i] - y[i - 1])
            return float(x[i - 1] + t * (x[i] - x[i - 1])), "reached"
    return float(x[-1]), "no-prior-needed"


def _write_csv(path: Path, columns: Sequence[str], rows: list[dict[str, Any]]) -> None:
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(columns), extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: _csv_value(r.get(k)) for k in columns})


def _csv_value(v: Any) -> Any:
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.6g}"
    return v


def _f(x: float | None, digits: int = 2) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.{digits}f}"


def _md_table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    for r in rows:
        lines.append("| " + " | ".join(str(c) for c in r) + " |")
    return "\n".join(lines)


SQRT2 = math.sqrt(2.0)
VS_HEADERS = ["quantity", "ours (2-D RMSE)", "ours ÷ √2 (per axis)", "paper"]


def _vs(label: str, ours: float, paper: Any, *, length: bool = True, digits: int = 2) -> list[str]:
    """A row of a comparison table. occplan's RMSE is 2-D; the paper's lengths fit a per-axis RMSE
    (docs/reproduction.md), so lengths also appear divided by √2. Ratios do not depend on it."""
    p = paper if isinstance(paper, str) else _f(paper, digits)
    return [label, _f(ours, digits), _f(ours / SQRT2, digits) if length else "(ratio)", p]


def _settings_line(ctx: Context, room: Room, **extra: Any) -> str:
    f = ctx.fidelity
    parts = [f"room `{Path(room.source).name}`", f"fidelity `{f.name}`"]
    parts += [f"{k} = {v}" for k, v in extra.items()]
    return "Settings: " + ", ".join(parts) + "."


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _curve(ax: Any, xs: Sequence[float], ss: Sequence[ConfigSummary], **style: Any) -> None:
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


def _ylim_to_means(ax: Any, means: Sequence[float], extra: float = 0.0) -> None:
    top = max([float(np.nanmax(means)) if len(means) else 1.0, extra])
    ax.set_ylim(0, top * 1.2 if top > 0 else 1.0)


def _integer_x(ax: Any) -> None:
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))


PRIOR_STYLE = {
    "perfect": dict(marker="o", linestyle="-", label="RMSE$_{occ}$ = 0 (perfect priors)"),
    "none": dict(marker="s", linestyle="-", label="RMSE$_{occ}$ = RMSE$_{max}$ (no priors)"),
}


def _prior_label(prior: str, rmse_occ: float) -> dict[str, Any]:
    if prior in PRIOR_STYLE:
        return PRIOR_STYLE[prior]
    return dict(marker="^", linestyle="-", label=f"RMSE$_{{occ}}$ = {rmse_occ:.2f} ({prior})")


def _summary_row(s: ConfigSummary, **extra: Any) -> dict[str, Any]:
    return {
        "n_cameras": s.n_cameras,
        "prior": s.prior,
        "occluders": s.n_occluders,
        "rmse_tr": s.rmse_tr,
        "ci95_lo": s.rmse_tr_ci95[0],
        "ci95_hi": s.rmse_tr_ci95[1],
        "rmse_occ": 0.0 if s.prior == "perfect" else s.rmse_occ,
        "rmse_max": s.rmse_max,
        "runs": s.runs,
        **extra,
    }


def _finish(
    ctx: Context, name: str, rows: list[dict[str, Any]], fig: Any, md: str, headline: str
) -> FigureOutput:
    out = ctx.out
    out.mkdir(parents=True, exist_ok=True)
    csv_path, png, md_path = out / f"{name}.csv", out / f"{name}.png", out / f"{name}.md"
    _write_csv(csv_path, COLUMNS[name], rows)
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    _plt().close(fig)
    md_path.write_text(md.rstrip() + "\n")
    return FigureOutput(name, csv_path, png, md_path, headline, rows)


def _per_run_table(summaries: list[ConfigSummary], key: Callable[[ConfigSummary], str]) -> str:
    return _md_table(
        ["configuration", "runs", "RMSE_tr", "95% CI", "RMSE_occ", "RMSE_max", "recoveries/run"],
        [
            [
                key(s),
                s.runs,
                _f(s.rmse_tr),
                f"{_f(s.rmse_tr_ci95[0])} - {_f(s.rmse_tr_ci95[1])}",
                _f(0.0 if s.prior == "perfect" else s.rmse_occ),
                _f(s.rmse_max),
                _f(s.recoveries, 1),
            ]
            for s in summaries
        ],
    )


# ---------------------------------------------------------------------------------------------
# Fig. 9: RMSE_tr vs N, static occluder, M = 40
# ---------------------------------------------------------------------------------------------


def no_tracking_rmse(room: Room, n_occluders: int, steps: int, seeds: Sequence[int]) -> float:
    """RMSE of guessing the free floor's centroid for the object on these runs' true paths (the
    dotted line of Fig. 9)."""
    from occplan.model.world import simulate_motion

    sq = []
    for seed in seeds:
        obj = simulate_motion(room, n_occluders, steps, seed).object_positions
        sq.append(np.mean(np.sum((obj - room.free_centroid) ** 2, axis=1)))
    return float(np.sqrt(np.mean(sq)))


def _fig9_sweep(ctx: Context) -> Sweep:
    f = ctx.fidelity
    room = ctx.room("paper-sim.toml")
    return Sweep(
        room=room,
        camera_sets=_sets(room, f.n_cameras),
        priors=("perfect", "sigma-v=8", "none"),
        crowd_sizes=(40,),
        runs=f.runs,
        steps=f.steps,
        particles=f.particles,
        base_seed=ctx.base_seed,
    )


def fig9(ctx: Context) -> FigureOutput:
    sw = _fig9_sweep(ctx)
    room = sw.room
    res = ctx.run(sw, "fig9")
    summ = res.summaries()
    seeds = sorted({r.config.seed for r in res.records})
    no_track = no_tracking_rmse(room, 40, sw.steps, seeds)
    rows = [_summary_row(s) for s in summ]
    rows.append(
        {
            "n_cameras": "",
            "prior": "no-tracking",
            "rmse_tr": no_track,
            "ci95_lo": math.nan,
            "ci95_hi": math.nan,
            "rmse_occ": math.nan,
            "rmse_max": math.nan,
            "runs": len(seeds),
        }
    )
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    for prior in sw.priors:
        ss = sorted(_by(summ, prior=prior), key=lambda s: s.n_cameras)
        occ = float(np.mean([s.rmse_occ for s in ss]))
        _curve(ax, [s.n_cameras for s in ss], ss, **_prior_label(prior, occ))
    ax.axhline(no_track, linestyle=":", color="k", label="no tracking (room centre)")
    _ylim_to_means(ax, [s.rmse_tr for s in summ], no_track)
    _integer_x(ax)
    ax.set_xlabel("Number of cameras N")
    ax.set_ylabel("Average RMSE$_{tr}$ (2-D)")
    ax.set_title("Fig. 9: M = 40, 1 static occluder")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    occ8 = float(np.mean([s.rmse_occ for s in _by(summ, prior="sigma-v=8")]))
    rmax = float(np.mean([s.rmse_max for s in summ]))
    md = [
        "### Fig. 9: RMSE_tr vs the number of cameras (M = 40, one static occluder)",
        "",
        f"Command: `{ctx.command.format(fig='fig9')}`. "
        + _settings_line(ctx, room, runs=sw.runs, steps=sw.steps, particles=sw.particles, M=40),
        "",
        _md_table(
            VS_HEADERS,
            [
                _vs("RMSE_occ at σ_v = 8", occ8, PAPER["rmse_occ_sigma8"]),
                _vs("RMSE_max (static occluder)", rmax, PAPER["rmse_max_static"]),
                _vs("no-tracking RMSE (dotted line)", no_track, "drawn, not stated"),
            ],
        ),
        "",
        _md_table(
            ["N", *[p for p in sw.priors]],
            [
                [
                    n,
                    *[_f(_one(summ, n_cameras=n, prior=p).rmse_tr) for p in sw.priors],
                ]
                for n in sorted({s.n_cameras for s in summ})
            ],
        ),
    ]
    head = (
        f"per axis: RMSE_occ(σ_v=8) {occ8 / SQRT2:.2f} (paper 6.67), "
        f"RMSE_max {rmax / SQRT2:.1f} (paper 25.0)"
    )
    return _finish(ctx, "fig9", rows, fig, "\n".join(md), head)


# ---------------------------------------------------------------------------------------------
# Fig. 10: RMSE_tr vs RMSE_occ, N = 4, M = 40, no static occluder
# ---------------------------------------------------------------------------------------------


def _fig10_sweep(ctx: Context, ns: Sequence[int] = (4,), levels: Sequence[float] | None = None):
    f = ctx.fidelity
    room = ctx.room("paper-sim-open.toml")
    return Sweep(
        room=room,
        camera_sets=_sets(room, ns),
        priors=_sigma_priors(f.sigma_levels if levels is None else levels),
        crowd_sizes=(40,),
        runs=f.runs,
        steps=f.steps,
        particles=f.particles,
        base_seed=ctx.base_seed,
    )


def fig10(ctx: Context) -> FigureOutput:
    sw = _fig10_sweep(ctx)
    room = sw.room
    summ = ctx.run(sw, "fig10").summaries()
    x, y = curve_points(summ)
    perfect = _one(summ, prior="perfect")
    none = _one(summ, prior="none")
    cross = crossing_with_diagonal(x, y)
    ratio = none.rmse_tr / perfect.rmse_tr
    ratio_cross = none.rmse_tr / cross if math.isfinite(cross) else math.nan
    rows = []
    for s in summ:
        sv = prior_sigma_v(s.prior)
        xo = occ_of(s)
        rows.append(
            {
                "prior": s.prior,
                "sigma_v": sv,
                "rmse_occ": xo,
                "rmse_tr": s.rmse_tr,
                "ci95_lo": s.rmse_tr_ci95[0],
                "ci95_hi": s.rmse_tr_ci95[1],
                "runs": s.runs,
            }
        )
    rows.sort(key=lambda r: r["rmse_occ"])
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    ss = sorted((s for s in summ if prior_sigma_v(s.prior) is not None), key=occ_of)
    _curve(ax, x, ss, marker="o", label="tracker, N = 4")
    lim = max(float(np.max(x)), float(np.max(y))) * 1.05
    ax.plot([0, lim], [0, lim], ":", color="k", label="RMSE$_{tr}$ = RMSE$_{occ}$")
    if math.isfinite(cross):
        ax.plot([cross], [cross], "x", color="r", markersize=9, label=f"crossing {cross:.2f}")
    ax.set_xlim(0, lim)
    ax.set_ylim(0, max(float(np.max(y)) * 1.3, 1.0))
    ax.set_xlabel("RMSE$_{occ}$ (2-D)")
    ax.set_ylabel("Average RMSE$_{tr}$ (2-D)")
    ax.set_title("Fig. 10: N = 4, M = 40, no static occluder")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    implied_none = PAPER["fig10_crossing"] * PAPER["fig10_ratio_none_crossing"]
    implied_perfect = implied_none / PAPER["fig10_ratio_none_perfect"]
    md = [
        "### Fig. 10: RMSE_tr vs RMSE_occ (N = 4, M = 40, no static occluder)",
        "",
        f"Command: `{ctx.command.format(fig='fig10')}`. "
        + _settings_line(
            ctx,
            room,
            cameras=",".join(perfect.cameras),
            runs=sw.runs,
            steps=sw.steps,
            particles=sw.particles,
            M=40,
        ),
        "",
        _md_table(
            VS_HEADERS,
            [
                _vs("RMSE_max (no static occluder)", none.rmse_max, PAPER["rmse_max_open"]),
                _vs(
                    "RMSE_tr none / perfect",
                    ratio,
                    PAPER["fig10_ratio_none_perfect"],
                    length=False,
                ),
                _vs("RMSE_tr = RMSE_occ at", cross, PAPER["fig10_crossing"]),
                _vs(
                    "RMSE_tr none / at the crossing",
                    ratio_cross,
                    PAPER["fig10_ratio_none_crossing"],
                    length=False,
                ),
                _vs("RMSE_tr, perfect priors", perfect.rmse_tr, f"{implied_perfect:.2f} (implied)"),
                _vs("RMSE_tr, no priors", none.rmse_tr, f"{implied_none:.2f} (implied)"),
            ],
        ),
        "",
        _per_run_table(ss, lambda s: s.prior),
    ]
    head = (
        f"none/perfect {ratio:.2f} (paper 2.35), crossing {_f(cross / SQRT2)} per axis (paper 3.72)"
    )
    return _finish(ctx, "fig10", rows, fig, "\n".join(md), head)


# ---------------------------------------------------------------------------------------------
# Fig. 11: RMSE_occ needed for RMSE_tr = 3 vs N (M = 40, no static occluder)
# ---------------------------------------------------------------------------------------------


FIG11_READINGS = (("per-axis", SQRT2), ("2-D", 1.0))


def fig11(ctx: Context) -> FigureOutput:
    """Two readings of the paper's target RMSE_tr = 3: per axis (3√2 = 4.24 in occplan's 2-D RMSE,
    the reading the paper's RMSE_max supports) and 2-D."""
    f = ctx.fidelity
    target = PAPER["fig11_target"]
    sw = _fig10_sweep(ctx, f.n_cameras, f.fig11_sigma_levels)
    room = sw.room
    summ = ctx.run(sw, "fig11").summaries()
    rows = []
    for reading, scale in FIG11_READINGS:
        for n in sorted({s.n_cameras for s in summ}):
            ss = _by(summ, n_cameras=n)
            x, y = curve_points(ss)
            req, status = required_rmse_occ(x, y, target * scale)
            rows.append(
                {
                    "reading": reading,
                    "target_rmse_tr": target * scale,
                    "n_cameras": n,
                    "required_rmse_occ": req,
                    "status": status,
                    "rmse_tr_perfect": _one(ss, prior="perfect").rmse_tr,
                    "rmse_tr_none": _one(ss, prior="none").rmse_tr,
                    "rmse_max": _one(ss, prior="none").rmse_max,
                }
            )
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    rmax = float(np.mean([r["rmse_max"] for r in rows]))
    for (reading, scale), style in zip(FIG11_READINGS, ("o-", "o--"), strict=True):
        rr = [r for r in rows if r["reading"] == reading and r["status"] != "unreachable"]
        ax.plot(
            [r["n_cameras"] for r in rr],
            [r["required_rmse_occ"] for r in rr],
            style,
            label=f"RMSE$_{{tr}}$ = {target:g} {reading} ({target * scale:.2f} 2-D)",
        )
    ax.axhline(rmax, linestyle=":", color="k", label="RMSE$_{max}$: no prior needed")
    ax.set_xlabel("Number of cameras N")
    ax.set_ylabel("RMSE$_{occ}$ needed (2-D)")
    _integer_x(ax)
    ax.set_title(f"Fig. 11: target RMSE$_{{tr}}$ = {target:g}, M = 40, no static occluder")
    ax.set_ylim(0, rmax * 1.1)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    claims = []
    for reading, _ in FIG11_READINGS:
        rr = [r for r in rows if r["reading"] == reading]
        reached = [r["required_rmse_occ"] for r in rr if r["status"] != "unreachable"]
        increasing = all(b >= a - 1e-9 for a, b in zip(reached, reached[1:], strict=False))
        free = [r["n_cameras"] for r in rr if r["status"] == "no-prior-needed"]
        claims.append(
            f"{reading} reading: needed RMSE_occ non-decreasing in N (paper: yes): "
            f"{'yes' if increasing else 'no'}; no prior needed from N = "
            f"{min(free) if free else '-'} on (paper: with enough cameras)."
        )
    md = [
        f"### Fig. 11: RMSE_occ needed for RMSE_tr = {target:g} vs N (M = 40, no static occluder)",
        "",
        f"Command: `{ctx.command.format(fig='fig11')}`. "
        + _settings_line(
            ctx,
            room,
            sigma_v=", ".join(f"{s:g}" for s in f.fig11_sigma_levels),
            runs=sw.runs,
            steps=sw.steps,
            particles=sw.particles,
        ),
        "",
        "The paper states no numbers for this figure; its claims are that the prior accuracy "
        "needed falls as cameras are added and that with enough cameras no prior is needed. "
        f"The target is read per axis ({target:g}√2 = {target * SQRT2:.2f} in occplan's 2-D RMSE) "
        "and as 2-D; RMSE_occ values are 2-D.",
        "",
        _md_table(
            ["N", "reading", "RMSE_occ needed", "status", "RMSE_tr perfect", "RMSE_tr none"],
            [
                [
                    r["n_cameras"],
                    r["reading"],
                    _f(r["required_rmse_occ"]),
                    r["status"],
                    _f(r["rmse_tr_perfect"]),
                    _f(r["rmse_tr_none"]),
                ]
                for r in rows
            ],
        ),
        "",
        *claims,
    ]
    per_axis = [r for r in rows if r["reading"] == "per-axis"]
    head = (
        f"per-axis target: {sum(r['status'] != 'unreachable' for r in per_axis)} of "
        f"{len(per_axis)} N reachable"
    )
    return _finish(ctx, "fig11", rows, fig, "\n".join(md), head)


# ---------------------------------------------------------------------------------------------
# Fig. 12: RMSE_tr vs M, the two extremes (N = 4, no static occluder)
# ---------------------------------------------------------------------------------------------


def fig12(ctx: Context) -> FigureOutput:
    f = ctx.fidelity
    room = ctx.room("paper-sim-open.toml")
    sw = Sweep(
        room=room,
        camera_sets=_sets(room, (4,)),
        priors=("perfect", "none"),
        crowd_sizes=f.crowd_sizes,
        runs=f.runs,
        steps=f.steps,
        particles=f.particles,
        base_seed=ctx.base_seed,
    )
    summ = ctx.run(sw, "fig12").summaries()
    rows = [
        {**_summary_row(s)}
        for s in sorted(summ, key=lambda s: (s.n_occluders, s.prior != "perfect"))
    ]
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    for prior in sw.priors:
        ss = sorted(_by(summ, prior=prior), key=lambda s: s.n_occluders)
        _curve(ax, [s.n_occluders for s in ss], ss, **_prior_label(prior, 0.0))
    _ylim_to_means(ax, [s.rmse_tr for s in summ])
    ax.set_xlabel("Number of moving occluders M")
    ax.set_ylabel("Average RMSE$_{tr}$ (2-D)")
    ax.set_title("Fig. 12: N = 4, no static occluder")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ms = sorted({s.n_occluders for s in summ})
    gaps = [
        _one(summ, n_occluders=m, prior="none").rmse_tr
        - _one(summ, n_occluders=m, prior="perfect").rmse_tr
        for m in ms
    ]
    k = int(np.argmax(gaps))
    interior = 0 < k < len(ms) - 1
    md = [
        "### Fig. 12: RMSE_tr vs the number of moving occluders (N = 4, no static occluder)",
        "",
        f"Command: `{ctx.command.format(fig='fig12')}`. "
        + _settings_line(ctx, room, runs=sw.runs, steps=sw.steps, particles=sw.particles),
        "",
        "The paper states no numbers here; its claim is that the gain from priors (none minus "
        "perfect) is small with few occluders, grows, then shrinks when too many are present.",
        "",
        _md_table(
            ["M", "perfect", "none", "gain from priors"],
            [
                [
                    m,
                    _f(_one(summ, n_occluders=m, prior="perfect").rmse_tr),
                    _f(_one(summ, n_occluders=m, prior="none").rmse_tr),
                    _f(g),
                ]
                for m, g in zip(ms, gaps, strict=True)
            ],
        ),
        "",
        f"Largest gain at M = {ms[k]} ({'inside the range, as the paper says' if interior else 'at an end of the range'}).",
    ]
    head = f"largest gain from priors at M = {ms[k]}"
    return _finish(ctx, "fig12", rows, fig, "\n".join(md), head)


# ---------------------------------------------------------------------------------------------
# Fig. 13: likelihood CPU time per step relative to N = 2 without priors, vs N
# ---------------------------------------------------------------------------------------------

#: Result fields holding the likelihood's time per step, in order of preference.
LIKELIHOOD_TIME_FIELDS = ("likelihood_ms_per_step", "ms_likelihood_per_step", "ms_per_step")


def _step_ms(s: ConfigSummary, field: str) -> float:
    return s.ms_per_step if field == "ms_per_step" else float(s.extra.get(field, math.nan))


def _timing_field(summ: list[ConfigSummary]) -> str:
    """The first of LIKELIHOOD_TIME_FIELDS the results have (ms_per_step: the whole tracker step)."""
    for k in LIKELIHOOD_TIME_FIELDS:
        if k == "ms_per_step" or all(k in s.extra for s in summ):
            return k
    return "ms_per_step"


def fig13(ctx: Context) -> FigureOutput:
    f = ctx.fidelity
    sw = replace(_fig9_sweep(ctx), runs=f.fig13_runs, steps=f.fig13_steps)
    room = sw.room
    summ = ctx.run(sw, "fig13").summaries()
    field_used = _timing_field(summ)
    base = _step_ms(_one(summ, n_cameras=min(f.n_cameras), prior="none"), field_used)
    n0 = min(f.n_cameras)
    rows = []
    for s in sorted(summ, key=lambda s: (s.prior, s.n_cameras)):
        ms = _step_ms(s, field_used)
        rows.append(
            {
                "n_cameras": s.n_cameras,
                "prior": s.prior,
                "likelihood_ms_per_step": ms,
                "relative_time": ms / base,
                "two_pow_n_relative": 2.0 ** (s.n_cameras - n0),
            }
        )
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    for prior in sw.priors:
        rr = [r for r in rows if r["prior"] == prior]
        occ = float(np.mean([s.rmse_occ for s in _by(summ, prior=prior)]))
        ax.plot(
            [r["n_cameras"] for r in rr],
            [r["relative_time"] for r in rr],
            **{k: v for k, v in _prior_label(prior, occ).items()},
        )
    ns = sorted({s.n_cameras for s in summ})
    ax.plot(ns, [2.0 ** (n - n0) for n in ns], "k--", label=f"2$^N$ / 2$^{{{n0}}}$")
    ax.set_yscale("log")
    _integer_x(ax)
    ax.set_xlabel("Number of cameras N")
    what = "tracker" if field_used == "ms_per_step" else "likelihood"
    ax.set_ylabel(f"{what} CPU time per step / (N = {n0}, no priors)")
    ax.set_title("Fig. 13: M = 40, 1 static occluder")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)

    def slope(prior: str) -> tuple[float, float]:
        rr = [r for r in rows if r["prior"] == prior]
        xs = np.array([r["n_cameras"] for r in rr], float)
        ys = np.array([r["relative_time"] for r in rr], float)
        lin = float(np.polyfit(xs, ys, 1)[0])
        growth = float(ys[-1] / ys[0]) if ys[0] > 0 else math.nan
        return lin, growth

    nmax = max(ns)
    table = []
    for prior in sw.priors:
        lin, growth = slope(prior)
        table.append([prior, _f(growth), f"{2.0 ** (nmax - n0):g}", _f(lin, 3)])
    md = [
        "### Fig. 13: likelihood CPU time per step vs N (M = 40, one static occluder)",
        "",
        f"Command: `{ctx.command.format(fig='fig13')}`. "
        + _settings_line(
            ctx, room, runs=sw.runs, steps=sw.steps, particles=sw.particles, timing=field_used
        ),
        "",
        f"The paper: the time with priors grows far slower than 2^N, close to linearly in N, like "
        f"the no-prior case. Ours, from N = {n0} to N = {nmax}:",
        "",
        _md_table(
            ["prior", f"time ratio N={nmax} / N={n0}", "2^N ratio", "linear slope per camera"],
            table,
        ),
        "",
        _md_table(
            ["N", *sw.priors],
            [
                [
                    n,
                    *[
                        _f(
                            next(
                                r["relative_time"]
                                for r in rows
                                if r["n_cameras"] == n and r["prior"] == p
                            )
                        )
                        for p in sw.priors
                    ],
                ]
                for n in ns
            ],
        ),
    ]
    g8 = slope("sigma-v=8")[1] if "sigma-v=8" in sw.priors else math.nan
    head = f"σ_v=8 time x{g8:.1f} from N={n0} to {nmax} (2^N: x{2.0 ** (nmax - n0):g})"
    return _finish(ctx, "fig13", rows, fig, "\n".join(md), head)


# ---------------------------------------------------------------------------------------------
# Fig. 15: the lab (section 6): a predefined closed path of 200 steps, M = 20, 40 runs
# ---------------------------------------------------------------------------------------------

FIG15_STEPS = 200


def lab_path(room: Room, steps: int = FIG15_STEPS, inset_share: float = 0.16) -> np.ndarray:
    """A closed path like Fig. 14(b)'s: a rounded rectangle inset from the walls, around the static
    occluder, walked once at constant speed in `steps` steps (counter-clockwise)."""
    import shapely

    minx, miny, maxx, maxy = room.outline.bounds
    inset = inset_share * min(maxx - minx, maxy - miny)
    r = inset  # corner radius
    box = shapely.box(minx + 2 * inset, miny + 2 * inset, maxx - 2 * inset, maxy - 2 * inset)
    loop = box.buffer(r, quad_segs=16).exterior
    if room.static_occluders and loop.intersects(room.occluder_union):
        raise ValueError("lab_path: the loop crosses a static occluder")
    d = np.linspace(0.0, loop.length, steps, endpoint=False)
    pts = shapely.line_interpolate_point(loop, d)
    return np.column_stack([shapely.get_x(pts), shapely.get_y(pts)])


def calibrate_sigma_v(
    room: Room, target: float, n_occluders: int, steps: int, seeds: Sequence[int]
) -> float:
    """The σ_v (2 significant digits) whose Kalman-filter priors give RMSE_occ closest to `target`
    on these runs (log-linear interpolation over a grid)."""
    from occplan.model.world import simulate_world
    from occplan.priors.produce import make_priors
    from occplan.seeding import stream

    grid = np.array([2.0, 4.0, 8.0, 16.0, 32.0, 64.0])
    occ = np.zeros(len(grid))
    for seed in seeds:
        trace = simulate_world(room, room.mounts[:1], n_occluders, steps, seed)
        for i, s in enumerate(grid):
            occ[i] += make_priors(trace, f"sigma-v={s:g}", room, stream(seed, "priors")).rmse_occ
    occ /= len(seeds)
    order = np.argsort(occ)
    lg = float(np.interp(target, occ[order], np.log(grid[order])))
    return float(f"{math.exp(lg):.2g}")


def fig15(ctx: Context) -> FigureOutput:
    f = ctx.fidelity
    room = ctx.room("paper-lab.toml")
    path = lab_path(room)
    from occplan.seeding import run_seed

    seeds = [run_seed(ctx.base_seed, r) for r in range(min(f.fig15_runs, 5))]
    # the paper's 14.2 in read per axis, as its RMSE_max supports: 14.2 √2 in occplan's 2-D RMSE
    sigma = calibrate_sigma_v(room, PAPER["fig15_rmse_occ"] * SQRT2, 20, FIG15_STEPS, seeds)
    sw = Sweep(
        room=room,
        camera_sets=_sets(room, f.fig15_n_cameras),
        priors=("perfect", f"sigma-v={sigma:g}", "none"),
        crowd_sizes=(20,),
        runs=f.fig15_runs,
        steps=FIG15_STEPS,
        particles=f.fig15_particles,
        base_seed=ctx.base_seed,
        world_options=(("object_path", tuple(map(tuple, np.round(path, 6).tolist()))),),
    )
    summ = ctx.run(sw, "fig15").summaries()
    rows = [_summary_row(s) for s in sorted(summ, key=lambda s: (s.prior, s.n_cameras))]
    plt = _plt()
    fig, (ax0, ax) = plt.subplots(1, 2, figsize=(10, 4.2), gridspec_kw={"width_ratios": [1, 1.3]})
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
    for prior in sw.priors:
        ss = sorted(_by(summ, prior=prior), key=lambda s: s.n_cameras)
        occ = float(np.mean([s.rmse_occ for s in ss]))
        _curve(ax, [s.n_cameras for s in ss], ss, **_prior_label(prior, occ))
    _ylim_to_means(ax, [s.rmse_tr for s in summ])
    _integer_x(ax)
    ax.set_xlabel("Number of cameras N")
    ax.set_ylabel(f"Average RMSE$_{{tr}}$ ({room.units}, 2-D)")
    ax.set_title("Fig. 15: M = 20, 1 static occluder")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    occ_mid = float(np.mean([s.rmse_occ for s in _by(summ, prior=f"sigma-v={sigma:g}")]))
    rmax = float(np.mean([s.rmse_max for s in summ]))
    ns = sorted({s.n_cameras for s in summ})
    gap = {
        n: _one(summ, n_cameras=n, prior="none").rmse_tr
        - _one(summ, n_cameras=n, prior="perfect").rmse_tr
        for n in ns
    }
    md = [
        "### Fig. 15: the lab experiment (section 6), RMSE_tr vs N (M = 20, one static occluder)",
        "",
        f"Command: `{ctx.command.format(fig='fig15')}`. "
        + _settings_line(
            ctx,
            room,
            runs=sw.runs,
            steps=FIG15_STEPS,
            particles=sw.particles,
            M=20,
            sigma_v=f"{sigma:g} in (chosen so that RMSE_occ ÷ √2 ≈ 14.2 in)",
        )
        + f" The object walks a rounded rectangle of {len(path)} steps "
        f"({np.sum(np.linalg.norm(np.diff(np.r_[path, path[:1]], axis=0), axis=1)):.0f} {room.units}); "
        "the people are virtual and do not avoid it, as in the paper.",
        "",
        _md_table(
            VS_HEADERS,
            [
                _vs("RMSE_max (in)", rmax, PAPER["fig15_rmse_max"], digits=1),
                _vs(
                    "RMSE_occ of the middle curve (in)", occ_mid, PAPER["fig15_rmse_occ"], digits=1
                ),
                [
                    f"gain from priors (none - perfect) at N = {ns[0]} vs N = {ns[-1]}",
                    f"{_f(gap[ns[0]], 1)} vs {_f(gap[ns[-1]], 1)}",
                    f"{_f(gap[ns[0]] / SQRT2, 1)} vs {_f(gap[ns[-1]] / SQRT2, 1)}",
                    "larger at small N",
                ],
            ],
        ),
        "",
        _md_table(
            ["N", *sw.priors],
            [[n, *[_f(_one(summ, n_cameras=n, prior=p).rmse_tr) for p in sw.priors]] for n in ns],
        ),
    ]
    head = (
        f"per axis: RMSE_max {rmax / SQRT2:.1f} in (paper 61.8), "
        f"RMSE_occ {occ_mid / SQRT2:.1f} in (paper 14.2)"
    )
    return _finish(ctx, "fig15", rows, fig, "\n".join(md), head)


FIGURE_FUNCTIONS: dict[str, Callable[[Context], FigureOutput]] = {
    "fig9": fig9,
    "fig10": fig10,
    "fig11": fig11,
    "fig12": fig12,
    "fig13": fig13,
    "fig15": fig15,
}


def reproduce_figures(
    names: Sequence[str],
    out: str | Path,
    *,
    quick: bool = False,
    fidelity: str | Fidelity | None = None,
    store: ResultStore | None = None,
    executor: Any = None,
    workers: int | None = None,
    progress: bool = False,
    console: Any = None,
    rooms_dir: str | Path | None = None,
    base_seed: int = 0,
) -> list[FigureOutput]:
    """Reproduce the named figures into `out` (one executor for all of them).

    `fidelity` is "quick", "standard" or "paper" (the default; `quick=True` means "quick")."""
    from occplan.engine.executors import LocalExecutor

    if fidelity is None:
        fid = QUICK_FIDELITY if quick else PAPER_FIDELITY
    elif isinstance(fidelity, Fidelity):
        fid = fidelity
    elif fidelity in FIDELITIES:
        fid = FIDELITIES[fidelity]
    else:
        raise InputError(f"--fidelity: unknown {fidelity!r}; use {', '.join(FIDELITIES)}")

    own = executor is None
    ex = LocalExecutor(workers) if own else executor
    ctx = Context(
        out=Path(out),
        fidelity=fid,
        store=store,
        executor=ex,
        progress=progress,
        console=console,
        rooms_dir=Path(rooms_dir) if rooms_dir else ROOMS_DIR,
        base_seed=base_seed,
    )
    try:
        outputs = [FIGURE_FUNCTIONS[n](ctx) for n in names]
    finally:
        if own:
            ex.close()
    return outputs
