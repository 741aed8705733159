"""Robust priors (issue 16): each prior mode's occlusion model mixed with the no-prior model, with a
weight learned online from how well the priors explained the measurements (docs/tracker.md,
"Robust priors").

p(η | x) = w p_prior(η | x) + (1 - w) p_none,ρ(η | x). The no-prior model here is
`likelihood.NoInformation` made a distribution over η: a camera that sees x through the static
occluders and its FOV is blocked by the crowd with probability ρ (the crowd's blocking rate,
estimated online), so

    p_none,ρ(η | x) = NoInformation(η | x) · (1 - ρ)^|O| · Π_{j sees x, j ∉ O} (1 - p_j (1 - ρ)),

O the cameras that detect the object. As a function of x it is `NoInformation` times the factor of
the cameras that see x and miss it; ρ → 1 gives `NoInformation` up to a constant. It is a
distribution over η, so a ratio against it is a Bayes factor. But it is not the no-prior filter:
its misses pull the cloud into the static occluders' shadows (paper-sim N = 4, M = 60: the
mixture at w = 0 tracked at 6.19 against none's 5.39). So the mixture's no-prior side is
`log_pattern_matched` ("matched", the default): `NoInformation`'s function of x times one
constant per evaluation, the mean of p_none,ρ over the evaluated points, so w → 0 is the no-prior
filter itself and the weight still weighs the priors against a visibility-aware no-prior
prediction of η. After each step, with the cloud {ω_ℓ, κ_ℓ} that the first stage weighs,

    logit w_t = γ logit w_{t-1} + log Σ_ℓ ω_ℓ f(Z | η, κ_ℓ) p_prior(η | κ_ℓ)
                                - log Σ_ℓ ω_ℓ f(Z | η, κ_ℓ) p_none(η | κ_ℓ),

the Bayesian model weight with forgetting γ (w_t ∝ w_{t-1}^γ m_t), clamped to [floor, 1 - floor]
so that neither model is ever ruled out for good. The default since helper R2 (issue 16) is
sceptical and immediate: w_t = σ(b + λ_t), λ_t = γ λ_{t-1} + log m_prior - log m_none with
b = OFFSET (the priors' log odds in every step, w = 0.09 where the evidence is even) and γ = 0.5,
and the step's mixture is re-weighted with λ_t itself before the second stage (`instant`): a
step whose own Bayes factor is decisive uses the priors at once, an undecided one runs close to
the no-prior filter (and, by common random numbers, close to its track). ρ is the share of (camera that sees the object,
step) pairs with a miss not explained by p_detect, from the first-stage posterior's visibility
counts, forgotten at the same rate.
"""

from __future__ import annotations

import math

import numpy as np

from occplan.errors import ParameterError
from occplan.tracking import kernels
from occplan.tracking.likelihood import NoInformation, OcclusionModel

__all__ = [
    "PriorReliability",
    "RobustOccluders",
    "log_pattern_blocked",
    "log_pattern_matched",
]

OFFSET = -2.3  # the priors' log odds b in every step: w = 0.09 where the evidence is even
MISS_CLASSES = ("shared", "learned", "none")  # the all-miss steps' weight: w, its own, floor
RHO_RANGE = (0.02, 0.98)  # the crowd's blocking rate ρ is kept inside this range


def log_pattern_blocked(
    points: np.ndarray, visible: np.ndarray, seen: np.ndarray, cams: np.ndarray, rho: float
) -> np.ndarray:
    """(L,) log p_none,ρ(η | x): `NoInformation` with each visible camera blocked w.p. ρ."""
    out = NoInformation().log_pattern(points, visible, seen, cams)
    p = cams[:, kernels.PDET]
    out += int(np.count_nonzero(seen)) * math.log1p(-rho)
    miss = ~seen
    if miss.any():
        out += visible[:, miss].astype(np.float64) @ np.log1p(-p[miss] * (1.0 - rho))
    return out


