"""Compiled capsule terms of q_s^m(x) (issue 16; numba, cache=True): the world blocks a sight line
when an occluder's centre is within D/2 of its blockable part, a capsule; eq. 4's rectangle
(occplan.tracking.occlusion_kernels) is its middle, and this module adds the two half-discs at its
ends, the disc B(x, D/2) every camera's capsule shares (assumption (d)), and the public (L, K) P_B.
"""

from __future__ import annotations

import math

import numpy as np

from occplan.compiled import njit
from occplan.tracking.capsule_series import (
    EXP_FLOOR,
    RHO_TAYLOR,
    disc_series,
    disc_series_block,
    half_disc_taylor,
)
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
# the wide rule with erf="fast": 5.4e-5 absolute at most (the half-disc test; 5 nodes: 4.7e-6)
GL_WIDE_FAST = 4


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
# A node more than sqrt(2 * 37.3) = 8.6 along deviations from the mean weighs exp(-37.3) = 6e-17
# or less and is dropped (EXP_FLOOR, capsule_series: exp_neg's range). erf="fast": a wide term
# whose prior has σ_min >= r / RHO_TAYLOR takes the Taylor series (`half_disc_taylor`, 3.1e-6
# absolute at most) in place of the 4-node rule (the Kalman priors: r/σ ~ 0.5)
_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)


@njit(cache=True, inline="always")
def _scatter_add(sc, n, nb, out, m):
    """Add the n gathered half-disc masses sc[8, :n] back to their rays: out[m, l] += the mass
    of end 0 (then of end 1) of ray l, where sc[9, j] = end * nb + l; rows 12-13 are scratch."""
    for j in range(n):
        c = int(sc[9, j])
        e = 1 if c >= nb else 0
        sc[12 + e, c - e * nb] = sc[8, j]
    for l in range(nb):  # noqa: E741
        out[m, l] += sc[12, l]
        out[m, l] += sc[13, l]


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def _half_discs(sc, n, r, tail):
    """Half-disc masses P(a >= 0, a² + b² <= r²) of n Gaussians (a, b), read from the scratch
    columns 0..n-1, rows 0-4 (means mua, mub; Var a, Cov(a, b), det Σ), written to row 8. The
    terms whose across spread given a is below 1.5 r are moved to the end and get GL_NARROW
    nodes, the others GL_WIDE (GL_WIDE_FAST with the fast erf: not tail), and with the fast erf
    those whose σ_min >= r / RHO_TAYLOR the Taylor series (`half_disc_taylor`) instead. The node
    loop is outside and the term loop inside (vectorised)."""
    j0, lo = _partition(sc, n, r, tail)
    if tail:
        _half_disc_nodes(sc, 0, lo, r, _GLXW, _GLWW, True)
        _half_disc_nodes(sc, lo, n, r, _GLXN, _GLWN, True)
        return
    half_disc_taylor(sc, 0, j0, r)
    _half_disc_nodes(sc, j0, lo, r, _GLXWF, _GLWWF, False)
    _half_disc_nodes(sc, lo, n, r, _GLXN, _GLWN, False)


@njit(cache=True, error_model="numpy", _nrt=False)
def _partition(sc, n, r, tail):
    """Orders `_half_discs`' columns by class: [0, j0) Taylor, [j0, lo) wide, [lo, n) narrow.
    No fastmath: a term's class must not depend on its caller (the rows and the blocks)."""
    # partition (keeps each column's five inputs together): with the fast erf the terms with
    # λ_min(Σ) >= c = (r / RHO_TAYLOR)² first (Taylor; Var(b | a) >= λ_min: all are wide), then
    # wide (Var(b | a) = det / Var a >= 2.25 r²), narrow last
    j0 = 0
    if not tail:
        c = r * r / (RHO_TAYLOR * RHO_TAYLOR)
        j1 = n - 1
        while j0 <= j1:
            saa = sc[2, j0]
            det = sc[4, j0]  # (saa - c)(sbb - c) >= sab², saa >= c; times saa (no division)
            q = saa * det - c * (saa * saa + det + sc[3, j0] * sc[3, j0]) + c * c * saa
            if saa >= c and q >= 0.0:
                j0 += 1
            else:
                _swap(sc, j0, j1)
                j1 -= 1
    lo = j0
    hi = n - 1
    lim = 2.25 * r * r
    while lo <= hi:
        if sc[4, lo] / sc[2, lo] >= lim:
            lo += 1
        else:
            _swap(sc, lo, hi)
            hi -= 1
    return j0, lo


