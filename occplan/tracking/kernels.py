"""Compiled kernels of the tracker's likelihood (paper eqs. 3-6 and 4.3), numba with cache=True.

The readable statement of the model is in `occplan.tracking.likelihood`; this module is its fast
form. The NumPy reference (tests/reference_likelihood.py, the paper's eigen form of eq. 4) must
agree with these kernels to 1e-9 relative.

q_s^m(x) without a per-term eigen-decomposition. Put the camera at the origin, let e be the unit
vector of the ray to the particle (length R) and e⊥ = (-e_y, e_x). Along/across coordinates of the
occluder, a = e·x_m and b = e⊥·x_m, are jointly Gaussian. Eq. 4 (the paper's step (b), small D) is

    q = P(|b| <= D/2) · P(lo <= a <= hi | b = 0),   [lo, hi] = [t_lo R, t_hi R],

[t_lo, t_hi] the part of the sight line the people can block (issue 13; [0, 1] in 2-D, the TLO and
THI columns), with Var b = e⊥ᵀΣe⊥, E[a | b = 0] = eᵀ adj(Σ) μ / e⊥ᵀΣe⊥ and Var(a | b = 0) =
det Σ / e⊥ᵀΣe⊥ (for 2x2, eᵀ adj(Σ) e = e⊥ᵀ Σ e⊥): the paper's σ_m², α, v1, v2 and φ in Σ's
eigenframe. Both come from the eigenpairs (λ_min, λ_maj; major axis v, minor v⊥): with e_maj = e·v,
e_min = e·v⊥, Var b = λ_maj e_min² + λ_min e_maj², eᵀ adj(Σ) w = λ_maj e_min (v⊥·w) + λ_min e_maj
(v·w). Summed from Σ's entries, Var b of a nearly rank-1 prior seen along its major axis cancels to
the entries' round-off (~1e-16 λ_maj), far above λ_min, and goes negative (issue 12: q NaN). Per
term: one square root, one division, four erfs, in a branch-free loop LLVM vectorises.

erf. The fast rows use `occplan.tracking.erf.erf_fast` (A&S 7.1.28, error <= 3e-7, vectorisable);
`exact=True` uses math.erf. Skipping. Per camera, the wedge of rays from the camera to the particles
it sees is bounded (bearing interval, maximum range); an occluder whose prior mean is farther from
it than sqrt((D/2 sqrt(α) + z σ_maj)² + (z σ_maj)²), z = `ZCUT` = 8.5, contributes q < 1e-16 (both
factors' Gaussian tails, docs/tracker.md) and is dropped for the whole cloud.
"""

from __future__ import annotations

import math

import numpy as np

from occplan.compiled import njit
from occplan.tracking.capsule_kernels import capsule_overlap, capsule_overlap_block
from occplan.tracking.occlusion_kernels import (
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
    PriorTables,
    _q_block,
    _q_row_exact,
    _q_row_fast,
    occlusion_probability_all,
    prior_tables,
)
from occplan.tracking.pattern_kernels import (
    NU_BLOCK,
    NZ_EXACT,
    _pattern_block,
    _pattern_total,
    pattern_work,
)

__all__ = [
    "CX",
    "CY",
    "COS",
    "SIN",
    "FOCAL",
    "SPOS",
    "STHETA",
    "SREAD",
    "PDET",
    "TLO",
    "THI",
    "LOG_2PI",
    "NZ_EXACT",
    "ZCUT",
    "PriorTables",
    "active_occluders",
    "log_detect_seen",
    "log_measurement",
    "log_pattern_gaussian",
    "log_pattern_none",
    "log_pattern_perfect",
    "occlusion_probability_all",
    "prior_tables",
]

ZCUT = 8.5  # Gaussian tail of a skipped occluder: Φ̄(8.5) ≈ 1e-17
# Particles per block of the q rows turned inside out (`_q_block`): SIMD over particles, the
# block's q tables in cache (N = 32, K = 57: 32 x 57 x 64 x 8 bytes = 0.9 MB).
BLOCK = 64
LOG_2PI = math.log(2.0 * math.pi)


