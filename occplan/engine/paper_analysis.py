"""The analysis of the paper's figures 9-13 and 15 (sections 5 and 6): from a figure's sweep
summaries to typed results (the rows of its CSV, the crossings and the RMSE_occ a target needs).

Pure functions of `ConfigSummary` lists; `occplan.engine.paper` runs the sweeps and calls them,
`occplan.output.paper_figures` draws and writes what they return.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from occplan.engine.fidelity import Fidelity
from occplan.engine.stats import largest_meeting
from occplan.engine.sweep import ConfigSummary, Sweep
from occplan.prior_spec import NO_PRIORS, PERFECT_PRIORS, PriorMode, PriorSpec

__all__ = [
    "FIG11_READINGS",
    "FIG15_STEPS",
    "PAPER",
    "SQRT2",
    "CurveRow",
    "Fig9Result",
    "Fig10Result",
    "Fig10Row",
    "Fig11Reading",
    "Fig11Result",
    "Fig11Row",
    "Fig12Gain",
    "Fig12Result",
    "Fig13Result",
    "Fig13Row",
    "Fig13Slope",
    "Fig15Result",
    "FigureResult",
    "analyse_fig9",
    "analyse_fig10",
    "analyse_fig11",
    "analyse_fig12",
    "analyse_fig13",
    "analyse_fig15",
    "crossing_with_diagonal",
    "curve_points",
    "mean_rmse_occ",
    "occ_of",
    "prior_of",
    "required_rmse_occ",
    "series",
]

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

#: occplan's RMSE is 2-D; the paper's lengths fit a per-axis RMSE (docs/reproduction.md).
SQRT2 = math.sqrt(2.0)

#: Fig. 11's two readings of the paper's target RMSE_tr = 3: per axis (x √2 in 2-D) and 2-D.
FIG11_READINGS = (("per-axis", SQRT2), ("2-D", 1.0))

#: Steps of the lab's predefined path (section 6).
FIG15_STEPS = 200


# ---------------------------------------------------------------------------------------------
# Curves over summaries
# ---------------------------------------------------------------------------------------------


def prior_of(s: ConfigSummary) -> str:
    """The canonical spelling of a configuration's prior (`sigma-v=8`)."""
    return str(s.prior)


def select(summaries: Sequence[ConfigSummary], **match: Any) -> list[ConfigSummary]:
    """The summaries whose attributes equal `match` (`prior`: a PriorSpec, or its spelling)."""
    if "prior" in match:
        match = {**match, "prior": PriorSpec.of(match["prior"])}
    out = []
    for s in summaries:
        if all(getattr(s, k) == v for k, v in match.items()):
            out.append(s)
    return out


def one(summaries: Sequence[ConfigSummary], **match: Any) -> ConfigSummary:
    """The one summary matching `match` (LookupError otherwise)."""
    found = select(summaries, **match)
    if len(found) != 1:
        raise LookupError(f"expected one configuration for {match}, found {len(found)}")
    return found[0]


def series(
    summaries: Sequence[ConfigSummary], prior: PriorSpec | str, by: str
) -> list[ConfigSummary]:
    """One prior's configurations sorted by `by` (`n_cameras` or `n_occluders`): a curve."""
    return sorted(select(summaries, prior=prior), key=lambda s: getattr(s, by))


def mean_rmse_occ(summaries: Sequence[ConfigSummary], prior: PriorSpec | str) -> float:
    """Mean RMSE_occ of one prior's configurations (its curve's legend)."""
    return float(np.mean([s.rmse_occ for s in select(summaries, prior=prior)]))


def occ_of(s: ConfigSummary) -> float:
    """Where a configuration sits on Fig. 10's x axis: 0 for `perfect`, RMSE_max for `none`, else
    its RMSE_occ."""
    if s.prior.mode is PriorMode.PERFECT:
        return 0.0
    return s.rmse_max if s.prior.mode is PriorMode.NONE else s.rmse_occ