@njit(cache=True, inline="always")
def _swap(sc, j, k):
    for row in range(5):
        v = sc[row, j]
        sc[row, j] = sc[row, k]
        sc[row, k] = v
    ib = sc[9, j]
    sc[9, j] = sc[9, k]
    sc[9, k] = ib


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
            y = -d * d * sc[2, j]
            e = exp_neg(max(y, EXP_FLOOR))  # exp_neg is garbage far below its range
            f = wk * (1.0 - t2) * inv * inv * (e if y > EXP_FLOOR else 0.0)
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


@njit(cache=True, error_model="numpy")
def _end_margin(ex, ey, dx, dy, end, reach):
    """|μ - (c + end e)|² - reach², μ - c = (dx, dy): negative where a half-disc at that end is
    kept. No fastmath (no fused multiply-adds): the rows and the blocks get the same bits."""
    al = ex * dx + ey * dy - end
    b = ex * dy - ey * dx
    return al * al + b * b - reach * reach


@njit(cache=True, error_model="numpy")
def _reach(tab, m, r, zs):
    """r + zs σ_maj of occluder row m (iso first: σ = 1 / (√2 k))."""
    n_iso = tab.iso_k.shape[0]
    if m < n_iso:
        return r + zs * (0.7071067811865476 / tab.iso_k[m])
    return r + zs * math.sqrt(tab.lmaj[m - n_iso])


@njit(cache=True, error_model="numpy")
def _dm(tab, i, m):
    """μ_m - c_i of occluder row m (iso first)."""
    n_iso = tab.iso_k.shape[0]
    if m < n_iso:
        return tab.iso_dmx[i, m], tab.iso_dmy[i, m]
    return tab.gen_dmx[i, m - n_iso], tab.gen_dmy[i, m - n_iso]


@njit(cache=True, error_model="numpy")
def _put_end(sc, n, tab, i, m, ex, ey, lo, hi, end, col):
    """Column n of the scratch: the half-disc at the end `end` (0: c + hi e, beyond x; 1: c + lo e)
    of occluder row m for the ray (ex, ey) of camera i, in its own frame (a' outwards)."""
    mua, mub, saa, sab, sbb, det = _moments(tab, i, m, ex, ey)
    if end == 0:
        mua = mua - hi
    else:
        mua = lo - mua
        sab = -sab
    sc[0, n] = mua
    sc[1, n] = mub
    sc[2, n] = saa
    sc[3, n] = sab
    sc[4, n] = det
    sc[9, n] = col


@njit(cache=True, error_model="numpy", _nrt=False)
def _q_row_ends(ex, ey, lo, hi, i, tab, r, out, o, buf, ibuf):
    """Adds the two half-discs of the capsule to q (out[o, :]): per occluder, the end at x first,
    then the one at the camera (each 0 where skipped), screened: a half-disc is skipped when its
    disc B(end, r) is more than ZEND (tail) or Z_SCREEN (fast) major deviations from the prior's
    mean. The per-(particle, camera) form (`occlusion_probability_all`, erf="exact"); the
    likelihood runs `_q_block_ends`, the same bits for a block of particles."""
    a = out.shape[1]
    sc = tab.scratch
    tail = tab.opts[0] != 0
    zs = ZEND if tail else Z_SCREEN
    if r <= 0.0:
        return
    # the half-disc lies in B(end, r): mass <= Φ̄((|μ - end| - r) / σ_maj). The moments of the
    # kept ones only, then their masses (vectorised over the kept terms)
    n = 0
    for end in range(2):
        for m in range(a):
            buf[end, m] = 0.0
            dx, dy = _dm(tab, i, m)
            if _end_margin(ex, ey, dx, dy, hi if end == 0 else lo, _reach(tab, m, r, zs)) >= 0.0:
                continue
            _put_end(sc, n, tab, i, m, ex, ey, lo, hi, end, end * a + m)
            n += 1
    _half_discs(sc, n, r, tail)
    for j in range(n):
        c = int(sc[9, j])
        e = 1 if c >= a else 0  # c = end * a + m (no integer division)
        buf[e, c - e * a] = sc[8, j]
    for m in range(a):
        out[o, m] += buf[0, m]
        out[o, m] += buf[1, m]


@njit(cache=True, error_model="numpy")
def _box(ex, ey, t, nb):
    """The bounding box (x0, x1, y0, y1) of the points t[l] (ex[l], ey[l]), l < nb."""
    x0 = x1 = t[0] * ex[0]
    y0 = y1 = t[0] * ey[0]
    for l in range(1, nb):  # noqa: E741
        px = t[l] * ex[l]
        py = t[l] * ey[l]
        x0 = min(x0, px)
        x1 = max(x1, px)
        y0 = min(y0, py)
        y1 = max(y1, py)
    return x0, x1, y0, y1


