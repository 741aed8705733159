"""Closed forms of the capsule's terms (issue 16; numba, cache=True), for
occplan.tracking.capsule_kernels: the half-disc of a prior wide against it by the Taylor series of
its density (erf="fast"), and the disc B(x, D/2) of an isotropic prior wide against it (P_B) by
the noncentral chi-square's series, per point and for a block of points (the same bits).
"""

from __future__ import annotations

import math

import numpy as np

from occplan.compiled import njit
from occplan.tracking.erf import exp_neg

# exp_neg holds on [-37.3, 0.3] only (beyond ~-150 it returns garbage, up to 1e179 and NaN: an
# elongated prior narrow along the ray, several deviations from an end yet within the screen's
# reach of its disc): below EXP_FLOOR a density counts 0 (exp(-37.3) = 6e-17)
EXP_FLOOR = -37.3
_INV_2PI = 0.5 / math.pi
# erf="fast": a wide term whose prior has σ_min >= r / RHO_TAYLOR takes `half_disc_taylor`
RHO_TAYLOR = 0.6


@njit(cache=True, error_model="numpy", _nrt=False)
def half_disc_taylor(sc, j0, j1, r):
    """Half-disc masses of the terms j0..j1-1 (the columns of capsule_kernels._half_discs) by
    the Taylor series of the density about the disc's centre: with P = Σ⁻¹, g = P μ, f0 the
    density at the centre and z = r (u, v), the mass is f0 r² ∫ exp(x u + y v - (A u² + 2B uv +
    C v²)/2) over the unit half-disc u >= 0 (x, y = r g; A, B, C = r² P), its exponential's series
    to order 6 integrated term by term over the half-disc's moments (the even orders are half the
    disc's): one exp per term. Remainder: f0 r² <= (r/σ_min)² / (2π) and the first term left out
    is (r g)^7 / 7! ~ ((r/σ_min) u)^7 / 7! of it, u the prior's Mahalanobis distance to the centre,
    whose f0 ∝ exp(-u²/2) bounds the product: the error is O((r/σ_min)^9), at most 3.1e-6
    absolute for r/σ_min <= RHO_TAYLOR = 0.6 (worst case searched over σ_maj/σ_min, tilt and
    mean; 5.9e-7 at 0.5, 7e-8 at 0.4, 1.4e-10 at 0.2), against 5.4e-5 of the 4-node rule.
    No fastmath: with it a term's bits depended on its place (SIMD lanes or the loop's scalar
    rest), which differs between the rows and the blocks."""
    for j in range(j0, j1):
        mua = sc[0, j]
        mub = sc[1, j]
        saa = sc[2, j]
        sab = sc[3, j]
        det = sc[4, j]
        idet = 1.0 / det
        paa = (det + sab * sab) / saa * idet
        pab = -sab * idet
        pbb = saa * idet
        ga = paa * mua + pab * mub
        gb = pab * mua + pbb * mub
        y0 = -0.5 * (mua * ga + mub * gb)
        e = exp_neg(max(y0, EXP_FLOOR))
        f0 = (e if y0 > EXP_FLOOR else 0.0) * (r * r * _INV_2PI) / math.sqrt(det)
        x = r * ga
        y = r * gb
        A = r * r * paa
        B = r * r * pab
        C = r * r * pbb
        w0 = 3.0 * C
        w1 = w0 - 16.0
        w2 = B * B
        w3 = 12.0 * w2
        w4 = 5.0 * C
        w5 = w0 - 32.0
        w6 = 5.0 * A
        w7 = 3.0 * A
        w8 = y * y
        w9 = 15.0 * C
        w11 = w7 - w8
        w12 = 6.0 * C
        w13 = w12 - 32.0
        w14 = 36.0 * w2 + 1152.0
        w15 = B * y
        w16 = 24.0 * w15
        w17 = x * x
        w18 = 3.0 * w8
        w19 = 2.0 * A - 14.0
        ev = (
            9216.0
            - w0 * (C * (w4 - 48.0) + 384.0)
            - w1 * w3
            - w7 * (A * (w0 + w6 - 48.0) + C * w5 + w3 + 384.0)
            + w8 * (9.0 * C * (w4 - 32.0) + w14 + w7 * (w13 + w7) - w8 * (w11 + w9 - 48.0))
            + x
            * (
                w16 * (w1 + w11)
                + x
                * (
                    9.0 * A * (2.0 * C + w6 - 32.0)
                    + w0 * w5
                    + w14
                    - w18 * (6.0 * A - w8 + w13)
                    - x * (w16 - x * (-15.0 * A - w0 + w17 + w18 + 48.0))
                )
            )
        )
        od = 60.0 * w15 * (w0 - w8 + w19) + x * (
            60.0 * A * (C + w19)
            + 120.0 * w2
            - 15.0 * w8 * (4.0 * A - w8 + w12 - 28.0)
            + w9 * (w0 - 28.0)
            - 4.0 * x * (30.0 * w15 - x * (-20.0 * A + 2.0 * w17 - w4 + 5.0 * w8 + 70.0))
            + 4200.0
        )
        sc[8, j] = f0 * (ev * (math.pi / 18432.0) + od * (1.0 / 6300.0))


