"""Compiled capsule terms of q_s^m(x) (issue 16; numba, cache=True): the world blocks a sight line
when an occluder's centre is within D/2 of its blockable part, a capsule; eq. 4's rectangle
(occplan.tracking.occlusion_kernels) is its middle, and this module adds the two half-discs at its
ends, the disc B(x, D/2) every camera's capsule shares (assumption (d)), and the public (L, K) P_B.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from occplan.tracking.columns import CX, CY
from occplan.tracking.erf import FASTMATH, erf_pair_tail, erf_sum_parts, exp_neg

# --- The capsule (issue 16): the half-discs at the ends, and assumption (d) ---------------------
# The world blocks a sight line when an occluder's centre is within D/2 of its blockable part
# [lo, hi] (a capsule). Eq. 4's rectangle is its middle; the ends are two half-discs of radius
# r = D/2 centred at c + lo e (facing the camera) and c + hi e (facing away from it). A half-disc's
# mass for a Gaussian (a', b) in its own frame (a' >= 0 outwards, b across) is the 1-D integral
#     ∫_0^r φ(a') P(|b| <= sqrt(r² - a'²) | a') da',
# with the substitution a' = r sin θ, t = tan(θ/2) (rational: no trigonometry, smooth at a' = r),
# over the part of [0, r] within Z = 8.5 standard deviations of the along mean, by a fixed
# Gauss-Legendre rule (GL_* nodes) with exp_neg and the tail-accurate erf (erf="tail") or the
# fast one.

GL_WIDE = 6  # nodes for a prior whose across spread given a is at least 1.5 r (smooth integrand)
GL_NARROW = 16  # nodes for narrower ones (the across factor is a steep step in a)
GL_WIDE_FAST = 5  # the wide rule with erf="fast": 5.3e-6 absolute at most (4000 random priors)


def _gl(n):
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w  # on [0, 1]


_GLXW, _GLWW = _gl(GL_WIDE)
_GLXN, _GLWN = _gl(GL_NARROW)
_GLXWF, _GLWWF = _gl(GL_WIDE_FAST)
ZEND = 8.5  # erf="tail": a half-disc is skipped beyond ZEND deviations (mass < Φ̄(8.5) = 1e-17)
# erf="fast" (the fast erf's q is good to ~1e-6 absolute anyway): a half-disc is skipped when an
# upper bound on its mass is below Φ̄(Z_SCREEN) = 1e-5 (two per q: within 2e-5 of the 0.01 the
# capsule's q is held to).
Z_SCREEN = 4.265
# The integral runs over [0, r] ∩ (a* ± ZWIN σ_a), a* the point of [0, r] nearest the along mean
# (the along density's maximum on [0, r]): the along mass left out is below about Φ̄(5) = 2.9e-7
# of the along mass kept. A window of ±8.5 σ_a around the mean was too wide for 12 nodes to resolve the across step
# of a narrow prior (up to 0.2 off; tests/test_capsule.py, the half-disc oracle).
ZWIN = 5.0
_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def _half_discs(sc, n, r, tail):
    """Half-disc masses P(a >= 0, a² + b² <= r²) of n Gaussians (a, b), read from the scratch
    columns 0..n-1, rows 0-4 (means mua, mub; Var a, Cov(a, b), det Σ), written to row 8. The
    terms whose across spread given a is below 1.5 r are moved to the end and get GL_NARROW
    nodes, the others GL_WIDE (GL_WIDE_FAST with the fast erf: not tail). The node loop is outside and the term loop inside (vectorised)."""
    # partition: wide first, narrow last (keeps each column's five inputs together)
    lo = 0
    hi = n - 1
    lim = 2.25 * r * r
    while lo <= hi:
        if sc[4, lo] / sc[2, lo] >= lim:
            lo += 1
        else:
            for row in range(5):
                v = sc[row, lo]
                sc[row, lo] = sc[row, hi]
                sc[row, hi] = v
            ib = sc[9, lo]
            sc[9, lo] = sc[9, hi]
            sc[9, hi] = ib
            hi -= 1
    if tail:
        _half_disc_nodes(sc, 0, lo, r, _GLXW, _GLWW, True)
        _half_disc_nodes(sc, lo, n, r, _GLXN, _GLWN, True)
    else:
        _half_disc_nodes(sc, 0, lo, r, _GLXWF, _GLWWF, False)
        _half_disc_nodes(sc, lo, n, r, _GLXN, _GLWN, False)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def _half_disc_nodes(sc, j0, j1, r, glx, glw, tail):
    n = j1
    for j in range(j0, j1):
        mua = sc[0, j]
        saa = sc[2, j]
        sa = math.sqrt(saa)
        amax = min(max(mua, 0.0), r)  # the along density's maximum on [0, r]
        s0 = min(max(amax - ZWIN * sa, 0.0), r) / r
        s1 = min(max(amax + ZWIN * sa, 0.0), r) / r
        t0 = s0 / (1.0 + math.sqrt(max(1.0 - s0 * s0, 0.0)))
        t1 = s1 / (1.0 + math.sqrt(max(1.0 - s1 * s1, 0.0)))
        sc[5, j] = t0
        sc[6, j] = t1 - t0
        sc[3, j] = sc[3, j] / saa  # beta: E[b | a] = mub + beta (a - mua)
        sc[4, j] = 1.0 / math.sqrt(2.0 * sc[4, j] / saa)  # 1 / sqrt(2 Var(b | a))
        sc[2, j] = 0.5 / saa
        sc[7, j] = (t1 - t0) * r * _INV_SQRT_2PI / sa  # ds/dt = 2 r (1 - t²)/(1 + t²)²; ΔΦ = pair/2
        sc[8, j] = 0.0
    for k in range(glx.shape[0]):
        x = glx[k]
        wk = glw[k]
        for j in range(j0, n):
            t = sc[5, j] + sc[6, j] * x
            t2 = t * t
            inv = 1.0 / (1.0 + t2)
            s = 2.0 * r * t * inv
            w = r * (1.0 - t2) * inv
            d = s - sc[0, j]
            m = sc[1, j] + sc[3, j] * d
            kk = sc[4, j]
            f = wk * (1.0 - t2) * inv * inv * exp_neg(-d * d * sc[2, j])
            if tail:
                sc[8, j] += f * erf_pair_tail(kk * (w - m), kk * (w + m))
            else:
                num, den = erf_sum_parts(kk * (w - m), kk * (w + m))
                sc[8, j] += f * num / den
    for j in range(j0, n):
        sc[8, j] *= sc[7, j]


@njit(cache=True, inline="always")
def _moments(tab, i, m, ex, ey):
    """Along/across means and covariance of occluder row m (iso first) for camera i, ray e."""
    n_iso = tab.iso_k.shape[0]
    if m < n_iso:
        dx = tab.iso_dmx[i, m]
        dy = tab.iso_dmy[i, m]
        v = 0.5 / (tab.iso_k[m] * tab.iso_k[m])
        return ex * dx + ey * dy, ex * dy - ey * dx, v, 0.0, v, v * v
    g = m - n_iso
    dx = tab.gen_dmx[i, g]
    dy = tab.gen_dmy[i, g]
    e1 = ex * tab.vx[g] + ey * tab.vy[g]
    e0 = ey * tab.vx[g] - ex * tab.vy[g]
    lmaj = tab.lmaj[g]
    lmin = tab.lmin[g]
    saa = lmaj * e1 * e1 + lmin * e0 * e0
    sbb = lmaj * e0 * e0 + lmin * e1 * e1
    return ex * dx + ey * dy, ex * dy - ey * dx, saa, e0 * e1 * (lmin - lmaj), sbb, lmin * lmaj


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def _end_margins(ex, ey, lo, hi, i, tab, r, zs, buf):
    """buf[0, m] (the end at x, c + hi e) and buf[1, m] (the end c + lo e): |μ_m - end|² minus
    (r + zs σ_maj)², negative where the half-disc is kept."""
    n_iso = tab.iso_k.shape[0]
    for m in range(n_iso):
        dx = tab.iso_dmx[i, m]
        dy = tab.iso_dmy[i, m]
        al = ex * dx + ey * dy
        b2 = (ex * dy - ey * dx) ** 2
        reach = r + zs * (0.7071067811865476 / tab.iso_k[m])  # σ = 1 / (√2 k)
        buf[0, m] = (al - hi) ** 2 + b2 - reach * reach
        buf[1, m] = (al - lo) ** 2 + b2 - reach * reach
    for g in range(tab.isd.shape[0]):
        dx = tab.gen_dmx[i, g]
        dy = tab.gen_dmy[i, g]
        al = ex * dx + ey * dy
        b2 = (ex * dy - ey * dx) ** 2
        reach = r + zs * math.sqrt(tab.lmaj[g])
        buf[0, n_iso + g] = (al - hi) ** 2 + b2 - reach * reach
        buf[1, n_iso + g] = (al - lo) ** 2 + b2 - reach * reach


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def _q_row_ends(ex, ey, lo, hi, i, tab, r, out, o, buf, ibuf):
    """Adds the two half-discs of the capsule to q (out[o, :]), screened: a half-disc is skipped
    when its disc B(end, r) is more than ZEND (tail) or Z_SCREEN (fast) major deviations from the
    prior's mean."""
    a = out.shape[1]
    sc = tab.scratch
    tail = tab.opts[0] != 0
    zs = ZEND if tail else Z_SCREEN
    n = 0
    if r <= 0.0:
        return
    # the half-disc lies in B(end, r): mass <= Φ̄((|μ - end| - r) / σ_maj). First the margins
    # |μ - end|² - reach² of both ends for every prior (a loop without branches: SIMD; buf is free
    # once the rectangle is done), then the moments of the few kept ones only.
    _end_margins(ex, ey, lo, hi, i, tab, r, zs, buf)
    for end in range(2):
        for m in range(a):
            if buf[end, m] >= 0.0:
                continue
            mua, mub, saa, sab, sbb, det = _moments(tab, i, m, ex, ey)
            if end == 0:
                mua = mua - hi  # outwards beyond x
            else:
                mua = lo - mua  # outwards behind the start of the blockable part
                sab = -sab
            sc[0, n] = mua
            sc[1, n] = mub
            sc[2, n] = saa
            sc[3, n] = sab
            sc[4, n] = det
            sc[9, n] = m
            n += 1
    _half_discs(sc, n, r, tail)
    for j in range(n):
        out[o, int(sc[9, j])] += sc[8, j]


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def _disc_margins(tab, dxc, dyc, r, zs, sc):
    """sc[5, m] = |μ_m - x|² - (r + zs σ_maj)² (dxc, dyc: camera 0 minus x)."""
    n_iso = tab.iso_k.shape[0]
    for m in range(n_iso):
        dx = tab.iso_dmx[0, m] + dxc
        dy = tab.iso_dmy[0, m] + dyc
        reach = r + zs * (0.7071067811865476 / tab.iso_k[m])
        sc[5, m] = dx * dx + dy * dy - reach * reach
    for g in range(tab.isd.shape[0]):
        dx = tab.gen_dmx[0, g] + dxc
        dy = tab.gen_dmy[0, g] + dyc
        reach = r + zs * math.sqrt(tab.lmaj[g])
        sc[5, n_iso + g] = dx * dx + dy * dy - reach * reach


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def disc_row(px, py, cams, tab, r, pb):
    """pb[m] = P(occluder m's centre within r = D/2 of the point (px, py)): the disc every
    camera's capsule contains (its halves facing +x and -x)."""
    a = pb.shape[0]
    sc = tab.scratch
    tail = tab.opts[0] != 0
    zs = ZEND if tail else Z_SCREEN
    dxc = cams[0, CX] - px
    dyc = cams[0, CY] - py
    n = 0
    for m in range(a):
        pb[m] = 0.0
    if r > 0.0:  # margins |μ - x|² - (r + zs σ_maj)² first (SIMD), as in _q_row_ends
        _disc_margins(tab, dxc, dyc, r, zs, sc)
    for m in range(a if r > 0.0 else 0):
        if sc[5, m] >= 0.0:  # row 5 is free until _half_discs (the loop writes rows 0-4, 9)
            continue
        mua, mub, saa, sab, sbb, det = _moments(tab, 0, m, 1.0, 0.0)
        mua += dxc
        mub += dyc
        for side in (1.0, -1.0):
            sc[0, n] = side * mua
            sc[1, n] = mub
            sc[2, n] = saa
            sc[3, n] = side * sab
            sc[4, n] = det
            sc[9, n] = m
            n += 1
    _half_discs(sc, n, r, tail)
    for j in range(n):
        pb[int(sc[9, j])] += sc[8, j]