@njit(cache=True, error_model="numpy")
def _far(dx, dy, x0, x1, y0, y1, reach):
    """True when (dx, dy) is clearly (by 1e-9 relative) farther than reach from the box."""
    gx = max(x0 - dx, dx - x1, 0.0)
    gy = max(y0 - dy, dy - y1, 0.0)
    lim = reach * (1.0 + 1e-9) + 1e-9
    return gx * gx + gy * gy > lim * lim


@njit(cache=True, error_model="numpy", _nrt=False)
def _q_block_ends(ex, ey, lo, hi, ok, nb, i, tab, r, q, live):
    """`_q_row_ends` for the rays l < nb of a block of particles (camera i; ok[l]: the ray is
    wanted): q[m, l] += the half-disc at x, then the one at the camera, the same bits as the rows.
    Per occluder, a branch-free screen over the block's rays (SIMD over particles) skips the
    occluder when no ray keeps either end; else the kept (ray, end) terms are gathered and
    evaluated together (vectorised over them). live[m] is set where a term was kept."""
    if r <= 0.0:
        return
    sc = tab.scratch  # rows 0-9: `_half_discs`' columns; rows 10, 11: margins; 12, 13: masses
    tail = tab.opts[0] != 0
    zs = ZEND if tail else Z_SCREEN
    a = tab.iso_k.shape[0] + tab.isd.shape[0]
    # the boxes of the block's ends (relative to the camera): an occluder farther than its reach
    # from both is skipped without the per-ray margins (all >= 0 there: the same terms kept)
    h0, h1, h2, h3 = _box(ex, ey, hi, nb)
    b0, b1, b2, b3 = _box(ex, ey, lo, nb)
    for m in range(a):
        dx, dy = _dm(tab, i, m)
        reach = _reach(tab, m, r, zs)
        if _far(dx, dy, h0, h1, h2, h3, reach) and _far(dx, dy, b0, b1, b2, b3, reach):
            continue
        cnt = 0
        for l in range(nb):  # noqa: E741
            m0 = _end_margin(ex[l], ey[l], dx, dy, hi[l], reach)
            m1 = _end_margin(ex[l], ey[l], dx, dy, lo[l], reach)
            k0 = ok[l] & (m0 < 0.0)
            k1 = ok[l] & (m1 < 0.0)
            sc[10, l] = 1.0 if k0 else 0.0
            sc[11, l] = 1.0 if k1 else 0.0
            cnt += k0 + k1
        if cnt == 0:
            continue
        live[m] = True
        n = 0
        for end in range(2):
            for l in range(nb):  # noqa: E741
                sc[12 + end, l] = 0.0
                if sc[10 + end, l] != 0.0:
                    _put_end(sc, n, tab, i, m, ex[l], ey[l], lo[l], hi[l], end, end * nb + l)
                    n += 1
        _half_discs(sc, n, r, tail)
        _scatter_add(sc, n, nb, q, m)


@njit(cache=True, error_model="numpy")
def _disc_closed(tab, m, r):
    """True when occluder row m's P_B takes the closed form (isotropic, σ² >= 2.25 r²)."""
    if m >= tab.iso_k.shape[0]:
        return False
    k = tab.iso_k[m]
    return 2.0 * k * k * r * r <= 1.0 / 2.25


@njit(cache=True, error_model="numpy")
def _put_disc(sc, n, tab, m, dxc, dyc, side, col):
    """Column n: the half-disc of B(x, r) facing side * (+x) of occluder row m (dxc, dyc: camera
    0 minus x)."""
    mua, mub, saa, sab, sbb, det = _moments(tab, 0, m, 1.0, 0.0)
    mua += dxc
    mub += dyc
    sc[0, n] = side * mua
    sc[1, n] = mub
    sc[2, n] = saa
    sc[3, n] = side * sab
    sc[4, n] = det
    sc[9, n] = col


@njit(cache=True, error_model="numpy", _nrt=False)
def disc_row(px, py, cams, tab, r, pb):
    """pb[m] = P(occluder m's centre within r = D/2 of the point (px, py)): the disc every
    camera's capsule contains (its half facing +x, then the one facing -x)."""
    a = pb.shape[0]
    sc = tab.scratch
    tail = tab.opts[0] != 0
    zs = ZEND if tail else Z_SCREEN
    dxc = cams[0, CX] - px
    dyc = cams[0, CY] - py
    for m in range(a):
        pb[m] = 0.0
    if r <= 0.0:
        return
    # margins |μ - x|² - (r + zs σ_maj)² (an end at x on the ray (1, 0)), then both halves
    n = 0
    for m in range(a):
        dx, dy = _dm(tab, 0, m)
        if _end_margin(1.0, 0.0, dx + dxc, dy + dyc, 0.0, _reach(tab, m, r, zs)) >= 0.0:
            continue
        if _disc_closed(tab, m, r):
            pb[m] = disc_series(dx + dxc, dy + dyc, tab.iso_k[m], r)
            continue
        _put_disc(sc, n, tab, m, dxc, dyc, 1.0, m)
        _put_disc(sc, n + 1, tab, m, dxc, dyc, -1.0, a + m)
        n += 2
    _half_discs(sc, n, r, tail)
    for side in range(2):  # pb = (0 + the half facing +x) + the half facing -x
        for j in range(n):
            c = int(sc[9, j])
            if c // a == side:
                pb[c % a] += sc[8, j]


