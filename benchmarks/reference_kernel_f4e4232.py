"""A frozen copy of the Gaussian-prior pattern kernel as it was at f4e4232 (code of commit 9dbfaf1,
which only moved it), to time today's code against in the same run (benchmarks/bench_tracker.py,
benchmarks/bench_many_cameras.py) and to check that the new kernel is bit for bit the old one at or
below the exact threshold (tests/test_pattern_scaling.py). Not part of the package; never edit it.

Contents: the fast erf (A&S 7.1.28), the q rows and prior tables of eq. 4, `active_occluders`
(whole-cloud culling) and `log_pattern_gaussian` (eq. 6's subset sum, exponential in the cameras
that miss), unchanged but for this docstring and `cache=False` (a frozen copy needs no cache).
"""

# ruff: noqa
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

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


@njit(cache=False, inline="always", fastmath=FASTMATH, error_model="numpy")
def _p16(x):
    """(1 + a1|x| + ... + a6|x|^6)^16 of A&S 7.1.28, |x| clipped at ERF_CLIP."""
    ax = min(abs(x), ERF_CLIP)
    p = 1.0 + ax * (_A1 + ax * (_A2 + ax * (_A3 + ax * (_A4 + ax * (_A5 + ax * _A6)))))
    p = p * p
    p = p * p
    p = p * p
    return p * p


@njit(cache=False, inline="always")
def _sign(x):
    return 1.0 if x >= 0.0 else -1.0


@njit(cache=False, inline="always", fastmath=FASTMATH, error_model="numpy")
def erf_fast(x):
    """erf(x) to 3e-7 (A&S 7.1.28, clipped at |x| = 4), vectorisable: no exp, one division."""
    return _sign(x) * (1.0 - 1.0 / _p16(x))


@njit(cache=False, inline="always", fastmath=FASTMATH, error_model="numpy")
def erf_sum_parts(x, y):
    """erf_fast(x) + erf_fast(y) = num / den, without a division (cancellation-safe order)."""
    px = _p16(x)
    py = _p16(y)
    sx = _sign(x)
    sy = _sign(y)
    den = px * py
    return (sx + sy) * den - sx * py - sy * px, den


# Camera table columns (one row per camera): see `camera_table` in occplan.tracking.likelihood.
# TLO, THI: the part [t_lo, t_hi] of each sight line c + t (x - c) the people can block (issue 13).
CX, CY, COS, SIN, FOCAL, SPOS, STHETA, SREAD, PDET, TLO, THI = range(11)


class PriorTables(NamedTuple):
    """The active occluder priors as the q rows read them (`prior_tables`): isotropic priors
    (Σ = σ² I) first, then general ones. Per camera i and prior m: μ_m - c_i (`*_dmx`, `*_dmy`,
    (N, A)); general priors also adj(Σ_m)(μ_m - c_i) in the eigenframe, λ_maj v⊥·w (`gen_w0`)
    and λ_min v·w (`gen_w1`), w = μ_m - c_i; per prior the major axis v (`vx`, `vy`), the
    eigenvalues (`lmin`, `lmaj`) and 1/sqrt(det Σ) (`isd`); isotropic ones k = 1/sqrt(2 σ²)."""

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


# --- q_s^m(x) for one (particle, camera) pair and all (active) occluders ----------------------
# The fast row first screens, branch-free, the terms that are exactly 0 with erf_fast (across
# factor: both arguments beyond ±ERF_CLIP with opposite signs; along factor: the conditional mean
# more than ERF_CLIP standard deviations before lo or beyond hi), copies the others into contiguous
# buffers and evaluates those in a vectorised loop: the same result as evaluating every term.
# Isotropic priors (Σ = σ² I, the Kalman filter's) need no square root per term.