@njit(cache=True)
def log_detect_seen(seen, cams):
    """Σ_{i∈O} log p_i: the detection probabilities of the cameras that see the object."""
    out = 0.0
    for i in range(cams.shape[0]):
        if seen[i]:
            out += math.log(cams[i, PDET]) if cams[i, PDET] > 0.0 else -np.inf
    return out


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True, error_model="numpy")
def log_pattern_gaussian(points, visible, seen, cams, tables, half_d, exact, out):
    """log p(η | x) for every particle with Gaussian occluder priors.

    p(η | x) = Π_{i∈O} p_i Σ_{T⊆Z'} (-1)^|T| Π_{j∈T} p_j p^mv_{O∪T}(x), where O are the cameras
    that see the object, Z' those that do not but whose visibility region contains x, p_i the
    detection probabilities and p^mv_S(x) = Π_m max(0, 1 - Σ_{s∈S} q_s^m(x)) (eq. 5). With every
    p_i = 1 this is the recursion of eq. 6. p = 0 (log -inf) when a camera of O cannot see x.
    The q come per camera for a block of BLOCK particles (`_q_block`, SIMD over particles; the
    capsule's (d) by `capsule_overlap_block`); `exact` per (particle, camera) row. Then eq. 6."""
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
    nz_cap = min(nz_max, NZ_EXACT)  # subset tables only up to the exact threshold
    acc = np.empty((1 << nz_cap, a))
    coef = np.empty(1 << nz_cap)
    gin = np.empty(1 << nz_cap)
    gout = np.empty(1 << nz_cap)
    g0 = np.empty(max(nz_max, 1))
    g1 = np.empty(max(nz_max, 1))
    qz = np.empty((max(nz_max, 1), a))
    buf = np.empty((5, a))
    ibuf = np.empty(a, dtype=np.int64)
    sidx = np.empty(a, dtype=np.int64)
    base2 = np.empty((1, a))
    lam = np.empty(a)
    pb = np.empty(a)  # the capsule's disc B(x, D/2) (occlusion_kernels.capsule_overlap)
    log_pdet_o = log_detect_seen(seen, cams)
    blocked = not exact
    nblk = BLOCK if blocked else 1
    slot = np.full(n, -1, dtype=np.int64)  # unseen camera i -> its block of qu
    nu = 0
    for i in range(n):
        if not seen[i]:
            slot[i] = nu
            nu += 1
    rex = np.zeros((n, nblk))
    rey = np.zeros((n, nblk))
    rlo = np.zeros((n, nblk))
    rhi = np.zeros((n, nblk))
    rok = np.zeros((n, nblk), dtype=np.bool_)
    qb = np.zeros((a, nblk))  # Σ over the seen cameras of q, per particle of the block
    qu = np.zeros((max(nu, 1), a, nblk))  # q of each unseen camera
    # eq. 6 for the whole block (`_pattern_block`): the subset sum for few unseen cameras, ADF for
    # many; in between (no particle can need ADF) the per-particle subset sum
    by_block = blocked and (nu <= NU_BLOCK or nu > NZ_EXACT)
    work = pattern_work(nu if by_block else 0, a, nblk)
    need = np.zeros(nblk, dtype=np.bool_)  # the particles that need the per-particle subset sum
    zm = np.zeros((max(nu, 1), nblk), dtype=np.bool_)
    pu = np.zeros(max(nu, 1))
    tblk = np.zeros(nblk)
    pok = np.zeros(nblk, dtype=np.bool_)
    xb = np.zeros(nblk)  # the capsule's addend to eq. 6 per particle (capsule_overlap_block)
    live = np.zeros((max(nu, 1), a), dtype=np.bool_)  # unseen camera j's q of m not all 0
    live_o = np.zeros(a, dtype=np.bool_)
    hint = np.zeros((n, a), dtype=np.bool_)  # camera i's rectangle of m live in its last block
    for i in range(n):
        if not seen[i]:
            pu[slot[i]] = cams[i, PDET]
    for l0 in range(0, n_p, nblk):
        nb = min(nblk, n_p - l0)
        if blocked:
            for u in range(nb):  # the particles consistent with O: the others need no q
                pok[u] = True
                for i in range(n):
                    if seen[i] and not visible[l0 + u, i]:
                        pok[u] = False
            for i in range(n):
                for u in range(nb):
                    rx = points[l0 + u, 0] - cams[i, CX]
                    ry = points[l0 + u, 1] - cams[i, CY]
                    r = math.hypot(rx, ry)  # no underflow for x within 1e-154 of the camera
                    lo, hi = cams[i, TLO] * r, cams[i, THI] * r
                    good = not (r == 0.0 or lo >= hi)  # else: at the camera, or above people
                    want = pok[u] and (seen[i] or visible[l0 + u, i])
                    rok[i, u] = good and want
                    rex[i, u] = rx / r if good else 0.0
                    rey[i, u] = ry / r if good else 0.0
                    rlo[i, u] = lo
                    rhi[i, u] = hi
            for m in range(a):
                for u in range(nb):
                    qb[m, u] = 0.0
            for i in range(n):
                if seen[i]:
                    q, add, lv = qb, True, live_o
                else:
                    q, add, lv = qu[slot[i]], False, live[slot[i]]
                _q_block(rex[i], rey[i], rlo[i], rhi[i], rok[i], nb, i, tables, half_d, q, add, lv,
                         hint[i])  # fmt: skip
            if tables.opts[1] != 0:
                capsule_overlap_block(points, l0, nb, seen, cams, tables, half_d, qb, qu, xb)
            if by_block:
                for i in range(n):
                    if not seen[i]:
                        for u in range(nb):
                            zm[slot[i], u] = visible[l0 + u, i]
                _pattern_block(nb, nu, zm, pu, qb, qu, live, work, tblk, need)
        for u in range(nb):
            l = l0 + u  # noqa: E741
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
            if by_block and not need[u]:
                total = tblk[u] + xb[u]
                out[l] = math.log(total) + log_pdet_o if total > 0.0 else -np.inf
                continue
            if blocked:
                for m in range(a):
                    base2[0, m] = qb[m, u]
                for j in range(nz):
                    s = slot[zlist[j]]
                    for m in range(a):
                        qz[j, m] = qu[s, m, u]
            else:
                _q_rows(points[l, 0], points[l, 1], seen, zlist, nz, cams, tables, half_d, exact,
                        base2, qz, buf, ibuf)  # fmt: skip
            extra = xb[u]
            if tables.opts[1] != 0 and not blocked:  # erf="exact": per particle
                extra = capsule_overlap(
                    points[l, 0], points[l, 1], seen, cams, tables, half_d, base2, qz, nz, pb
                )
            total = _pattern_total(nz, zlist, base2, qz, g0, g1, sidx, acc, coef, gin, gout,
                                   lam, cams)  # fmt: skip
            total = total + extra
            out[l] = math.log(total) + log_pdet_o if total > 0.0 else -np.inf


