"""Compiled q_s^m(x) of eq. 4 (numba, cache=True): the probability that occluder m, with a Gaussian
prior, blocks camera s's line of sight to x, for one (particle, camera) pair and all active occluders
(the q rows), the occluder tables they read, and the public (L, N, K) array.

The derivation without a per-term eigen-decomposition, the erf forms and the skipping rule are in
the docstring of `occplan.tracking.kernels`, which composes these rows into log p(η | x).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from occplan.compiled import njit
from occplan.tracking.capsule_kernels import _q_block_ends, _q_row_ends

# Camera table columns (one row per camera): occplan.tracking.columns.
from occplan.tracking.columns import (  # noqa: F401 (re-exported)
    COS,
    CX,
    CY,
    FOCAL,
    PDET,
    SIN,
    SPOS,
    SREAD,
    STHETA,
    THI,
    TLO,
)
from occplan.tracking.erf import (
    ERF_CLIP,
    FASTMATH,
    TAIL_CLIP,
    erf_pair_tail,
    erf_sum_parts,
)

CAPSULE_BLOCK_MAX = 256  # the capsule's blocks (kernels.BLOCK particles) fit its scratch


class PriorTables(NamedTuple):
    """The active occluder priors as the q rows read them (`prior_tables`): isotropic priors
    (Σ = σ² I) first, then general ones. Per camera i and prior m: μ_m - c_i (`*_dmx`, `*_dmy`,
    (N, A)); general priors also adj(Σ_m)(μ_m - c_i) in the eigenframe, λ_maj v⊥·w (`gen_w0`)
    and λ_min v·w (`gen_w1`), w = μ_m - c_i; per prior the major axis v (`vx`, `vy`), the
    eigenvalues (`lmin`, `lmaj`) and 1/sqrt(det Σ) (`isd`); isotropic ones k = 1/sqrt(2 σ²).
    `opts` (2,) int64: [tail, capsule]: tail = 1 evaluates the rectangle with the tail-accurate
    erf (`erf_pair_tail`), capsule = 1 adds the half-discs at both ends of the blockable part of
    the sight line (issue 16); [0, 0] is the paper's eq. 4 with the fast erf, bit for bit.
    `scratch` (14, max(2 A, CAPSULE_BLOCK_MAX)), `iscratch` (2 A,): work space of the capsule
    and of the tail-accurate blocks (one step, one thread; blocks of at most CAPSULE_BLOCK_MAX
    particles); empty for the paper's [0, 0]."""

    iso_dmx: np.ndarray
    iso_dmy: np.ndarray
    iso_k: np.ndarray
    gen_dmx: np.ndarray
    gen_dmy: np.ndarray
    gen_w0: np.ndarray
    gen_w1: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    lmin: np.ndarray
    lmaj: np.ndarray
    isd: np.ndarray
    opts: np.ndarray
    scratch: np.ndarray
    iscratch: np.ndarray