@njit(cache=False, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def _q_row_fast(ex, ey, lo, hi, i, tab, half_d, out, o, add, buf, ibuf):
    # No array views in here: each view costs reference-count traffic per call.
    iso_dmx, iso_dmy, iso_k = tab.iso_dmx, tab.iso_dmy, tab.iso_k
    gen_dmx, gen_dmy, gen_w0, gen_w1 = tab.gen_dmx, tab.gen_dmy, tab.gen_w0, tab.gen_w1
    vx, vy, lmin, lmaj, isd = tab.vx, tab.vy, tab.lmin, tab.lmaj, tab.isd
    n_iso = iso_k.shape[0]
    n_gen = isd.shape[0]
    if not add:
        for m in range(out.shape[1]):
            out[o, m] = 0.0
    clip = ERF_CLIP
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
    for j in range(n):
        k = 1.0 / math.sqrt(2.0 * buf[2, j])
        b = buf[0, j]
        na, da = erf_sum_parts(k * (half_d - b), k * (half_d + b))
        nc, dc = erf_sum_parts(k * buf[4, j], k * buf[1, j])
        buf[3, j] = 0.25 * (na * nc) / (da * dc)
    for j in range(n):
        out[o, n_iso + ibuf[j]] += buf[3, j]


@njit(cache=False, error_model="numpy", _nrt=False)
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


# --- Prior tables -----------------------------------------------------------------------------


@njit(cache=False)
def prior_tables(cams, means, lam, major, iso, active):
    """Tables of the active occluders for the q rows: isotropic ones first, then general ones.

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
    tables = PriorTables(
        iso_dmx, iso_dmy, iso_k, gen_dmx, gen_dmy, gen_w0, gen_w1, vx, vy, lmin, lmaj, isd
    )
    return tables, order


@njit(cache=False)
def log_detect_seen(seen, cams):
    """Σ_{i∈O} log p_i: the detection probabilities of the cameras that see the object."""
    out = 0.0
    for i in range(cams.shape[0]):
        if seen[i]:
            out += math.log(cams[i, PDET]) if cams[i, PDET] > 0.0 else -np.inf
    return out


@njit(cache=False)
def _point_segment_distance(px, py, ax, ay, bx, by, lo=0.0, hi=1.0):
    """Distance from p to the part a + t (b - a), t in [lo, hi], of the segment (the world's rule)."""
    vx, vy = bx - ax, by - ay
    wx, wy = px - ax, py - ay
    vv = vx * vx + vy * vy
    t = lo
    if vv > 0.0:
        t = min(max((wx * vx + wy * vy) / vv, lo), hi)
    dx, dy = wx - t * vx, wy - t * vy
    return math.sqrt(dx * dx + dy * dy)


@njit(cache=False)
def active_occluders(points, visible, cams, means, sig_maj, sqrt_alpha, half_d, zcut):
    """Indices of the occluders whose prior can reach a line of sight from some camera to some
    particle it sees (the others give q < 1e-16 everywhere; see the module docstring)."""
    n_p = points.shape[0]
    n = cams.shape[0]
    k = means.shape[0]
    keep = np.zeros(k, dtype=np.bool_)
    for i in range(n):
        cx, cy, c, s = cams[i, CX], cams[i, CY], cams[i, COS], cams[i, SIN]
        lo = np.inf
        hi = -np.inf
        rmax2 = 0.0
        for l in range(n_p):  # noqa: E741
            if not visible[l, i]:
                continue
            rx = points[l, 0] - cx
            ry = points[l, 1] - cy
            d = c * rx + s * ry
            h = -s * rx + c * ry
            if d <= 0.0:  # cannot happen for a visible point; be safe: no skipping for this camera
                lo, hi = -np.inf, np.inf
                rmax2 = np.inf
                break
            slope = h / d
            lo = min(lo, slope)
            hi = max(hi, slope)
            rmax2 = max(rmax2, rx * rx + ry * ry)
        if lo > hi:  # the camera sees no particle
            continue
        if not (np.isfinite(lo) and np.isfinite(hi) and np.isfinite(rmax2)):
            keep[:] = True
            break
        rmax = math.sqrt(rmax2)
        phi_lo = math.atan(lo)
        phi_hi = math.atan(hi)
        # the wedge's boundary rays, in room coordinates
        alo = c * math.cos(phi_lo) - s * math.sin(phi_lo)
        blo = s * math.cos(phi_lo) + c * math.sin(phi_lo)
        ahi = c * math.cos(phi_hi) - s * math.sin(phi_hi)
        bhi = s * math.cos(phi_hi) + c * math.sin(phi_hi)
        for m in range(k):
            if keep[m]:
                continue
            rx = means[m, 0] - cx
            ry = means[m, 1] - cy
            d = c * rx + s * ry
            h = -s * rx + c * ry
            rho = math.sqrt(rx * rx + ry * ry)
            ang = math.atan2(h, d)
            if phi_lo <= ang <= phi_hi:
                dist = max(0.0, rho - rmax)
            else:
                d1 = _point_segment_distance(rx, ry, 0.0, 0.0, rmax * alo, rmax * blo)
                d2 = _point_segment_distance(rx, ry, 0.0, 0.0, rmax * ahi, rmax * bhi)
                dist = min(d1, d2)
            zs = zcut * sig_maj[m]
            reach = math.sqrt((half_d * sqrt_alpha[m] + zs) ** 2 + zs * zs)
            if dist < reach:
                keep[m] = True
    return np.nonzero(keep)[0]


# --- log p(η | x): Gaussian priors (eqs. 4-6 with the partitioning of 4.3 and p_detect) -------


@njit(cache=False, error_model="numpy")
def log_pattern_gaussian(points, visible, seen, cams, tables, half_d, exact, out):
    """log p(η | x) for every particle with Gaussian occluder priors.

    p(η | x) = Π_{i∈O} p_i Σ_{T⊆Z'} (-1)^|T| Π_{j∈T} p_j p^mv_{O∪T}(x), where O are the cameras
    that see the object, Z' those that do not but whose visibility region contains x, p_i the
    detection probabilities and p^mv_S(x) = Π_m max(0, 1 - Σ_{s∈S} q_s^m(x)) (eq. 5). With every
    p_i = 1 this is the recursion of eq. 6. p = 0 (log -inf) when a camera of O cannot see x.
    Occluders are grouped by the unseen cameras their q touches (below); only those touching two or
    more need the subset sums acc_T = acc_{T minus its lowest camera} + q_lowest."""
    a = tables.iso_k.shape[0] + tables.isd.shape[0]
    n_p = points.shape[0]
    n = cams.shape[0]
    zlist = np.empty(n, dtype=np.int64)
    nz_max = 0
    for l in range(n_p):  # noqa: E741
        nz = 0
        for i in range(n):
            if (not seen[i]) and visible[l, i]:
                nz += 1
        nz_max = max(nz_max, nz)
    acc = np.empty((1 << nz_max, a))
    coef = np.empty(1 << nz_max)
    gin = np.empty(1 << nz_max)
    gout = np.empty(1 << nz_max)
    g0 = np.empty(max(nz_max, 1))
    g1 = np.empty(max(nz_max, 1))
    qz = np.empty((max(nz_max, 1), a))
    buf = np.empty((5, a))
    ibuf = np.empty(a, dtype=np.int64)
    sidx = np.empty(a, dtype=np.int64)
    base2 = np.empty((1, a))
    log_pdet_o = log_detect_seen(seen, cams)
    for l in range(n_p):  # noqa: E741
        x = points[l, 0]
        y = points[l, 1]
        ok = True
        nz = 0
        for i in range(n):
            if seen[i]:
                if not visible[l, i]:
                    ok = False
                    break
            elif visible[l, i]:
                zlist[nz] = i
                nz += 1
        if not ok:
            out[l] = -np.inf
            continue
        for m in range(a):
            base2[0, m] = 0.0
        for i in range(n):
            if not seen[i]:
                continue
            rx = x - cams[i, CX]
            ry = y - cams[i, CY]
            r = math.hypot(rx, ry)  # no underflow for x within 1e-154 of the camera
            lo, hi = cams[i, TLO] * r, cams[i, THI] * r
            if r == 0.0 or lo >= hi:
                continue  # x at the camera, or the sight line above the people: q = 0
            if exact:
                _q_row_exact(rx / r, ry / r, lo, hi, i, tables, half_d, base2, 0, True)
            else:
                _q_row_fast(rx / r, ry / r, lo, hi, i, tables, half_d, base2, 0, True, buf, ibuf)
        for j in range(nz):
            i = zlist[j]
            rx = x - cams[i, CX]
            ry = y - cams[i, CY]
            r = math.hypot(rx, ry)
            lo, hi = cams[i, TLO] * r, cams[i, THI] * r
            if r == 0.0 or lo >= hi:
                for m in range(a):
                    qz[j, m] = 0.0
                continue
            if exact:
                _q_row_exact(rx / r, ry / r, lo, hi, i, tables, half_d, qz, j, False)
            else:
                _q_row_fast(rx / r, ry / r, lo, hi, i, tables, half_d, qz, j, False, buf, ibuf)
        # Group the occluders by the unseen cameras their q touches. Untouched: the same factor
        # for every subset T. Touching one camera j: factor (1 - base) when j is not in T and
        # (1 - base - q_j) when it is, so their product over T is Π_j (g1_j if j in T else g0_j).
        # Only occluders touching two or more unseen cameras need the explicit subset sums. With
        # none of those, Σ_T (-1)^|T| Π_{j∈T} p_j Π_j g = Π_j (g0_j - p_j g1_j).
        nm = 0
        common = 1.0
        for j in range(nz):
            g0[j] = 1.0
            g1[j] = 1.0
        for m in range(a):
            cnt = 0
            last = 0
            for j in range(nz):
                if qz[j, m] != 0.0:
                    cnt += 1
                    last = j
            f0 = max(1.0 - base2[0, m], 0.0)
            if cnt == 0:
                common *= f0
            elif cnt == 1:
                g0[last] *= f0
                g1[last] *= max(1.0 - base2[0, m] - qz[last, m], 0.0)
            else:
                sidx[nm] = m
                nm += 1
        total = 0.0
        if common > 0.0 and nm == 0:
            total = 1.0
            for j in range(nz):
                total *= g0[j] - cams[zlist[j], PDET] * g1[j]
        elif common > 0.0:
            coef[0] = 1.0
            gin[0] = 1.0  # Π_{j∈T} g1_j
            gout[0] = 1.0  # Π_{j∈T} g0_j
            total = 1.0
            for jj in range(nm):
                v = base2[0, sidx[jj]]
                acc[0, jj] = v
                total *= max(1.0 - v, 0.0)
            full = (1 << nz) - 1
            for t in range(1, 1 << nz):
                prev = t & (t - 1)
                low = 0
                while not (t >> low) & 1:
                    low += 1
                coef[t] = -coef[prev] * cams[zlist[low], PDET]
                gin[t] = gin[prev] * g1[low]
                gout[t] = gout[prev] * g0[low]
            total *= gout[full]
            for t in range(1, 1 << nz):
                prev = t & (t - 1)
                low = 0
                while not (t >> low) & 1:
                    low += 1
                prod = gin[t] * gout[full ^ t]
                for jj in range(nm):
                    v = acc[prev, jj] + qz[low, sidx[jj]]
                    acc[t, jj] = v
                    prod *= max(1.0 - v, 0.0)
                total += coef[t] * prod
        total *= common
        out[l] = math.log(total) + log_pdet_o if total > 0.0 else -np.inf


def log_likelihood_pattern(
    points,
    visible,
    seen,
    cams,
    means,
    lam,
    major,
    iso,
    sig_maj,
    sqrt_alpha,
    half_d,
    zcut,
    exact=False,
):
    """Today's GaussianOccluders.log_pattern: cull, build the tables, run the kernel."""
    active = (
        np.arange(means.shape[0])
        if zcut is None
        else active_occluders(points, visible, cams, means, sig_maj, sqrt_alpha, half_d, zcut)
    )
    tables, _ = prior_tables(cams, means, lam, major, iso, np.ascontiguousarray(active))
    out = np.empty(points.shape[0])
    log_pattern_gaussian(points, visible, seen, cams, tables, half_d, exact, out)
    return out