def _sigma_v(s: ConfigSummary) -> float | None:
    return s.prior.equivalent_sigma_v


def on_occ_axis(summaries: Sequence[ConfigSummary]) -> list[ConfigSummary]:
    """The prior levels of Fig. 10's x axis (perfect, sigma-v=S, none), sorted by `occ_of`."""
    return sorted((s for s in summaries if _sigma_v(s) is not None), key=occ_of)


def curve_points(summaries: Sequence[ConfigSummary]) -> tuple[np.ndarray, np.ndarray]:
    """(RMSE_occ, RMSE_tr) of the prior levels of one camera set, sorted by RMSE_occ (`occ_of`)."""
    ss = on_occ_axis(summaries)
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
    """Largest RMSE_occ before the curve first exceeds `target` (`stats.largest_meeting`) and a
    status: `reached`, `unreachable` (even perfect priors miss it) or `no-prior-needed` (the whole
    curve, no priors included, meets it)."""
    req = largest_meeting(list(zip(x, y, strict=True)), target)
    if req is None:
        return math.nan, "unreachable"
    return float(req), "reached" if bool(np.any(y > target)) else "no-prior-needed"


# ---------------------------------------------------------------------------------------------
# Typed results
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FigureResult:
    """What every figure's analysis keeps: its sweep, the per-configuration summaries, the level."""

    name: ClassVar[str] = ""
    sweep: Sweep
    summaries: tuple[ConfigSummary, ...]
    fidelity: Fidelity

    @property
    def priors(self) -> tuple[str, ...]:
        return tuple(str(p) for p in self.sweep.priors)

    def rmse_tr(self, **match: Any) -> float:
        """Mean RMSE_tr of the one configuration matching `match` (n_cameras, prior, n_occluders)."""
        return one(self.summaries, **match).rmse_tr


@dataclass(frozen=True)
class CurveRow:
    """A configuration's point on an RMSE_tr curve (Figs. 9, 12, 15): mean and 95% CI over runs."""

    n_cameras: int | None
    prior: str
    occluders: int | None
    rmse_tr: float
    ci95_lo: float
    ci95_hi: float
    rmse_occ: float  # 0 for perfect priors
    rmse_max: float
    runs: int

    @classmethod
    def of(cls, s: ConfigSummary) -> CurveRow:
        return cls(
            s.n_cameras,
            prior_of(s),
            s.n_occluders,
            s.rmse_tr,
            s.rmse_tr_ci95[0],
            s.rmse_tr_ci95[1],
            0.0 if s.prior.mode is PriorMode.PERFECT else s.rmse_occ,
            s.rmse_max,
            s.runs,
        )


@dataclass(frozen=True)
class Fig9Result(FigureResult):
    """Fig. 9: RMSE_tr vs N, M = 40, one static occluder; the no-tracking line."""

    name: ClassVar[str] = "fig9"
    rows: tuple[CurveRow, ...]
    no_tracking: float  # RMSE of guessing the free floor's centroid (the dotted line)
    rmse_occ_sigma8: float
    rmse_max: float


def analyse_fig9(
    sweep: Sweep,
    summaries: Sequence[ConfigSummary],
    fidelity: Fidelity,
    no_tracking: float,
    tracking_runs: int,
) -> Fig9Result:
    rows = [CurveRow.of(s) for s in summaries]
    nan = math.nan
    rows.append(CurveRow(None, "no-tracking", None, no_tracking, nan, nan, nan, nan, tracking_runs))
    return Fig9Result(
        sweep=sweep,
        summaries=tuple(summaries),
        fidelity=fidelity,
        rows=tuple(rows),
        no_tracking=no_tracking,
        rmse_occ_sigma8=mean_rmse_occ(summaries, PriorSpec.sensors(8.0)),
        rmse_max=float(np.mean([s.rmse_max for s in summaries])),
    )