# --- q_s^m(x) for one (particle, camera) pair and all (active) occluders ----------------------
# The fast row first screens, branch-free, the terms that are exactly 0 with erf_fast (across
# factor: both arguments beyond ±ERF_CLIP with opposite signs; along factor: the conditional mean
# more than ERF_CLIP standard deviations before lo or beyond hi), copies the others into contiguous
# buffers and evaluates those in a vectorised loop: the same result as evaluating every term.
# Isotropic priors (Σ = σ² I, the Kalman filter's) need no square root per term.


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def _q_row_fast(ex, ey, lo, hi, i, tab, half_d, out, o, add, buf, ibuf):
    """q over the active occluders for one (particle, camera): the rectangle by the fast erf
    (the tail-accurate one when tab.opts[0]), plus the capsule's half-discs when tab.opts[1]."""
    if tab.opts[0] != 0:
        _q_row_rect(ex, ey, lo, hi, i, tab, half_d, out, o, add, buf, ibuf, TAIL_CLIP, True)
    else:
        _q_row_rect(ex, ey, lo, hi, i, tab, half_d, out, o, add, buf, ibuf, ERF_CLIP, False)
    if tab.opts[1] != 0:
        _q_row_ends(ex, ey, lo, hi, i, tab, half_d, out, o, buf, ibuf)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def _q_row_rect(ex, ey, lo, hi, i, tab, half_d, out, o, add, buf, ibuf, clip, tail):
    # No array views in here: each view costs reference-count traffic per call.
    iso_dmx, iso_dmy, iso_k = tab.iso_dmx, tab.iso_dmy, tab.iso_k
    gen_dmx, gen_dmy, gen_w0, gen_w1 = tab.gen_dmx, tab.gen_dmy, tab.gen_w0, tab.gen_w1
    vx, vy, lmin, lmaj, isd = tab.vx, tab.vy, tab.lmin, tab.lmaj, tab.isd
    n_iso = iso_k.shape[0]
    n_gen = isd.shape[0]
    if not add:
        for m in range(out.shape[1]):
            out[o, m] = 0.0
    # isotropic: across args k(D/2 ∓ b), along args k (a - lo) and k (hi - a)
    n = 0
    for m in range(n_iso):
        dx = iso_dmx[i, m]
        dy = iso_dmy[i, m]
        b = ex * dy - ey * dx
        a = ex * dx + ey * dy
        k = iso_k[m]
        al = a - lo
        ah = hi - a
        keep = (k * (abs(b) - half_d) < clip) and (k * al > -clip) and (k * ah > -clip)
        buf[0, n] = b
        buf[1, n] = al
        buf[2, n] = k
        buf[4, n] = ah
        ibuf[n] = m
        if keep:
            n += 1
    if tail:
        for j in range(n):
            k = buf[2, j]
            b = buf[0, j]
            fa = erf_pair_tail(k * (half_d - b), k * (half_d + b))
            buf[3, j] = 0.25 * fa * erf_pair_tail(k * buf[4, j], k * buf[1, j])
    else:
        for j in range(n):
            k = buf[2, j]
            b = buf[0, j]
            na, da = erf_sum_parts(k * (half_d - b), k * (half_d + b))
            nc, dc = erf_sum_parts(k * buf[4, j], k * buf[1, j])
            buf[3, j] = 0.25 * (na * nc) / (da * dc)
    for j in range(n):
        out[o, ibuf[j]] += buf[3, j]
    # general Σ: conditional along-ray mean e·adj(Σ)(μ-c) / Var b, screened without square roots
    n = 0
    c2 = 2.0 * clip * clip
    for m in range(n_gen):
        dx = gen_dmx[i, m]
        dy = gen_dmy[i, m]
        b = ex * dy - ey * dx
        e1 = ex * vx[m] + ey * vy[m]  # e·v
        e0 = ey * vx[m] - ex * vy[m]  # e·v⊥
        sbb = lmaj[m] * e0 * e0 + lmin[m] * e1 * e1
        ew = (e0 * gen_w0[i, m] + e1 * gen_w1[i, m]) * isd[m]  # = E sqrt(2 Var b)
        cw = hi * sbb * isd[m] - ew  # = (hi - E) sqrt(2 Var b) / sqrt(2 Var(a|b))
        ew = ew - lo * sbb * isd[m]  # = (E - lo) sqrt(2 Var b), likewise
        d = abs(b) - half_d
        lim = c2 * sbb
        keep = (d < 0.0 or d * d < lim) and (ew > 0.0 or ew * ew < lim)
        keep = keep and (cw > 0.0 or cw * cw < lim)
        buf[0, n] = b
        buf[1, n] = ew
        buf[2, n] = sbb
        buf[4, n] = cw
        ibuf[n] = m
        if keep:
            n += 1
    if tail:
        for j in range(n):
            k = 1.0 / math.sqrt(2.0 * buf[2, j])
            b = buf[0, j]
            fa = erf_pair_tail(k * (half_d - b), k * (half_d + b))
            buf[3, j] = 0.25 * fa * erf_pair_tail(k * buf[4, j], k * buf[1, j])
    else:
        for j in range(n):
            k = 1.0 / math.sqrt(2.0 * buf[2, j])
            b = buf[0, j]
            na, da = erf_sum_parts(k * (half_d - b), k * (half_d + b))
            nc, dc = erf_sum_parts(k * buf[4, j], k * buf[1, j])
            buf[3, j] = 0.25 * (na * nc) / (da * dc)
    for j in range(n):
        out[o, n_iso + ibuf[j]] += buf[3, j]


