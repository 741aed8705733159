"""Step 4 of docs/planner.md, beside the recommendation: one camera more and less, the crowd
sensitivity (the paper's Fig. 12 question), the RMSE_occ needed per N (Fig. 11), the Pareto front,
how well the predicted RMSE ranks the camera sets, and, when nothing meets the target, what would
be needed (structured `Advice`, worded by the output layer)."""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from occplan.engine.stats import largest_meeting
from occplan.model.room import Room
from occplan.planning import placement
from occplan.planning.candidates import PriorOption, camera_candidate
from occplan.planning.configuration import Configuration
from occplan.planning.placement import InformationModel
from occplan.planning.race import Race, Say, judge_neighbour
from occplan.planning.status import Status
from occplan.prior_spec import PriorMode, PriorSpec

__all__ = [
    "Advice",
    "Need",
    "Neighbours",
    "PredictionQuality",
    "RequiredPrior",
    "TradeOffs",
    "crowd_sensitivity",
    "edit_cameras",
    "neighbours",
    "pareto_front",
    "prediction_quality",
    "quality_of",
    "required_prior",
    "trade_offs",
    "what_is_needed",
]


# ---------------------------------------------------------------------------------------------
# One camera more and less, the crowd sensitivity
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Neighbours:
    """The configurations with one camera less and one more and the same prior mode (None: none)."""

    one_less: Configuration | None = None
    one_more: Configuration | None = None


def _edits(
    configs: Sequence[Configuration], chosen: Configuration, model: InformationModel, dn: int
) -> list[Configuration]:
    """The race's configurations with the chosen prior mode whose cameras are the chosen ones
    with one camera removed (dn = -1) or one camera added at a free mount (dn = +1)."""
    mine = set(chosen.mounts)
    taken = {model.mounts[i].site_id for i in model.index(chosen.mounts)}
    out = []
    for c in configs:
        if c.prior.spec != chosen.prior.spec or c.n_cameras != chosen.n_cameras + dn:
            continue
        theirs = set(c.mounts)
        if dn < 0 and theirs < mine:
            out.append(c)
        elif dn > 0 and theirs > mine:
            (extra,) = theirs - mine
            if model.mounts[int(model.index([extra])[0])].site_id not in taken:
                out.append(c)
    return out


def _rank(c: Configuration) -> tuple:
    m = c.worst_mean()
    return (not c.refined, not c.screen, m if math.isfinite(m) else math.inf, c.cost, c.mounts)


def edit_cameras(model: InformationModel, mounts: Sequence[str], dn: int) -> tuple[str, ...] | None:
    """The information model's edit of a camera set: without the camera whose loss hurts least
    (dn = -1; `placement.loss_ranking`), or with the best option at a free mount (dn = +1;
    `placement.best_addition`). None when there is no such edit."""
    if dn < 0:
        if len(mounts) < 2:
            return None
        least = placement.loss_ranking(model, mounts)[-1][0]
        return tuple(m for m in mounts if m != least)
    add = placement.best_addition(model, mounts)
    return None if add is None else (*mounts, add[0])


def _neighbour(
    race: Race,
    configs: Sequence[Configuration],
    chosen: Configuration,
    model: InformationModel,
    dn: int,
) -> Configuration | None:
    """One camera less or more as an edit of `chosen`: the best edit the race has simulated (its
    evidence beats the model's), else the information model's edit (`edit_cameras`), taken from
    the race's configurations when it is one of them, else a new configuration."""
    simulated = [c for c in _edits(configs, chosen, model, dn) if c.results()]
    if simulated:
        return min(simulated, key=_rank)
    ids = edit_cameras(model, chosen.mounts, dn)
    if ids is None:
        return None
    key = set(ids)
    same = [c for c in configs if c.prior.spec == chosen.prior.spec and set(c.mounts) == key]
    if same:
        return min(same, key=_rank)
    side = "less" if dn < 0 else "more"
    cand = camera_candidate(race.room, model, ids, (f"one camera {side}",))
    nb = Configuration(cand, chosen.prior)
    nb.advance(Status.NOT_SCREENED, f"an edit of the recommendation: one camera {side}")
    return nb


