"""Resampling schemes for the particle filter (the "Resample" procedure of the paper's Fig. 4).

Every scheme has the same signature: normalised weights (L,) and a `numpy.random.Generator` in,
L ancestor indices out (or `n` of them when given, e.g. L particles drawn from n > L candidates).
The cumulative sum of the weights is forced to end at exactly 1, so round-off can never produce an
index past the last particle, and a particle of weight 0 is never chosen. `normalised` turns
log-weights into the weights they take.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from occplan.errors import ParameterError

__all__ = [
    "RESAMPLERS",
    "Resampler",
    "get_resampler",
    "multinomial",
    "normalised",
    "residual",
    "stratified",
    "systematic",
]

Resampler = Callable[..., np.ndarray]


def normalised(logw: np.ndarray) -> np.ndarray:
    """Weights (L,) summing to 1 from log-weights with a finite maximum (shifted by it first)."""
    w = np.exp(logw - np.max(logw))
    return w / w.sum()


def _cumulative(weights: np.ndarray) -> np.ndarray:
    w = np.asarray(weights, dtype=float)
    if w.ndim != 1 or len(w) == 0:
        raise ParameterError("weights", "must be a non-empty 1-D array")
    c = np.cumsum(w)
    total = c[-1]
    if not np.isfinite(total) or total <= 0 or w.min() < 0:
        raise ParameterError("weights", "must be finite, non-negative and not all zero")
    c /= total
    c[-1] = 1.0  # exactly: u < 1 always finds an index
    return c


def _pick(c: np.ndarray, u: np.ndarray) -> np.ndarray:
    # side="right": u equal to c[k] goes past k, so zero-weight particles (c[k] == c[k-1]) are skipped.
    return np.searchsorted(c, u, side="right").astype(np.intp)


def systematic(weights: np.ndarray, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """One uniform offset, n evenly spaced points: each particle gets floor(nw) or ceil(nw) copies."""
    c = _cumulative(weights)
    n = len(c) if n is None else int(n)
    u = (rng.random() + np.arange(n)) / n
    return _pick(c, u)


def stratified(weights: np.ndarray, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """One independent uniform in each of the n strata [k/n, (k+1)/n)."""
    c = _cumulative(weights)
    n = len(c) if n is None else int(n)
    u = (rng.random(n) + np.arange(n)) / n
    return _pick(c, u)


def multinomial(weights: np.ndarray, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """n independent draws from the weights (sorted, so that children of a parent are adjacent)."""
    c = _cumulative(weights)
    u = np.sort(rng.random(len(c) if n is None else int(n)))
    return _pick(c, u)


def residual(weights: np.ndarray, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """floor(n w) copies of each particle, the remaining R draws multinomially on the residuals."""
    c = _cumulative(weights)
    n = len(c) if n is None else int(n)
    w = np.diff(c, prepend=0.0)
    counts = np.floor(n * w).astype(np.intp)
    rest = n - int(counts.sum())
    idx = np.repeat(np.arange(len(c)), counts)
    if rest > 0:
        resid = n * w - counts
        resid = np.clip(resid, 0.0, None)
        extra = _pick(_cumulative(resid), np.sort(rng.random(rest)))
        idx = np.sort(np.concatenate([idx, extra]))
    return idx


RESAMPLERS: dict[str, Resampler] = {
    "systematic": systematic,
    "stratified": stratified,
    "residual": residual,
    "multinomial": multinomial,
}


def get_resampler(name: str) -> Resampler:
    """The scheme called `name` (one of RESAMPLERS); ParameterError naming the choices otherwise."""
    try:
        return RESAMPLERS[name]
    except KeyError:
        raise ParameterError(
            "resampler", f"unknown scheme {name!r} (choose from {', '.join(RESAMPLERS)})"
        ) from None