def log_pattern_matched(
    points: np.ndarray, visible: np.ndarray, seen: np.ndarray, cams: np.ndarray, blocked: np.ndarray
) -> np.ndarray:
    """(L,) log p_none(η | x) = log NoInformation(η | x) + c: the same function of x as
    `NoInformation` (the no-prior filter's), scaled so that its mean over `points` equals that of
    `blocked` (p_none,ρ at the points): as likely a pattern as the visibility-aware no-prior model
    predicts, without moving the cloud within the consistent region."""
    out = NoInformation().log_pattern(points, visible, seen, cams)
    ok = np.isfinite(out) & np.isfinite(blocked)
    if ok.any():
        d = blocked[ok] - out[ok]
        top = float(np.max(d))
        out = out + top + math.log(float(np.mean(np.exp(d - top))))
    return out


class RobustOccluders(OcclusionModel):
    """p(η | x) = w p_prior(η | x) + (1 - w) p_none,ρ(η | x) for one step (module docstring).

    `log_pattern` keeps its last evaluation's components (`last`: points' visibility and the two
    components' log p) for `PriorReliability.update`."""

    def __init__(
        self,
        prior: OcclusionModel,
        weight: float,
        rho: float,
        matched: bool = True,
        miss_weight: float | None = None,
    ) -> None:
        if not 0.0 <= weight <= 1.0:
            raise ParameterError("weight", f"must lie in [0, 1], got {weight}")
        if miss_weight is not None and not 0.0 <= miss_weight <= 1.0:
            raise ParameterError("miss_weight", f"must lie in [0, 1], got {miss_weight}")
        if not 0.0 < rho < 1.0:
            raise ParameterError("rho", f"must lie in (0, 1), got {rho}")
        self.prior = prior
        self.weight = float(weight)
        self.rho = float(rho)
        self.matched = bool(matched)
        # the weight of the steps where every camera misses (None: `weight` there too)
        self.miss_weight = None if miss_weight is None else float(miss_weight)
        self.last: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None

    @classmethod
    def of_step(cls, means, covs, diameter, *, exact=False, zcut=None, **opts) -> RobustOccluders:
        """The Gaussian priors of one step mixed half and half with p_none at ρ = 1/2."""
        from occplan.tracking.likelihood import GaussianOccluders

        prior = GaussianOccluders.of_step(means, covs, diameter, exact=exact, zcut=zcut, **opts)
        return cls(prior, 0.5, 0.5)

    def log_pattern(self, points, visible, seen, cams) -> np.ndarray:
        lp_prior = self.prior.log_pattern(points, visible, seen, cams)
        lp_none = log_pattern_blocked(points, visible, seen, cams, self.rho)
        if self.matched:
            lp_none = log_pattern_matched(points, visible, seen, cams, lp_none)
        w = self.weight_for(seen)
        with np.errstate(divide="ignore"):
            out = np.logaddexp(
                math.log(w) + lp_prior if w > 0 else -np.inf, math.log1p(-w) + lp_none
            )
        self.last = (visible, seen, lp_prior, lp_none)
        return out

    def weight_for(self, seen: np.ndarray) -> float:
        """The prior's weight for a step with detections `seen` (N,) bool."""
        if self.miss_weight is not None and not np.any(seen):
            return self.miss_weight
        return self.weight


def _sigmoid(a: float) -> float:
    return 1.0 / (1.0 + math.exp(-a))


def _logsumexp(a: np.ndarray) -> float:
    top = np.max(a) if len(a) else -np.inf
    if not np.isfinite(top):
        return -math.inf
    return float(top + math.log(np.sum(np.exp(a - top))))