# --- q_s^m(x) for one camera, all active occluders and a block of particles --------------------
# The loops turned inside out: occluders outside, the block's particles inside, branch-free and
# contiguous (SIMD over particles). Each term is computed as in `_q_row_rect` (same expressions)
# and zeroed where that row's screen drops it or the ray is empty (`ok` false), so every q is bit
# for bit the row's: the screened terms are exactly 0 with either erf.


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def _q_block(ex, ey, lo, hi, ok, nb, i, tab, half_d, q, add, live, hint):
    """q[m, l] (add: q[m, l] += ...) of camera i for the block's rays l < nb (unit vector ex, ey,
    blockable span [lo, hi], ok: nonempty and wanted) and every active occluder m; the rectangle
    by the fast erf, or the tail-accurate one when tab.opts[0]; with tab.opts[1] plus the
    capsule's half-discs (`capsule_kernels._q_block_ends`), bit for bit `_q_row_fast`'s rows.
    live[m]: False when the screen dropped the whole block for m (its q are all 0).
    hint[m] (in and out): the rectangle of m was live in camera i's previous block. Then the
    block's terms are computed at once, screened in the same pass (a live pair mostly stays live
    from block to block: its screening pass would be spent work); otherwise the screening pass
    runs first and skips a dead block. Either way every q is the same, bit for bit."""
    if tab.opts[0] != 0:
        _q_block_rect(ex, ey, lo, hi, ok, nb, i, tab, half_d, q, add, live, hint, TAIL_CLIP, True)
    else:
        _q_block_rect(ex, ey, lo, hi, ok, nb, i, tab, half_d, q, add, live, hint, ERF_CLIP, False)
    if tab.opts[1] != 0:
        _q_block_ends(ex, ey, lo, hi, ok, nb, i, tab, half_d, q, live)


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def _keep_iso(exl, eyl, lo, hi, ok, dx, dy, k, half_d, clip):
    """`_q_row_rect`'s screen of an isotropic prior (keep: the term may not be 0) and the
    term's across offset b and along distances a - lo, hi - a."""
    b = exl * dy - eyl * dx
    a = exl * dx + eyl * dy
    al = a - lo
    ah = hi - a
    keep = ok & (k * (abs(b) - half_d) < clip) & (k * al > -clip) & (k * ah > -clip)
    return keep, b, al, ah


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def _keep_gen(exl, eyl, lo, hi, ok, dx, dy, w0, w1, vxg, vyg, lj, ln, sd, half_d, c2):
    """`_q_row_rect`'s screen of a general prior (True: the term may not be 0)."""
    b = exl * dy - eyl * dx
    e1 = exl * vxg + eyl * vyg
    e0 = eyl * vxg - exl * vyg
    sbb = lj * e0 * e0 + ln * e1 * e1
    ew = (e0 * w0 + e1 * w1) * sd
    cw = hi * sbb * sd - ew
    ew = ew - lo * sbb * sd
    d = abs(b) - half_d
    lim = c2 * sbb
    keep = ok & ((d < 0.0) | (d * d < lim)) & ((ew > 0.0) | (ew * ew < lim))
    return keep & ((cw > 0.0) | (cw * cw < lim))


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def _q_block_rect(ex, ey, lo, hi, ok, nb, i, tab, half_d, q, add, live, hint, clip, tail):
    iso_dmx, iso_dmy, iso_k = tab.iso_dmx, tab.iso_dmy, tab.iso_k
    gen_dmx, gen_dmy, gen_w0, gen_w1 = tab.gen_dmx, tab.gen_dmy, tab.gen_w0, tab.gen_w1
    vx, vy, lmin, lmaj, isd = tab.vx, tab.vy, tab.lmin, tab.lmaj, tab.isd
    sc = tab.scratch  # erf="tail": row 12 holds the block's terms of one occluder
    n_iso = iso_k.shape[0]
    c2 = 2.0 * clip * clip
    for m in range(n_iso):
        dx = iso_dmx[i, m]
        dy = iso_dmy[i, m]
        k = iso_k[m]
        if not hint[m]:  # dead in the previous block: screen first, skip a dead block
            cnt = 0
            for l in range(nb):  # noqa: E741
                cnt += _keep_iso(ex[l], ey[l], lo[l], hi[l], ok[l], dx, dy, k, half_d, clip)[0]
            live[m] = cnt > 0
            hint[m] = cnt > 0
            if cnt == 0:  # the whole block screened out: q = 0 (nothing to add)
                if not add:
                    for l in range(nb):  # noqa: E741
                        q[m, l] = 0.0
                continue
        cnt = 0
        for l in range(nb):  # noqa: E741
            keep, b, al, ah = _keep_iso(ex[l], ey[l], lo[l], hi[l], ok[l], dx, dy, k, half_d, clip)
            cnt += keep
            if tail:  # stored, then added below: as the rows (no fused multiply-add)
                fa = erf_pair_tail(k * (half_d - b), k * (half_d + b))
                sc[12, l] = 0.25 * fa * erf_pair_tail(k * ah, k * al) if keep else 0.0
            else:
                na, da = erf_sum_parts(k * (half_d - b), k * (half_d + b))
                nc, dc = erf_sum_parts(k * ah, k * al)
                v = 0.25 * (na * nc) / (da * dc)
                prev = q[m, l] if add else 0.0
                q[m, l] = prev + (v if keep else 0.0)
        live[m] = cnt > 0  # a dead block computed at once adds exact zeros: q as if skipped
        hint[m] = cnt > 0
        if tail:
            for l in range(nb):  # noqa: E741
                prev = q[m, l] if add else 0.0
                q[m, l] = prev + sc[12, l]
    for g in range(isd.shape[0]):
        m = n_iso + g
        dx = gen_dmx[i, g]
        dy = gen_dmy[i, g]
        w0 = gen_w0[i, g]
        w1 = gen_w1[i, g]
        vxg = vx[g]
        vyg = vy[g]
        lj = lmaj[g]
        ln = lmin[g]
        sd = isd[g]
        if not hint[m]:
            cnt = 0
            for l in range(nb):  # noqa: E741
                cnt += _keep_gen(ex[l], ey[l], lo[l], hi[l], ok[l], dx, dy, w0, w1, vxg, vyg, lj,
                                 ln, sd, half_d, c2)  # fmt: skip
            live[m] = cnt > 0
            hint[m] = cnt > 0
            if cnt == 0:
                if not add:
                    for l in range(nb):  # noqa: E741
                        q[m, l] = 0.0
                continue
        cnt = 0
        for l in range(nb):  # noqa: E741
            exl = ex[l]
            eyl = ey[l]
            b = exl * dy - eyl * dx
            e1 = exl * vxg + eyl * vyg
            e0 = eyl * vxg - exl * vyg
            sbb = lj * e0 * e0 + ln * e1 * e1
            ew = (e0 * w0 + e1 * w1) * sd
            cw = hi[l] * sbb * sd - ew
            ew = ew - lo[l] * sbb * sd
            d = abs(b) - half_d
            lim = c2 * sbb
            keep = ok[l] & ((d < 0.0) | (d * d < lim)) & ((ew > 0.0) | (ew * ew < lim))
            keep = keep & ((cw > 0.0) | (cw * cw < lim))
            cnt += keep
            k = 1.0 / math.sqrt(2.0 * sbb)
            if tail:  # stored, then added below: as the rows (no fused multiply-add)
                fa = erf_pair_tail(k * (half_d - b), k * (half_d + b))
                sc[12, l] = 0.25 * fa * erf_pair_tail(k * cw, k * ew) if keep else 0.0
            else:
                na, da = erf_sum_parts(k * (half_d - b), k * (half_d + b))
                nc, dc = erf_sum_parts(k * cw, k * ew)
                v = 0.25 * (na * nc) / (da * dc)
                prev = q[m, l] if add else 0.0
                q[m, l] = prev + (v if keep else 0.0)
        live[m] = cnt > 0
        hint[m] = cnt > 0
        if tail:
            for l in range(nb):  # noqa: E741
                prev = q[m, l] if add else 0.0
                q[m, l] = prev + sc[12, l]


