"""The tracker's fast erf (Abramowitz & Stegun 7.1.28), compiled with numba (cache=True).

erf x = 1 - (1 + a1 x + ... + a6 x^6)^-16 with |error| <= 3e-7 (2.6e-7 measured): only
multiplications and one division, so the likelihood's loops over occluders vectorise (no SVML on
these machines, so libm's erf/exp would be scalar calls). It is odd, monotone and saturates at
|x| = 4 (ERF_CLIP), so every q_s^m(x) of eq. 4 built from it stays in [0, 1].
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "ERF_CLIP",
    "ERF_FAST_MAX_ERROR",
    "FASTMATH",
    "erf_fast",
    "erf_fast_array",
    "erf_sum_parts",
]

# Abramowitz & Stegun 7.1.28
_A1 = 0.0705230784
_A2 = 0.0422820123
_A3 = 0.0092705272
_A4 = 0.0001520143
_A5 = 0.0002765672
_A6 = 0.0000430638
ERF_CLIP = 4.0  # erf_fast(x) = ±(1 - 1.8e-8) for |x| >= 4 (erfc(4) = 1.5e-8: within the bound)
ERF_FAST_MAX_ERROR = 3e-7  # A&S's bound (2.6e-7 measured over [0, 8])

# No "nnan"/"ninf" (-inf log-likelihoods are real) and no "reassoc" (keeps the cancellation-safe
# order of the erf sums). error_model="numpy": no ZeroDivisionError branch, so divisions vectorise.
FASTMATH = {"nsz", "arcp", "contract"}


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def _p16(x):
    """(1 + a1|x| + ... + a6|x|^6)^16 of A&S 7.1.28, |x| clipped at ERF_CLIP."""
    ax = min(abs(x), ERF_CLIP)
    p = 1.0 + ax * (_A1 + ax * (_A2 + ax * (_A3 + ax * (_A4 + ax * (_A5 + ax * _A6)))))
    p = p * p
    p = p * p
    p = p * p
    return p * p


@njit(cache=True, inline="always")
def _sign(x):
    return 1.0 if x >= 0.0 else -1.0


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def erf_fast(x):
    """erf(x) to 3e-7 (A&S 7.1.28, clipped at |x| = 4), vectorisable: no exp, one division."""
    return _sign(x) * (1.0 - 1.0 / _p16(x))


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def erf_sum_parts(x, y):
    """erf_fast(x) + erf_fast(y) = num / den, without a division (cancellation-safe order)."""
    px = _p16(x)
    py = _p16(y)
    sx = _sign(x)
    sy = _sign(y)
    den = px * py
    return (sx + sy) * den - sx * py - sy * px, den


@njit(cache=True)
def erf_fast_array(x):
    """erf_fast over an array (for tests and the reference)."""
    out = np.empty_like(x)
    flat = x.ravel()
    o = out.ravel()
    for k in range(flat.shape[0]):
        o[k] = erf_fast(flat[k])
    return out