class PriorReliability:
    """The online weight w of a run's priors and the crowd's blocking rate ρ (module docstring).

    `forgetting` γ in (0, 1]: memory of about 1 / (1 - γ) steps; `floor`: w stays in
    [floor, 1 - floor]; `offset` b (OFFSET): the priors' log odds in every step, w = σ(b + λ);
    `instant`: the step's mixture is re-weighted with this step's Bayes factor before the second
    stage (the default); `miss_class`: "shared" (one λ), "learned" (the all-miss steps' own λ) or
    "none" (w = 0 in all-miss steps). Defaults: the model measured best (docs/tracker.md, "Robust
    priors"); instant=False, offset=0, γ = 0.8 are the matched model of commit 602b83a. Start
    λ = 0, ρ = 1/2 (one pseudo-observation each way)."""

    def __init__(
        self,
        forgetting: float = 0.5,
        floor: float = 1e-3,
        none_side: str = "matched",
        miss_class: str = "shared",
        instant: bool = True,
        offset: float = OFFSET,
    ) -> None:
        if none_side not in ("matched", "blocked"):
            raise ParameterError("none_side", f"must be 'matched' or 'blocked', got {none_side!r}")
        if miss_class not in MISS_CLASSES:
            raise ParameterError("miss_class", f"must be one of {MISS_CLASSES}, got {miss_class!r}")
        if not 0.0 < forgetting <= 1.0:
            raise ParameterError("robust_forgetting", f"must lie in (0, 1], got {forgetting}")
        if not 0.0 < floor < 0.5:
            raise ParameterError("robust_floor", f"must lie in (0, 0.5), got {floor}")
        self.forgetting = float(forgetting)
        self.max_logit = math.log((1.0 - floor) / floor)
        self.logit = 0.0
        self.miss_logit = 0.0  # the all-miss steps' own logit (miss_class "learned")
        self.misses = 1.0  # forgotten counts of unexplained misses and of chances to see
        self.chances = 2.0
        self.rho = 0.5
        self.none_side = none_side
        self.miss_class = miss_class
        self.instant = bool(instant)
        self.offset = float(offset)  # log prior odds for the priors in every step

    @property
    def weight(self) -> float:
        """w = σ(offset + λ), λ the forgotten sum of the Bayes factors' logs."""
        lim = self.max_logit
        return _sigmoid(min(max(self.offset + self.logit, -lim), lim))

    def model(self, prior: OcclusionModel) -> RobustOccluders:
        """This step's mixture of `prior` with p_none at the current weight and rates."""
        miss = {"shared": None, "learned": _sigmoid(self.offset + self.miss_logit), "none": 0.0}[
            self.miss_class
        ]
        return RobustOccluders(prior, self.weight, self.rho, self.none_side == "matched", miss)

    def update(
        self, logw: np.ndarray, log_lik: np.ndarray, occlusion: RobustOccluders, cams: np.ndarray
    ) -> None:
        """Learn from one step: `logw` (L,) the cloud's log-weights, `log_lik` (L,) the mixture's
        log f(Z, η | κ_ℓ) that `occlusion` last evaluated (at the κ_ℓ), `cams` the camera table."""
        if occlusion.last is None:
            return
        visible, seen, lp_prior, lp_none = occlusion.last
        w_used = occlusion.weight_for(seen)
        with np.errstate(divide="ignore", invalid="ignore"):
            lp_mix = np.logaddexp(
                math.log(w_used) + lp_prior if w_used > 0 else -np.inf,
                math.log1p(-w_used) + lp_none,
            )
            ok = np.isfinite(lp_mix)
            meas = np.where(ok, log_lik - np.where(ok, lp_mix, 0.0), -np.inf)
        m_prior = _logsumexp(logw + meas + lp_prior)
        m_none = _logsumexp(logw + meas + lp_none)
        if math.isinf(m_prior) and math.isinf(m_none):
            llr = 0.0
        elif math.isinf(m_prior):
            llr = -self.max_logit
        elif math.isinf(m_none):
            llr = self.max_logit
        else:
            llr = m_prior - m_none
        g = self.forgetting
        lim = self.max_logit
        all_miss = not np.any(seen)
        if all_miss and self.miss_class != "shared":
            if self.miss_class == "learned":
                self.miss_logit = min(max(g * self.miss_logit + llr, -lim), lim)
                if self.instant:
                    occlusion.miss_weight = _sigmoid(self.offset + self.miss_logit)
        else:
            self.logit = min(max(g * self.logit + llr, -lim), lim)
            if self.instant:
                occlusion.weight = self.weight
        # ρ from the first-stage posterior's visibility counts
        post = logw + log_lik
        top = np.max(post)
        if not np.isfinite(top):
            return
        pw = np.exp(post - top)
        pw /= pw.sum()
        vis = visible.astype(np.float64)
        self.chances = g * self.chances + float(pw @ vis.sum(axis=1))
        self.misses = g * self.misses + float(pw @ vis[:, ~seen].sum(axis=1))
        p = float(np.mean(cams[:, kernels.PDET]))
        share = self.misses / max(self.chances, 1e-12)
        rho = (share - (1.0 - p)) / max(p, 1e-12)
        self.rho = min(max(rho, RHO_RANGE[0]), RHO_RANGE[1])