# P_B of an isotropic prior wide against the disc (σ² >= 2.25 r², the half-discs' wide class) in
# closed form: |c - x|² / σ² is noncentral χ² with 2 degrees of freedom, so with λ = |μ - x|² /
# (2σ²) and ρ = r² / (2σ²) <= 0.222, P_B = e^-(λ+ρ) Σ_{j>=1} ρ^j/j! Σ_{k<j} λ^k/k! (positive
# terms: no cancellation). DISC_TERMS = 16 terms: 4e-14 relative at most against scipy's ncx2
# for λ <= 42.5 (the tail screen's reach) and ρ <= 0.222.
DISC_TERMS = 16
_INV_J = np.array([1.0 / j for j in range(1, DISC_TERMS + 1)])


@njit(cache=True, error_model="numpy")
def disc_series(dx, dy, k, r):
    """P(|c - x| <= r) for c ~ N(μ, σ² I), σ² = 1/(2k²), μ - x = (dx, dy), when 2k²r² <= 1/2.25
    (no fastmath: the same bits in the rows and the blocks)."""
    lam = (dx * dx + dy * dy) * (k * k)
    rho = (r * r) * (k * k)
    t = 1.0
    u = 1.0
    acc = 1.0
    tot = 0.0
    for j in range(DISC_TERMS):
        t = t * rho * _INV_J[j]
        tot = tot + t * acc
        u = u * lam * _INV_J[j]
        acc = acc + u
    y = -0.5 * (lam + rho)  # e^-(λ+ρ) = exp_neg(y)², exp_neg valid down to -37.3
    e = exp_neg(max(y, EXP_FLOOR))
    return (e * e) * tot if y > EXP_FLOOR else 0.0


@njit(cache=True, error_model="numpy", _nrt=False)
def disc_series_block(sc, px, py, nb, cx, cy, dx, dy, k, r, pb, m):
    """pb[m, l] = `disc_series` of the block's points l < nb (0 where sc[10, l] is 0), the
    same operations in the same order: the terms outside, the points inside (SIMD over them;
    the scalar series was a latency-bound chain, ~0.3 of the rectangle kernel)."""
    kk = k * k
    rho = (r * r) * kk
    for l in range(nb):  # noqa: E741  rows 0-3: λ, u, acc, tot
        ddx = dx + (cx - px[l])
        ddy = dy + (cy - py[l])
        sc[0, l] = (ddx * ddx + ddy * ddy) * kk
        sc[1, l] = 1.0
        sc[2, l] = 1.0
        sc[3, l] = 0.0
    t = 1.0
    for j in range(DISC_TERMS):
        inv = _INV_J[j]
        t = t * rho * inv
        for l in range(nb):  # noqa: E741
            sc[3, l] = sc[3, l] + t * sc[2, l]
            sc[1, l] = sc[1, l] * sc[0, l] * inv
            sc[2, l] = sc[2, l] + sc[1, l]
    for l in range(nb):  # noqa: E741
        y = -0.5 * (sc[0, l] + rho)
        e = exp_neg(max(y, EXP_FLOOR))
        v = (e * e) * sc[3, l] if y > EXP_FLOOR else 0.0
        pb[m, l] = v if sc[10, l] != 0.0 else 0.0