@njit(cache=True, error_model="numpy")
def _q_row_exact(ex, ey, lo, hi, i, tab, half_d, out, o, add):
    """Every term with math.erf, general formula (isotropic priors included)."""
    iso_dmx, iso_dmy, iso_k = tab.iso_dmx, tab.iso_dmy, tab.iso_k
    gen_dmx, gen_dmy, gen_w0, gen_w1 = tab.gen_dmx, tab.gen_dmy, tab.gen_w0, tab.gen_w1
    vx, vy, lmin, lmaj, isd = tab.vx, tab.vy, tab.lmin, tab.lmaj, tab.isd
    n_iso = iso_k.shape[0]
    if not add:
        for m in range(out.shape[1]):
            out[o, m] = 0.0
    for m in range(n_iso):
        b = ex * iso_dmy[i, m] - ey * iso_dmx[i, m]
        a = ex * iso_dmx[i, m] + ey * iso_dmy[i, m]
        k = iso_k[m]
        across = math.erf(k * (half_d - b)) + math.erf(k * (half_d + b))
        along = math.erf(k * (hi - a)) + math.erf(k * (a - lo))
        out[o, m] += 0.25 * across * along
    for m in range(isd.shape[0]):
        b = ex * gen_dmy[i, m] - ey * gen_dmx[i, m]
        e1 = ex * vx[m] + ey * vy[m]
        e0 = ey * vx[m] - ex * vy[m]
        sbb = lmaj[m] * e0 * e0 + lmin[m] * e1 * e1
        k = 1.0 / math.sqrt(2.0 * sbb)
        e_ = (e0 * gen_w0[i, m] + e1 * gen_w1[i, m]) * isd[m] * k  # E[a|b=0] / sqrt(2 Var(a|b))
        c_ = hi * sbb * isd[m] * k - e_
        across = math.erf(k * (half_d - b)) + math.erf(k * (half_d + b))
        along = math.erf(c_) + math.erf(e_ - lo * sbb * isd[m] * k)
        out[o, n_iso + m] += 0.25 * across * along
    if tab.opts[1] != 0:
        buf = np.empty((5, n_iso + isd.shape[0]))
        ibuf = np.empty(n_iso + isd.shape[0], dtype=np.int64)
        _q_row_ends(ex, ey, lo, hi, i, tab, half_d, out, o, buf, ibuf)