@dataclass(frozen=True)
class Fig10Row:
    prior: str
    sigma_v: float | None  # 0 for perfect, inf for none
    rmse_occ: float  # `occ_of`
    rmse_tr: float
    ci95_lo: float
    ci95_hi: float
    runs: int


@dataclass(frozen=True)
class Fig10Result(FigureResult):
    """Fig. 10: RMSE_tr vs RMSE_occ, N = 4, M = 40, no static occluder."""

    name: ClassVar[str] = "fig10"
    rows: tuple[Fig10Row, ...]  # sorted by RMSE_occ
    curve: tuple[ConfigSummary, ...]  # the prior levels, sorted by RMSE_occ
    cameras: tuple[str, ...]
    rmse_tr_perfect: float
    rmse_tr_none: float
    rmse_max: float
    crossing: float  # RMSE_tr = RMSE_occ (NaN when the curve stays above)
    ratio_none_perfect: float
    ratio_none_crossing: float


def analyse_fig10(
    sweep: Sweep, summaries: Sequence[ConfigSummary], fidelity: Fidelity
) -> Fig10Result:
    x, y = curve_points(summaries)
    perfect = one(summaries, prior=PERFECT_PRIORS)
    none = one(summaries, prior=NO_PRIORS)
    cross = crossing_with_diagonal(x, y)
    rows = [
        Fig10Row(
            prior_of(s),
            _sigma_v(s),
            occ_of(s),
            s.rmse_tr,
            s.rmse_tr_ci95[0],
            s.rmse_tr_ci95[1],
            s.runs,
        )
        for s in summaries
    ]
    rows.sort(key=lambda r: r.rmse_occ)
    return Fig10Result(
        sweep=sweep,
        summaries=tuple(summaries),
        fidelity=fidelity,
        rows=tuple(rows),
        curve=tuple(on_occ_axis(summaries)),
        cameras=tuple(perfect.cameras),
        rmse_tr_perfect=perfect.rmse_tr,
        rmse_tr_none=none.rmse_tr,
        rmse_max=none.rmse_max,
        crossing=cross,
        ratio_none_perfect=none.rmse_tr / perfect.rmse_tr,
        ratio_none_crossing=none.rmse_tr / cross if math.isfinite(cross) else math.nan,
    )


@dataclass(frozen=True)
class Fig11Row:
    reading: str
    target_rmse_tr: float  # 2-D
    n_cameras: int
    required_rmse_occ: float  # NaN when unreachable
    status: str  # reached, unreachable or no-prior-needed
    rmse_tr_perfect: float
    rmse_tr_none: float
    rmse_max: float


@dataclass(frozen=True)
class Fig11Reading:
    """One reading of the target: does the RMSE_occ needed grow with N, and from which N on is no
    prior needed (the paper's two claims)?"""

    reading: str
    non_decreasing: bool
    no_prior_from: int | None


@dataclass(frozen=True)
class Fig11Result(FigureResult):
    """Fig. 11: the RMSE_occ needed for RMSE_tr = 3 vs N (M = 40, no static occluder)."""

    name: ClassVar[str] = "fig11"
    target: float  # the paper's, before the reading's scale
    rows: tuple[Fig11Row, ...]
    readings: tuple[Fig11Reading, ...]
    rmse_max: float  # mean over rows: the "no prior needed" line

    def reading_rows(self, reading: str) -> list[Fig11Row]:
        return [r for r in self.rows if r.reading == reading]