def neighbours(
    race: Race,
    configs: Sequence[Configuration],
    chosen: Configuration | None,
    model: InformationModel | None = None,
) -> Neighbours:
    """One camera less and one more with the chosen prior mode, refined at the same fidelity: each
    shares all but one camera with `chosen` (an edit of it, not another set). `model`: the plan's
    information model (`Placements.model`; default: built for the race's room and largest crowd)."""
    if chosen is None:
        return Neighbours()
    if model is None:
        model = placement.information_model(race.room, max(race.levels))
    found: dict[str, Configuration | None] = {}
    for side, dn in (("less", -1), ("more", 1)):
        nb = _neighbour(race, configs, chosen, model, dn)
        if nb is not None:
            race.refine([nb], race.effort.min_runs)
            judge_neighbour(race, nb, f"refined as one camera {side}")
        found[side] = nb
    return Neighbours(found["less"], found["more"])


def sensitivity_levels(levels: Sequence[int]) -> list[int]:
    """The crowd sizes of the sensitivity runs: the range's, or M/2, M, 3M/2 for a single M."""
    if len(levels) != 1:
        return list(levels)
    m = levels[0]
    return sorted({max(0, round(m / 2)), m, round(1.5 * m) if m else 10})


def crowd_sensitivity(
    race: Race,
    configs: Sequence[Configuration],
    chosen: Configuration | None,
    extremes: bool,
    say: Say,
) -> list[Configuration]:
    """The chosen configuration (with `extremes`, also its cameras with `none` and `perfect`
    priors) refined at every crowd size of `sensitivity_levels`: copies, the race's are kept."""
    if chosen is None:
        return []
    levels = sensitivity_levels(race.levels)
    say(f"crowd sensitivity at M = {', '.join(map(str, levels))}")
    group = [chosen]
    if extremes:
        for mode in (PriorMode.NONE, PriorMode.PERFECT):
            ex = next((c for c in configs if c.mounts == chosen.mounts and c.mode is mode), None)
            if ex is not None and ex is not chosen:
                group.append(ex)
    sens = [c.sensitivity_copy() for c in group]
    race.refine(sens, race.effort.min_runs, levels)
    return sens


# ---------------------------------------------------------------------------------------------
# The Pareto front, the RMSE_occ needed (Fig. 11), the predicted RMSE's quality
# ---------------------------------------------------------------------------------------------


def pareto_front(configs: Sequence[Configuration]) -> list[Configuration]:
    """Configurations no other beats on both cost and (worst-case mean) RMSE_tr, by cost."""
    pts = [c for c in configs if c.results()]
    pts.sort(key=lambda c: (c.cost, c.worst_mean()))
    front: list[Configuration] = []
    best = math.inf
    for c in pts:
        if c.worst_mean() < best - 1e-12:
            front.append(c)
            best = c.worst_mean()
    return front


@dataclass(frozen=True)
class RequiredPrior:
    """Fig. 11 for this room: the RMSE_occ needed with N cameras to reach the target.

    `rmse_occ_needed` is None when even perfect priors miss the target; it equals `rmse_max` when
    no priors are needed. `curve` holds (RMSE_occ, RMSE_tr) points of the camera set used."""

    n_cameras: int
    mounts: tuple[str, ...]
    rmse_occ_needed: float | None
    rmse_max: float
    curve: tuple[tuple[float, float], ...]
    no_priors_needed: bool


_ON_THE_AXIS = (PriorMode.NONE, PriorMode.SIGMA_V, PriorMode.PERFECT)


