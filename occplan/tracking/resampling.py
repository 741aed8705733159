"""Resampling schemes for the particle filter (the "Resample" procedure of the paper's Fig. 4).

Every scheme has the same signature: normalised weights (L,) and a `numpy.random.Generator` in,
L ancestor indices out (or `n` of them when given, e.g. L particles drawn from n > L candidates).
The cumulative sum of the weights is forced to end at exactly 1, so round-off can never produce an
index past the last particle, and a particle of weight 0 is never chosen. `normalised` turns
log-weights into the weights they take.

The cumulative sum and the systematic scheme's search are compiled loops (numba): the same
sequential sum as numpy's cumsum and, since the systematic points are sorted, one merge pass
instead of a binary search per point; the indices are those of searchsorted(side="right").
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from occplan.compiled import njit
from occplan.errors import ParameterError

__all__ = [
    "RESAMPLERS",
    "Resampler",
    "get_resampler",
    "multinomial",
    "normalised",
    "residual",
    "shift_by_max",
    "stratified",
    "systematic",
]

Resampler = Callable[..., np.ndarray]


def normalised(logw: np.ndarray) -> np.ndarray:
    """Weights (L,) summing to 1 from log-weights with a finite maximum (shifted by it first)."""
    w = np.empty(len(logw))
    shift_by_max(np.ascontiguousarray(logw, dtype=np.float64), w)
    np.exp(w, out=w)  # numpy's exp and pairwise sum: the same numbers as before, fewer copies
    w /= w.sum()
    return w


@njit(cache=True)
def shift_by_max(logw, out):
    """out = logw - max(logw) (compiled; subtraction and max are exact, so these are numpy's
    numbers); returns the max (NaN when logw holds a NaN, -inf when it is all -inf)."""
    top = -np.inf
    for k in range(logw.shape[0]):
        v = logw[k]
        if v > top:
            top = v
        elif v != v:
            top = v
            break
    for k in range(logw.shape[0]):
        out[k] = logw[k] - top
    return top


@njit(cache=True)
def _cumsum_normalised(w, c):
    """c = cumsum(w) / its total, c[-1] = 1 exactly; False when w is negative somewhere or its
    total is not positive and finite (c then undefined)."""
    total = 0.0
    low = 0.0
    for k in range(w.shape[0]):
        total += w[k]
        c[k] = total
        low = min(low, w[k])
    if not (np.isfinite(total) and total > 0.0) or low < 0.0:
        return False
    for k in range(c.shape[0]):
        c[k] /= total
    c[-1] = 1.0  # exactly: u < 1 always finds an index
    return True


def _checked(weights: np.ndarray) -> np.ndarray:
    w = weights
    if not (isinstance(w, np.ndarray) and w.dtype == np.float64 and w.flags.c_contiguous):
        w = np.ascontiguousarray(w, dtype=np.float64)
    if w.ndim != 1 or len(w) == 0:
        raise ParameterError("weights", "must be a non-empty 1-D array")
    return w


_BAD_WEIGHTS = "must be finite, non-negative and not all zero"


def _cumulative(weights: np.ndarray) -> np.ndarray:
    w = _checked(weights)
    c = np.empty(len(w))
    if not _cumsum_normalised(w, c):
        raise ParameterError("weights", _BAD_WEIGHTS)
    return c


@njit(cache=True)
def _systematic(w, c, u0, out):
    """`_cumsum_normalised` into c, then `_systematic_pick` (one compiled call); False: bad w."""
    if not _cumsum_normalised(w, c):
        return False
    _systematic_pick(c, u0, out)
    return True


@njit(cache=True)
def _systematic_pick(c, u0, out):
    """out[k] = searchsorted(c, (u0 + k) / n, side="right") for the sorted points (u0 + k) / n."""
    n = out.shape[0]
    i = 0
    last = c.shape[0] - 1
    for k in range(n):
        u = (u0 + k) / n
        while i < last and c[i] <= u:
            i += 1
        out[k] = i


def _pick(c: np.ndarray, u: np.ndarray) -> np.ndarray:
    # side="right": u equal to c[k] goes past k, so zero-weight particles (c[k] == c[k-1]) are skipped.
    return np.searchsorted(c, u, side="right").astype(np.intp)


def systematic(weights: np.ndarray, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """One uniform offset, n evenly spaced points: each particle gets floor(nw) or ceil(nw) copies."""
    w = _checked(weights)
    out = np.empty(len(w) if n is None else int(n), dtype=np.intp)
    if not _systematic(w, np.empty(len(w)), rng.random(), out):
        raise ParameterError("weights", _BAD_WEIGHTS)
    return out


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