def analyse_fig11(
    sweep: Sweep, summaries: Sequence[ConfigSummary], fidelity: Fidelity
) -> Fig11Result:
    target = PAPER["fig11_target"]
    rows = []
    for reading, scale in FIG11_READINGS:
        for n in sorted({s.n_cameras for s in summaries}):
            ss = select(summaries, n_cameras=n)
            x, y = curve_points(ss)
            req, status = required_rmse_occ(x, y, target * scale)
            none = one(ss, prior=NO_PRIORS)
            rows.append(
                Fig11Row(
                    reading,
                    target * scale,
                    n,
                    req,
                    status,
                    one(ss, prior=PERFECT_PRIORS).rmse_tr,
                    none.rmse_tr,
                    none.rmse_max,
                )
            )
    readings = []
    for reading, _ in FIG11_READINGS:
        rr = [r for r in rows if r.reading == reading]
        reached = [r.required_rmse_occ for r in rr if r.status != "unreachable"]
        increasing = all(b >= a - 1e-9 for a, b in zip(reached, reached[1:], strict=False))
        free = [r.n_cameras for r in rr if r.status == "no-prior-needed"]
        readings.append(Fig11Reading(reading, increasing, min(free) if free else None))
    return Fig11Result(
        sweep=sweep,
        summaries=tuple(summaries),
        fidelity=fidelity,
        target=target,
        rows=tuple(rows),
        readings=tuple(readings),
        rmse_max=float(np.mean([r.rmse_max for r in rows])),
    )


@dataclass(frozen=True)
class Fig12Gain:
    occluders: int
    rmse_tr_perfect: float
    rmse_tr_none: float
    gain: float  # none - perfect


@dataclass(frozen=True)
class Fig12Result(FigureResult):
    """Fig. 12: RMSE_tr vs M for the two extremes (N = 4, no static occluder)."""

    name: ClassVar[str] = "fig12"
    rows: tuple[CurveRow, ...]
    gains: tuple[Fig12Gain, ...]  # by M
    largest_gain_at: int  # M
    largest_gain_inside: bool  # not at an end of the range of M


def analyse_fig12(
    sweep: Sweep, summaries: Sequence[ConfigSummary], fidelity: Fidelity
) -> Fig12Result:
    rows = [
        CurveRow.of(s)
        for s in sorted(
            summaries, key=lambda s: (s.n_occluders, s.prior.mode is not PriorMode.PERFECT)
        )
    ]
    gains = []
    for m in sorted({s.n_occluders for s in summaries}):
        p = one(summaries, n_occluders=m, prior=PERFECT_PRIORS).rmse_tr
        n = one(summaries, n_occluders=m, prior=NO_PRIORS).rmse_tr
        gains.append(Fig12Gain(m, p, n, n - p))
    k = int(np.argmax([g.gain for g in gains]))
    return Fig12Result(
        sweep=sweep,
        summaries=tuple(summaries),
        fidelity=fidelity,
        rows=tuple(rows),
        gains=tuple(gains),
        largest_gain_at=gains[k].occluders,
        largest_gain_inside=0 < k < len(gains) - 1,
    )


#: Result fields holding the likelihood's time per step, in order of preference.
LIKELIHOOD_TIME_FIELDS = ("likelihood_ms_per_step", "ms_likelihood_per_step", "ms_per_step")


def _step_ms(s: ConfigSummary, field: str) -> float:
    return s.ms_per_step if field == "ms_per_step" else float(s.extra.get(field, math.nan))


def _timing_field(summaries: Sequence[ConfigSummary]) -> str:
    """The first of LIKELIHOOD_TIME_FIELDS the results have (ms_per_step: the whole tracker step)."""
    for k in LIKELIHOOD_TIME_FIELDS:
        if k == "ms_per_step" or all(k in s.extra for s in summaries):
            return k
    return "ms_per_step"


@dataclass(frozen=True)
class Fig13Row:
    n_cameras: int
    prior: str
    likelihood_ms_per_step: float
    relative_time: float  # / (smallest N, no priors)
    two_pow_n_relative: float  # 2^(N - smallest N)


@dataclass(frozen=True)
class Fig13Slope:
    """How one prior's relative time grows from the smallest N to the largest."""

    prior: str
    growth: float  # time ratio largest N / smallest N
    linear_slope: float  # least-squares slope per camera