def _occ_curve(cs: Sequence[Configuration]) -> tuple[list[tuple[float, float]], float]:
    """(RMSE_occ, RMSE_tr) screening points of one camera set's modes, sorted, and RMSE_max:
    perfect at RMSE_occ = 0, each sensor level at its simulated RMSE_occ, none at RMSE_max."""
    pts = []
    rmse_max = math.nan
    for c in cs:
        s = next(iter(c.screen.values()))
        if c.mode is PriorMode.PERFECT:
            x = 0.0
        elif c.mode is PriorMode.NONE:
            x = s.rmse_max if math.isfinite(s.rmse_max) else s.mean_occ
            rmse_max = x
        else:
            x = s.mean_occ
        if math.isfinite(s.rmse_max):
            rmse_max = s.rmse_max
        if math.isfinite(x):
            pts.append((float(x), s.mean))
    pts.sort()
    return pts, rmse_max


def _required_for(
    n: int, mounts: tuple[str, ...], cs: Sequence[Configuration], target: float
) -> RequiredPrior | None:
    pts, rmse_max = _occ_curve(cs)
    if not pts or (pts[0][0] > 0.0 and pts[0][1] > target):
        return None  # without a perfect-priors point a miss says nothing about reachability
    needed = largest_meeting(pts, target)
    return RequiredPrior(
        n_cameras=n,
        mounts=mounts,
        rmse_occ_needed=needed,
        rmse_max=rmse_max,
        curve=tuple(pts),
        no_priors_needed=needed is not None
        and any(c.mode is PriorMode.NONE for c in cs)
        and pts[-1][1] <= target,
    )


def required_prior(
    configs: Sequence[Configuration], target: float, n_values: Sequence[int]
) -> list[RequiredPrior]:
    """For each N, the largest RMSE_occ at which the interpolated RMSE_tr(RMSE_occ) curve of the best
    camera set of that size still meets the target (from the screening runs: one fidelity for
    every point; perfect is RMSE_occ = 0, none is RMSE_max)."""
    out = []
    for n in n_values:
        best: RequiredPrior | None = None
        by_cams: dict[tuple[str, ...], list[Configuration]] = {}
        for c in configs:
            if c.n_cameras == n and c.mode in _ON_THE_AXIS and c.screen:
                by_cams.setdefault(c.mounts, []).append(c)
        for mounts, cs in by_cams.items():
            r = _required_for(n, mounts, cs, target)
            if r is not None and (best is None or _rank_needed(r) > _rank_needed(best)):
                best = r
        if best is not None:
            out.append(best)
    return out


def _rank_needed(r: RequiredPrior) -> float:
    return -1.0 if r.rmse_occ_needed is None else r.rmse_occ_needed


@dataclass(frozen=True)
class PredictionQuality:
    """How well the predicted RMSE ranks and scales the simulated RMSE_tr of the camera sets with
    one prior mode: Spearman's rank correlation, and the calibration scale `ratio`, the geometric
    mean of simulated / predicted, with `spread`, the geometric standard deviation of that ratio
    (a camera set's simulated RMSE_tr is typically within ratio / spread .. ratio x spread of
    ratio x its prediction), over `n` screened camera sets."""

    #: The (predicted, simulated) pairs; Spearman's rho is computed from them when first read
    #: (scipy.stats costs ~0.6 s to import, and a plan printed to the terminal never reads it).
    pairs: tuple[tuple[float, float], ...]
    ratio: float
    spread: float = math.nan
    n: int = 0
    #: The power law simulated ≈ c x predicted^exponent fitted in logs (NaN below three sets or
    #: with one predicted value) and the geometric spread of its residuals: a spread well below
    #: `spread` says the bound's pessimism changes with the camera set, not only by a factor.
    exponent: float = math.nan
    fit_spread: float = math.nan
    coefficient: float = math.nan  # c of the power law

    @functools.cached_property
    def spearman(self) -> float:
        """Spearman's rank correlation of predicted and simulated (NaN below two pairs or when
        either is constant)."""
        if len(self.pairs) < 2:
            return math.nan
        from scipy import stats  # heavy to import: only when the prediction check is read

        pred, sim = np.array(self.pairs, dtype=float).T
        with np.errstate(invalid="ignore"):
            rho = stats.spearmanr(pred, sim).statistic
        return float(rho) if math.isfinite(rho) else math.nan

    def calibrate(self, predicted: float | np.ndarray) -> float | np.ndarray:
        """A predicted error (a value or the error map) in the simulation's scale: x `ratio` (a
        uniform scale keeps the map's shape: where the weak spots are)."""
        return predicted * self.ratio

    def calibrated_rmse(self, predicted: float) -> float:
        """A camera set's expected RMSE_tr from its predicted RMSE: the power law when fitted
        (typically within x/÷ `fit_spread`), else x `ratio` (within x/÷ `spread`)."""
        if math.isfinite(self.exponent):
            return float(self.coefficient * predicted**self.exponent)
        return float(predicted * self.ratio)

    @property
    def band(self) -> tuple[float, float]:
        """The typical range of simulated / predicted: (ratio / spread, ratio x spread)."""
        return (self.ratio / self.spread, self.ratio * self.spread)


