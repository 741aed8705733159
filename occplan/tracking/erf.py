"""The tracker's fast erf (Abramowitz & Stegun 7.1.28), compiled with numba (cache=True).

erf x = 1 - (1 + a1 x + ... + a6 x^6)^-16 with |error| <= 3e-7 (2.6e-7 measured): only
multiplications and one division, so the likelihood's loops over occluders vectorise (no SVML on
these machines, so libm's erf/exp would be scalar calls). It is odd, monotone and saturates at
|x| = 4 (ERF_CLIP), so every q_s^m(x) of eq. 4 built from it stays in [0, 1].

Its tails are poor (absolute error 3e-7, so erfc's relative error is 2% near 1e-5 and erfc = 0
beyond |x| = 4), which makes small q and small p(η | x) wrong. `erfc_tail` is accurate in the
tails: the Numerical Recipes Chebyshev form erfc z = t exp(-z² + P(t)), t = 1/(1 + z/2), relative
error <= 1.2e-7 for all z >= 0, with exp evaluated by a polynomial and squarings (`exp_neg`: no
libm call, so it vectorises), clipped at TAIL_CLIP = 6 (erfc 6 = 2e-17). `erf_pair_tail(x, y)` =
erf x + erf y from two erfcs (a difference of small ones when the signs differ): every factor of
eq. 4 to about 1e-7 relative down to 1e-16 (docs/tracker.md, "Tail accuracy").
"""

from __future__ import annotations

import math

import numpy as np

from occplan.compiled import njit

__all__ = [
    "ERF_CLIP",
    "ERF_FAST_MAX_ERROR",
    "FASTMATH",
    "erf_fast",
    "erf_fast_array",
    "erf_pair_tail",
    "erf_pair_tail_array",
    "erf_sum_parts",
    "erfc_tail",
    "exp_neg",
    "TAIL_CLIP",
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


# --- Tail-accurate forms (issue 16) -------------------------------------------------------------
TAIL_CLIP = 6.0  # erfc_tail(z) = erfc_tail(6) = 2.2e-17 for z >= 6 (negligible next to 1e-12)
_EXP_SHIFT = 0.2915  # exp(y) = (e^-0.2915 exp(y/64 + 0.2915))^64 for y in [-37.3, 0]
_EXP_C = math.exp(-_EXP_SHIFT)
_INV_FACT = tuple(1.0 / math.factorial(n) for n in range(10))
_I0, _I1, _I2, _I3, _I4, _I5, _I6, _I7, _I8, _I9 = _INV_FACT


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def exp_neg(y):
    """exp(y) for y in [-37.3, 0.3] to 1e-10 relative, vectorisable (no libm call): Taylor of
    degree 9 around the middle of [-37.3/64, 0], then six squarings."""
    u = y * (1.0 / 64.0) + _EXP_SHIFT
    p = _I0 + u * (
        _I1
        + u
        * (_I2 + u * (_I3 + u * (_I4 + u * (_I5 + u * (_I6 + u * (_I7 + u * (_I8 + u * _I9)))))))
    )
    p = p * _EXP_C
    p = p * p
    p = p * p
    p = p * p
    p = p * p
    p = p * p
    return p * p


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def erfc_tail(z):
    """erfc(|z|) to 1.2e-7 relative (Numerical Recipes' erfcc), |z| clipped at TAIL_CLIP."""
    z = min(abs(z), TAIL_CLIP)
    t = 1.0 / (1.0 + 0.5 * z)
    p = -1.26551223 + t * (
        1.00002368
        + t
        * (
            0.37409196
            + t
            * (
                0.09678418
                + t
                * (
                    -0.18628806
                    + t
                    * (
                        0.27886807
                        + t * (-1.13520398 + t * (1.48851587 + t * (-0.82215223 + t * 0.17087277)))
                    )
                )
            )
        )
    )
    return t * exp_neg(p - z * z)


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def erf_pair_tail(x, y):
    """erf x + erf y = (s_x + s_y) - s_x erfc|x| - s_y erfc|y| (s = sign), accurate relative to
    the result when it is small (x + y > 0 in eq. 4's use): a difference of small erfcs when the
    signs differ, each erfc to 1.2e-7 relative, so the absolute error is at most 2.4e-7 and
    2.4e-7 / (x + y) relative near cancellation (both arguments small). Two erfc_tail, nothing
    else: no series, no branch."""
    sx = 1.0 if x >= 0.0 else -1.0
    sy = 1.0 if y >= 0.0 else -1.0
    return (sx + sy) - sx * erfc_tail(x) - sy * erfc_tail(y)


@njit(cache=True)
def erf_pair_tail_array(x, y):
    """erf_pair_tail over two arrays of one shape (for tests)."""
    out = np.empty_like(x)
    fx = x.ravel()
    fy = y.ravel()
    o = out.ravel()
    for k in range(fx.shape[0]):
        o[k] = erf_pair_tail(fx[k], fy[k])
    return out