@dataclass(frozen=True)
class Fig13Result(FigureResult):
    """Fig. 13: the likelihood's CPU time per step relative to the smallest N without priors."""

    name: ClassVar[str] = "fig13"
    rows: tuple[Fig13Row, ...]  # by prior, then N
    timing_field: str  # the result field timed (ms_per_step: the whole tracker step)
    n_min: int
    n_max: int
    slopes: tuple[Fig13Slope, ...]  # in the sweep's prior order

    def relative_time(self, n_cameras: int, prior: str) -> float:
        return next(
            r.relative_time for r in self.rows if r.n_cameras == n_cameras and r.prior == prior
        )

    def growth(self, prior: PriorSpec | str) -> float:
        label = str(PriorSpec.of(prior))
        return next((s.growth for s in self.slopes if s.prior == label), math.nan)


def analyse_fig13(
    sweep: Sweep, summaries: Sequence[ConfigSummary], fidelity: Fidelity
) -> Fig13Result:
    field_used = _timing_field(summaries)
    n0 = min(fidelity.figures.n_cameras)
    base = _step_ms(one(summaries, n_cameras=n0, prior=NO_PRIORS), field_used)
    rows = []
    for s in sorted(summaries, key=lambda s: (prior_of(s), s.n_cameras)):
        ms = _step_ms(s, field_used)
        rows.append(Fig13Row(s.n_cameras, prior_of(s), ms, ms / base, 2.0 ** (s.n_cameras - n0)))
    slopes = []
    for prior in (str(p) for p in sweep.priors):
        rr = [r for r in rows if r.prior == prior]
        xs = np.array([r.n_cameras for r in rr], float)
        ys = np.array([r.relative_time for r in rr], float)
        lin = float(np.polyfit(xs, ys, 1)[0])
        growth = float(ys[-1] / ys[0]) if ys[0] > 0 else math.nan
        slopes.append(Fig13Slope(prior, growth, lin))
    return Fig13Result(
        sweep=sweep,
        summaries=tuple(summaries),
        fidelity=fidelity,
        rows=tuple(rows),
        timing_field=field_used,
        n_min=n0,
        n_max=max(s.n_cameras for s in summaries),
        slopes=tuple(slopes),
    )


@dataclass(frozen=True)
class Fig15Result(FigureResult):
    """Fig. 15: the lab (section 6), RMSE_tr vs N on a predefined path, M = 20."""

    name: ClassVar[str] = "fig15"
    rows: tuple[CurveRow, ...]  # by prior, then N
    path: np.ndarray  # (FIG15_STEPS, 2) the object's closed path
    path_length: float
    sigma_v: float  # calibrated so that RMSE_occ ÷ √2 ≈ the paper's 14.2 in
    rmse_occ_mid: float  # RMSE_occ of the middle curve (that σ_v)
    rmse_max: float
    gain: dict[int, float]  # N -> RMSE_tr none - perfect


def analyse_fig15(
    sweep: Sweep,
    summaries: Sequence[ConfigSummary],
    fidelity: Fidelity,
    path: np.ndarray,
    sigma_v: float,
) -> Fig15Result:
    rows = [CurveRow.of(s) for s in sorted(summaries, key=lambda s: (prior_of(s), s.n_cameras))]
    ns = sorted({s.n_cameras for s in summaries})
    gain = {
        n: one(summaries, n_cameras=n, prior=NO_PRIORS).rmse_tr
        - one(summaries, n_cameras=n, prior=PERFECT_PRIORS).rmse_tr
        for n in ns
    }
    length = float(np.sum(np.linalg.norm(np.diff(np.r_[path, path[:1]], axis=0), axis=1)))
    return Fig15Result(
        sweep=sweep,
        summaries=tuple(summaries),
        fidelity=fidelity,
        rows=tuple(rows),
        path=path,
        path_length=length,
        sigma_v=sigma_v,
        rmse_occ_mid=mean_rmse_occ(summaries, PriorSpec.sensors(sigma_v)),
        rmse_max=float(np.mean([s.rmse_max for s in summaries])),
        gain=gain,
    )