def quality_of(predicted: Sequence[float], simulated: Sequence[float]) -> PredictionQuality:
    """Spearman's rho, the geometric-mean ratio simulated / predicted and its geometric spread of
    paired predictions and simulations (at least two pairs; rho is NaN when either is constant)."""
    pred, sim = np.asarray(predicted, dtype=float), np.asarray(simulated, dtype=float)
    logs = np.log(sim / pred)
    exponent = fit_spread = coefficient = math.nan
    lp, ls = np.log(pred), np.log(sim)
    if len(logs) >= 3 and np.ptp(lp) > 0:
        b, a = np.polyfit(lp, ls, 1)
        exponent, coefficient = float(b), float(np.exp(a))
        fit_spread = float(np.exp(np.std(ls - (a + b * lp), ddof=2)))
    return PredictionQuality(
        pairs=tuple(zip(pred.tolist(), sim.tolist(), strict=True)),
        ratio=float(np.exp(np.mean(logs))),
        spread=float(np.exp(np.std(logs, ddof=1))) if len(logs) >= 2 else math.nan,
        n=len(logs),
        exponent=exponent,
        fit_spread=fit_spread,
        coefficient=coefficient,
    )


def prediction_quality(configs: Sequence[Configuration]) -> dict[PriorSpec, PredictionQuality]:
    """Per prior mode with at least three screened camera sets (screening runs, so every camera
    set is compared at one fidelity), in the order the modes are first met."""
    by_prior: dict[PriorSpec, list[tuple[float, float]]] = {}
    for c in configs:
        if c.screen:
            s = next(iter(c.screen.values()))
            by_prior.setdefault(c.prior.spec, []).append((c.cameras.predicted_rmse, s.mean))
    out: dict[PriorSpec, PredictionQuality] = {}
    for spec, pts in by_prior.items():
        if len(pts) >= 3:
            pred, sim = np.array(pts).T
            out[spec] = quality_of(pred, sim)
    return out


# ---------------------------------------------------------------------------------------------
# What would be needed when nothing meets the target
# ---------------------------------------------------------------------------------------------


class Need(StrEnum):
    """One way the target could be reached (each `Advice` is one of them)."""

    LOOSER_TARGET = "looser target"  # `target`: the best configuration's upper bound
    SMALLER_CROWD = "smaller crowd"  # `crowd`: the largest evaluated M meeting it (None: none did)
    MORE_CAMERAS = "more cameras"  # `max_cameras` was below the room's `mounts`
    MORE_MOUNTS = "more mounts"  # every mount was considered: the room's `mounts` are too few
    BETTER_PRIORS = "better priors"  # the costs table lists no perfect priors
    # RMSE_tr is met: `requirement` names what the best configuration misses (issue 14);
    # `undecided`: it was not shown to meet it within the fidelity's runs
    OTHER_REQUIREMENT = "other requirement"