@njit(cache=True, error_model="numpy", _nrt=False)
def _disc_block(px, py, nb, cams, tab, r, pb):
    """`disc_row` for the points l < nb of a block: pb[m, l], the same bits (screened per
    occluder over the block, branch-free; the kept halves evaluated together)."""
    sc = tab.scratch
    tail = tab.opts[0] != 0
    zs = ZEND if tail else Z_SCREEN
    a = pb.shape[0]
    for m in range(a):
        for l in range(nb):  # noqa: E741
            pb[m, l] = 0.0
    if r <= 0.0:
        return
    cx = cams[0, CX]
    cy = cams[0, CY]
    x0 = x1 = px[0]
    y0 = y1 = py[0]
    for l in range(1, nb):  # noqa: E741
        x0, x1, y0, y1 = min(x0, px[l]), max(x1, px[l]), min(y0, py[l]), max(y1, py[l])
    for m in range(a):
        dx, dy = _dm(tab, 0, m)
        reach = _reach(tab, m, r, zs)
        if _far(cx + dx, cy + dy, x0, x1, y0, y1, reach):  # as in `_q_block_ends`
            continue
        cnt = 0
        for l in range(nb):  # noqa: E741
            dxc = cams[0, CX] - px[l]
            dyc = cams[0, CY] - py[l]
            k = _end_margin(1.0, 0.0, dx + dxc, dy + dyc, 0.0, reach) < 0.0
            sc[10, l] = 1.0 if k else 0.0
            cnt += k
        if cnt == 0:
            continue
        if _disc_closed(tab, m, r):
            disc_series_block(sc, px, py, nb, cx, cy, dx, dy, tab.iso_k[m], r, pb, m)
            continue
        n = 0
        for l in range(nb):  # noqa: E741
            sc[12, l] = 0.0
            sc[13, l] = 0.0
            if sc[10, l] != 0.0:
                dxc = cams[0, CX] - px[l]
                dyc = cams[0, CY] - py[l]
                _put_disc(sc, n, tab, m, dxc, dyc, 1.0, l)
                _put_disc(sc, n + 1, tab, m, dxc, dyc, -1.0, nb + l)
                n += 2
        _half_discs(sc, n, r, tail)
        _scatter_add(sc, n, nb, pb, m)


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
def capsule_overlap_block(points, l0, nb, seen, cams, tab, r, qb, qu, extra):
    """`capsule_overlap` for the particles l0 .. l0 + nb - 1 of a block, the same bits per
    particle: rewrites qb (K, B) (Σ over the seen cameras of q) and qu (nu, K, B) (each unseen
    camera's q; 0 stays 0 for a camera outside a particle's Z') and writes extra[u], what eq. 6's
    sum must add. A no-op (extra = 0) unless tab.opts[1] (the capsule)."""
    for u in range(nb):
        extra[u] = 0.0
    if tab.opts[1] == 0:
        return
    a = qb.shape[0]
    px = np.empty(nb)
    py = np.empty(nb)
    n_o = np.zeros(nb, dtype=np.int64)
    prod = np.ones(nb)
    pb = np.empty((a, nb))
    for u in range(nb):
        px[u] = points[l0 + u, 0]
        py[u] = points[l0 + u, 1]
        for i in range(cams.shape[0]):
            if seen[i] and (px[u] != cams[i, CX] or py[u] != cams[i, CY]):
                n_o[u] += 1
    _disc_block(px, py, nb, cams, tab, r, pb)
    for m in range(a):
        for u in range(nb):
            p = pb[m, u]
            if n_o[u] == 0:
                qb[m, u] = p
            else:
                qb[m, u] = max(qb[m, u] - (n_o[u] - 1) * p, p)
            prod[u] *= max(1.0 - p, 0.0)
        for s in range(qu.shape[0]):
            for u in range(nb):
                qu[s, m, u] = max(qu[s, m, u] - pb[m, u], 0.0)
    for u in range(nb):
        extra[u] = 1.0 - prod[u] if n_o[u] == 0 else 0.0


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