@njit(cache=True, error_model="numpy")
def capsule_overlap(px, py, seen, cams, tab, r, base, qz, nz, pb):
    """Assumption (d) for the capsule: every camera's capsule contains the disc B(x, D/2), so
    the cameras' regions are taken as disjoint apart from that disc: P(m blocks some camera of
    S) = P_B + Σ_{s∈S} (q_s - P_B) for S nonempty. Rewrites base (Σ over the seen cameras O of
    q, row 0) and qz (rows 0..nz-1, the unseen cameras') to that form, and returns what eq. 6's
    sum must add: 1 - Π_m (1 - P_B^m) when O is empty (its T = ∅ term is 1, not Π (1 - P_B)),
    else 0. A no-op returning 0 unless tab.opts[1] (the capsule)."""
    if tab.opts[1] == 0:
        return 0.0
    disc_row(px, py, cams, tab, r, pb)
    n_o = 0
    for i in range(cams.shape[0]):
        if seen[i] and (px != cams[i, CX] or py != cams[i, CY]):
            n_o += 1
    a = pb.shape[0]
    prod = 1.0
    for m in range(a):
        p = pb[m]
        if n_o == 0:
            base[0, m] = p
        else:
            base[0, m] = max(base[0, m] - (n_o - 1) * p, p)
        for j in range(nz):
            qz[j, m] = max(qz[j, m] - p, 0.0)
        prod *= max(1.0 - p, 0.0)
    return 1.0 - prod if n_o == 0 else 0.0


@njit(cache=True, error_model="numpy")
def disc_probability_all(points, cams, tables, order, k_total, half_d):
    """(L, K) P_B: the probability that occluder m's centre is within D/2 of each point."""
    n_p = points.shape[0]
    a = order.shape[0]
    out = np.zeros((n_p, k_total))
    pb = np.empty(a)
    for l in range(n_p):  # noqa: E741
        disc_row(points[l, 0], points[l, 1], cams, tables, half_d, pb)
        for j in range(a):
            out[l, order[j]] = pb[j]
    return out