@njit(cache=True, error_model="numpy")
def _q_rows(x, y, seen, zlist, nz, cams, tables, half_d, exact, base2, qz, buf, ibuf):
    """One particle's q by rows: Σ over the seen cameras into base2[0], each unseen camera of
    zlist into qz[j] (the capsule's and `exact`'s path)."""
    a = base2.shape[1]
    for m in range(a):
        base2[0, m] = 0.0
    for i in range(cams.shape[0]):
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


# --- log p(η | x): the two extremes of section 5 (no recursion) -------------------------------


@njit(cache=True)
def log_pattern_perfect(points, visible, seen, cams, occ, half_d, out):
    """Moving occluders at known positions `occ` (M, 2) act as static ones: camera i's view of x is
    clear when it sees x through static occluders and FOV and no occluder centre lies closer than
    D/2 to the part [t_lo, t_hi] of the segment camera-x (the world's rule; all of it in 2-D). p(η | x) = Π_{i∈O} p_i [clear_i] ·
    Π_{j∉O, j sees x} (1 - p_j [clear_j]): 0/1 consistency when every p_i = 1."""
    n_p = points.shape[0]
    n = cams.shape[0]
    k = occ.shape[0]
    log_pdet_o = log_detect_seen(seen, cams)
    for l in range(n_p):  # noqa: E741
        x = points[l, 0]
        y = points[l, 1]
        logp = log_pdet_o
        for i in range(n):
            if not visible[l, i]:
                if seen[i]:
                    logp = -np.inf
                    break
                continue
            cx, cy, lo, hi = cams[i, CX], cams[i, CY], cams[i, TLO], cams[i, THI]
            clear = True
            for m in range(k if lo < hi else 0):
                if _point_segment_distance(occ[m, 0], occ[m, 1], cx, cy, x, y, lo, hi) < half_d:
                    clear = False
                    break
            if seen[i]:
                if not clear:
                    logp = -np.inf
                    break
            elif clear:
                pm = 1.0 - cams[i, PDET]
                if pm <= 0.0:
                    logp = -np.inf
                    break
                logp += math.log(pm)
        out[l] = logp


@njit(cache=True)
def log_pattern_none(points, visible, seen, cams, out):
    """No occluder information: p(η | x) = Π_{i∈O} p_i when every camera of O sees x through static
    occluders and FOV, else 0 (section 5; any moving occluder may explain a miss)."""
    n_p = points.shape[0]
    n = cams.shape[0]
    log_pdet_o = log_detect_seen(seen, cams)
    for l in range(n_p):  # noqa: E741
        ok = True
        for i in range(n):
            if seen[i] and not visible[l, i]:
                ok = False
                break
        out[l] = log_pdet_o if ok else -np.inf


# --- log f(Z | η, x): eq. 3's Gaussian product with σ_v from eq. 2 ----------------------------


@njit(cache=True, error_model="numpy")
def log_measurement(points, seen, z, cams, out):
    """Σ_{i∈O} log N(z_i; f h_i(x)/d_i(x), σ_v_i(x)²); -inf when x is behind a camera of O, and
    where d is so small against h that f h/d overflows (x abeam of the camera, out of any view)."""
    n_p = points.shape[0]
    n = cams.shape[0]
    for l in range(n_p):  # noqa: E741
        x = points[l, 0]
        y = points[l, 1]
        acc = 0.0
        for i in range(n):
            if not seen[i]:
                continue
            rx = x - cams[i, CX]
            ry = y - cams[i, CY]
            c = cams[i, COS]
            s = cams[i, SIN]
            d = c * rx + s * ry
            if d <= 0.0:
                acc = -np.inf
                break
            h = -s * rx + c * ry
            f = cams[i, FOCAL]
            ratio = h / d
            f2 = f * f
            var = (
                f2 * (1.0 + ratio * ratio) ** 2 * cams[i, STHETA] ** 2
                + f2 * (h * h + d * d) / (d * d * d * d) * cams[i, SPOS] ** 2
                + cams[i, SREAD] ** 2
            )
            dz = z[i] - f * ratio
            acc += -0.5 * (dz * dz / var + math.log(var) + LOG_2PI)
        out[l] = acc if acc == acc else -np.inf  # inf / inf (d underflowed): density 0