# --- Prior tables -----------------------------------------------------------------------------


@njit(cache=True)
def prior_tables(cams, means, lam, major, iso, active, tail=False, capsule=False):
    """Tables of the active occluders for the q rows: isotropic ones first, then general ones;
    `tail`: the rectangle by the tail-accurate erf; `capsule`: q over the capsule (opts).

    Returns (tables, order): `PriorTables` of the Ai isotropic and Ag general priors, and order
    (Ai + Ag,) = the occluder index of each row position."""
    n = cams.shape[0]
    n_iso = 0
    for j in range(active.shape[0]):
        if iso[active[j]]:
            n_iso += 1
    n_gen = active.shape[0] - n_iso
    order = np.empty(active.shape[0], dtype=np.int64)
    a = 0
    g = n_iso
    for j in range(active.shape[0]):
        m = active[j]
        if iso[m]:
            order[a] = m
            a += 1
        else:
            order[g] = m
            g += 1
    iso_dmx = np.empty((n, n_iso))
    iso_dmy = np.empty((n, n_iso))
    iso_k = np.empty(n_iso)
    gen_dmx = np.empty((n, n_gen))
    gen_dmy = np.empty((n, n_gen))
    gen_w0 = np.empty((n, n_gen))
    gen_w1 = np.empty((n, n_gen))
    vx = np.empty(n_gen)
    vy = np.empty(n_gen)
    lmin = np.empty(n_gen)
    lmaj = np.empty(n_gen)
    isd = np.empty(n_gen)
    for j in range(n_iso):
        iso_k[j] = 1.0 / math.sqrt(2.0 * lam[order[j], 1])
    for j in range(n_gen):
        m = order[n_iso + j]
        vx[j] = major[m, 0]
        vy[j] = major[m, 1]
        lmin[j] = lam[m, 0]
        lmaj[j] = lam[m, 1]
        isd[j] = 1.0 / math.sqrt(lam[m, 0] * lam[m, 1])
    for i in range(n):
        for j in range(n_iso):
            m = order[j]
            iso_dmx[i, j] = means[m, 0] - cams[i, CX]
            iso_dmy[i, j] = means[m, 1] - cams[i, CY]
        for j in range(n_gen):
            m = order[n_iso + j]
            dx = means[m, 0] - cams[i, CX]
            dy = means[m, 1] - cams[i, CY]
            gen_dmx[i, j] = dx
            gen_dmy[i, j] = dy
            gen_w0[i, j] = lmaj[j] * (vx[j] * dy - vy[j] * dx)  # λ_maj v⊥·w
            gen_w1[i, j] = lmin[j] * (vx[j] * dx + vy[j] * dy)  # λ_min v·w
    opts = np.zeros(2, dtype=np.int64)
    opts[0] = 1 if tail else 0
    opts[1] = 1 if capsule else 0
    na = max(2 * active.shape[0], CAPSULE_BLOCK_MAX) if (capsule or tail) else 0
    tables = PriorTables(
        iso_dmx,
        iso_dmy,
        iso_k,
        gen_dmx,
        gen_dmy,
        gen_w0,
        gen_w1,
        vx,
        vy,
        lmin,
        lmaj,
        isd,
        opts,
        np.empty((14, na)),
        np.empty(na, dtype=np.int64),
    )
    return tables, order


# --- The public q_s^m(x) array (no skipping) --------------------------------------------------


@njit(cache=True, error_model="numpy")
def occlusion_probability_all(points, cams, tables, order, k_total, half_d, exact):
    """(L, N, K) q_s^m(x) for every particle, camera and occluder (the particle at a camera: 0)."""
    n_p = points.shape[0]
    n = cams.shape[0]
    a = order.shape[0]
    out = np.zeros((n_p, n, k_total))
    row = np.empty((1, a))
    buf = np.empty((5, max(a, 1)))
    ibuf = np.empty(a, dtype=np.int64)
    for l in range(n_p):  # noqa: E741
        for i in range(n):
            rx = points[l, 0] - cams[i, CX]
            ry = points[l, 1] - cams[i, CY]
            r = math.hypot(rx, ry)
            lo, hi = cams[i, TLO] * r, cams[i, THI] * r
            if r == 0.0 or lo >= hi:
                continue
            if exact:
                _q_row_exact(rx / r, ry / r, lo, hi, i, tables, half_d, row, 0, False)
            else:
                _q_row_fast(rx / r, ry / r, lo, hi, i, tables, half_d, row, 0, False, buf, ibuf)
            for j in range(a):
                out[l, i, order[j]] = row[0, j]
    return out