@dataclass(frozen=True)
class Advice:
    """What would make the target reachable, with its numbers; the output layer words it."""

    need: Need
    target: float | None = None
    crowd: int | None = None
    max_cameras: int | None = None
    mounts: int | None = None
    requirement: str | None = None
    undecided: bool = False


def what_is_needed(
    room: Room,
    best: Configuration,
    sensitivity: Sequence[Configuration],
    race: Race,
    max_cameras: int,
    priors: Sequence[PriorOption],
) -> list[Advice]:
    """What would make the target reachable: a looser target, a smaller crowd (from the sensitivity
    runs below the design crowd), more cameras or mounts, better priors. When the best configuration
    meets RMSE_tr, what it misses instead (the race's note), not a looser target."""
    notes = [p.strip() for p in best.note.split(";")]
    if best.meets(race.target, race.confidence):
        missed = [p.removeprefix("misses ") for p in notes if p.startswith("misses ")]
        undecided = [p.partition("): ")[2] for p in notes if p.startswith("undecided")]
        missed = missed or [u for u in undecided if u]
        judge = getattr(race, "judge", None)
        if not missed and judge is not None and judge.extra:  # a best achievable the race
            missed = list(judge.failures(best.mounts, best.refined))  # did not judge itself
        out = [
            Advice(
                Need.OTHER_REQUIREMENT,
                requirement=", ".join(missed) or None,
                undecided=bool(undecided),
            )
        ]
        base = None
    else:
        out = [Advice(Need.LOOSER_TARGET, target=best.upper(race.confidence))]
        base = next((c for c in sensitivity if c.key == best.key), None)
    if base is not None:
        smallest = min(race.levels)
        ok = [
            m
            for m, s in sorted(base.refined.items())
            if m < smallest and s.bounds(race.confidence)[1] <= race.target
        ]
        out.append(Advice(Need.SMALLER_CROWD, crowd=max(ok) if ok else None))
    n_mounts = len(room.mounts)
    if max_cameras < n_mounts:
        out.append(Advice(Need.MORE_CAMERAS, max_cameras=max_cameras, mounts=n_mounts))
    else:
        out.append(Advice(Need.MORE_MOUNTS, mounts=n_mounts))
    if not any(p.spec.mode is PriorMode.PERFECT for p in priors):
        out.append(Advice(Need.BETTER_PRIORS))
    return out


# ---------------------------------------------------------------------------------------------
# All of them
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TradeOffs:
    """Everything the plan gives beside its recommendation (docs/planner.md, step 4)."""

    neighbours: Neighbours
    sensitivity: list[Configuration]
    required: list[RequiredPrior]
    pareto: list[Configuration]
    prediction: dict[PriorSpec, PredictionQuality]
    advice: list[Advice]  # empty when a configuration meets the target


def trade_offs(
    race: Race,
    configs: Sequence[Configuration],
    recommendation: Configuration | None,
    chosen: Configuration | None,
    priors: Sequence[PriorOption],
    n_values: Sequence[int],
    max_cameras: int,
    extremes: bool,
    say: Say,
    model: InformationModel | None = None,
) -> TradeOffs:
    """The trade-offs around `chosen` (the recommendation, else the best achievable); the advice
    only when there is no recommendation. `model`: the plan's information model (for the edits)."""
    nbs = neighbours(race, configs, chosen, model)
    sens = crowd_sensitivity(race, configs, chosen, extremes, say)
    advice: list[Advice] = []
    if recommendation is None and chosen is not None:
        advice = what_is_needed(race.room, chosen, sens, race, max_cameras, priors)
    return TradeOffs(
        neighbours=nbs,
        sensitivity=sens,
        required=required_prior(configs, race.target, n_values),
        pareto=pareto_front(configs),
        prediction=prediction_quality(configs),
        advice=advice,
    )
