"""Eq. 6's sum over the subsets of the cameras that miss (numba, cache=True): Σ_T (-1)^|T|
Π_{j∈T} p_j p^mv_{O∪T}(x) from the q of eq. 4, for one particle (`_pattern_total`, with
assumed-density filtering beyond NZ_EXACT missing cameras, `_pattern_adf`) or, SIMD over the
particles of a block, for a block whose unseen cameras are few (`_pattern_block`: the same
operations in the same order per particle, so the same bits). `kernels.log_pattern_gaussian`
composes them with the q rows of `occplan.tracking.occlusion_kernels`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from occplan.compiled import njit
from occplan.tracking.columns import PDET

# Eq. 6's subset sum is exact while at most NZ_EXACT cameras that could see x report a miss (2^8
# subsets); beyond, assumed-density filtering (`_pattern_adf`). Every paper room has N <= 8.
NZ_EXACT = 8
# `_pattern_block` handles blocks with at most NU_BLOCK unseen cameras (2^NU_BLOCK subsets for
# every particle of the block, masked); with more, the per-particle `_pattern_total`.
NU_BLOCK = 4


class PatternWork(NamedTuple):
    """Work space of `_pattern_block` for nu unseen cameras, K occluders, B particles."""

    common: np.ndarray
    nm: np.ndarray
    prodf: np.ndarray
    tot: np.ndarray
    prod: np.ndarray
    g0: np.ndarray
    g1: np.ndarray
    coef: np.ndarray
    gin: np.ndarray
    gout: np.ndarray
    acc: np.ndarray
    cnt: np.ndarray
    two: np.ndarray
    c1: np.ndarray
    c2: np.ndarray
    lam: np.ndarray
    sv: np.ndarray
    fac: np.ndarray
    zer: np.ndarray
    dead: np.ndarray


@njit(cache=True)
def pattern_work(nu, a, nblk):
    """A `PatternWork` for nu unseen cameras, a occluders and blocks of nblk particles (subset
    tables only for nu <= NU_BLOCK)."""
    ns = 1 << nu if nu <= NU_BLOCK else 1
    return PatternWork(
        np.empty(nblk),
        np.empty(nblk, dtype=np.int64),
        np.empty(nblk),
        np.empty(nblk),
        np.empty(nblk),
        np.empty((max(nu, 1), nblk)),
        np.empty((max(nu, 1), nblk)),
        np.empty((ns, nblk)),
        np.empty((ns, nblk)),
        np.empty((ns, nblk)),
        np.empty((ns, a if nu <= NU_BLOCK else 1, nblk)),
        np.empty(nblk, dtype=np.int64),
        np.empty((a, nblk), dtype=np.bool_),
        np.empty(a, dtype=np.int64),
        np.empty(a, dtype=np.int64),
        np.empty((a if nu > NU_BLOCK else 1, nblk)),
        np.empty(nblk),
        np.empty(nblk),
        np.empty(nblk),
        np.empty(nblk, dtype=np.bool_),
    )


@njit(cache=True, error_model="numpy")
def _pattern_total(nz, zlist, base2, qz, g0, g1, sidx, acc, coef, gin, gout, lam, cams):
    """Σ_T (-1)^|T| Π_{j∈T} p_j p^mv_{O∪T}(x) of one particle from its q (base2: Σ over O,
    qz: the unseen cameras zlist[:nz] that could see x).

    Occluders are grouped by the unseen cameras their q touches. Untouched: the same factor
    for every subset T. Touching one camera j: factor (1 - base) when j is not in T and
    (1 - base - q_j) when it is, so their product over T is Π_j (g1_j if j in T else g0_j).
    Only occluders touching two or more unseen cameras need the explicit subset sums
    acc_T = acc_{T minus its lowest camera} + q_lowest, and only while |Z'| <= NZ_EXACT; beyond,
    assumed-density filtering (`_pattern_adf`): O(|Z'| K), memory O(2^NZ_EXACT K). With none of
    those, Σ_T (-1)^|T| Π_{j∈T} p_j Π_j g = Π_j (g0_j - p_j g1_j)."""
    a = base2.shape[1]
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
    elif common > 0.0 and nz > NZ_EXACT:
        total = _pattern_adf(nz, nm, zlist, sidx, base2, qz, g0, g1, cams, lam)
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
    return total * common


@njit(cache=True, error_model="numpy")
def _pattern_adf(nz, nm, zlist, sidx, base2, qz, g0, g1, cams, lam):
    """Σ_T (-1)^|T| Π_{j∈T} p_j Π_m f_m(T) (eq. 6 without the common factor) when more than
    NZ_EXACT cameras miss: the unseen cameras one at a time, each occluder touching several of
    them kept as an independent categorical (which camera's rectangle its centre is in) and
    updated after each camera by its exact posterior marginal (assumed-density filtering). Exact
    when at most one occluder touches two or more unseen cameras; O(nz nm) (docs/performance.md)."""
    total = 1.0
    for jj in range(nm):
        f0 = max(1.0 - base2[0, sidx[jj]], 0.0)
        total *= f0
        lam[jj] = 1.0 / f0 if f0 > 0.0 else 0.0  # π_m(k) = lam_m q_k^m: the prior is q / f0
    if total == 0.0:
        return 0.0
    for j in range(nz):
        if g0[j] <= 0.0:
            return 0.0
        s = g1[j] / g0[j]  # P(no occluder touching only camera j blocks it)
        prod = 1.0
        zeros = 0
        for jj in range(nm):
            pi = min(lam[jj] * qz[j, sidx[jj]], 1.0)
            if pi >= 1.0:
                zeros += 1
            else:
                prod *= 1.0 - pi
        pj = cams[zlist[j], PDET]
        clear = s * prod if zeros == 0 else 0.0
        factor = 1.0 - pj * clear
        total *= g0[j] * factor
        if factor <= 0.0:
            return 0.0
        for jj in range(nm):
            q = qz[j, sidx[jj]]
            if q == 0.0:
                continue
            pi = min(lam[jj] * q, 1.0)
            if pi >= 1.0:
                r = s * prod if zeros == 1 else 0.0
            else:
                r = s * prod / (1.0 - pi) if zeros == 0 else 0.0
            lam[jj] *= (1.0 - pj * r) / factor
    return total


@njit(cache=True, error_model="numpy")
def _pattern_block(nb, nu, zm, pu, qb, qu, live, w, total, need):
    """`_pattern_total` for the nb particles u of a block at once (SIMD over u), its nu unseen
    cameras in `pu` (their p_detect), zm[j, u]: camera j could see particle u's x (in Z'),
    qb (K, B): Σ over the seen cameras of q, qu (nu, K, B): the unseen cameras' q, live (nu, K):
    False where camera j's q of occluder m is 0 for the whole block.

    The same products and sums in the same order as `_pattern_total` for each particle: a camera
    outside Z' and an occluder outside a group multiply by 1.0 (or are skipped: x * 1.0 = x), a
    subset T containing a camera outside Z' has coefficient ±0, and both closed forms (no
    occluder touching two cameras of Z', or the subset sum; with nu > NU_BLOCK assumed-density
    filtering, `_adf_block`) are computed and one is selected: the same bits. `w` is work space,
    `total` (B,) the result; need[u]: with nu > NU_BLOCK, particle u needs the exact subset sum
    (at most NZ_EXACT cameras in its Z', some occluder touching two): call `_pattern_total`."""
    a = qb.shape[0]
    ns = 1 << nu
    full = ns - 1
    common, nm, prodf, tot, prod = w.common, w.nm, w.prodf, w.tot, w.prod
    g0, g1, coef, gin, gout, acc, cnt, two = w.g0, w.g1, w.coef, w.gin, w.gout, w.acc, w.cnt, w.two
    c1, c2 = w.c1, w.c2
    # the occluders whose q is not 0 for some (two) unseen camera(s) somewhere in the block
    n1 = 0
    n2 = 0
    for m in range(a):
        k = 0
        for j in range(nu):
            k += live[j, m]
        if k >= 1:
            c1[n1] = m
            n1 += 1
        if k >= 2:
            c2[n2] = m
            n2 += 1
    for u in range(nb):
        common[u] = 1.0
        nm[u] = 0
    for j in range(nu):
        for u in range(nb):
            g0[j, u] = 1.0
            g1[j, u] = 1.0
    # group the occluders by the cameras of Z' their q touches (0, 1, or two and more)
    i1 = 0
    i2 = 0
    for m in range(a):
        if i1 < n1 and c1[i1] == m:
            i1 += 1
        else:  # touches no camera of Z' for any particle of the block
            for u in range(nb):
                common[u] *= max(1.0 - qb[m, u], 0.0)
            continue
        for u in range(nb):
            cnt[u] = 0
        for j in range(nu):
            if live[j, m]:
                for u in range(nb):
                    cnt[u] += zm[j, u] & (qu[j, m, u] != 0.0)
        for u in range(nb):
            f0 = max(1.0 - qb[m, u], 0.0)
            common[u] *= f0 if cnt[u] == 0 else 1.0
        if i2 < n2 and c2[i2] == m:
            for u in range(nb):
                two[i2, u] = cnt[u] >= 2
                nm[u] += cnt[u] >= 2
            i2 += 1
        one = 0
        for u in range(nb):
            one += cnt[u] == 1
        if one == 0:  # no particle has m in a single camera's group: g0, g1 unchanged
            continue
        for j in range(nu):
            if live[j, m]:
                for u in range(nb):
                    sel = (cnt[u] == 1) & zm[j, u] & (qu[j, m, u] != 0.0)
                    f0 = max(1.0 - qb[m, u], 0.0)
                    g0[j, u] *= f0 if sel else 1.0
                    g1[j, u] *= max(1.0 - qb[m, u] - qu[j, m, u], 0.0) if sel else 1.0
    # no occluder touches two cameras of Z': Π_j (g0_j - p_j g1_j)
    any_two = False
    for u in range(nb):
        prodf[u] = 1.0
        any_two = any_two or nm[u] > 0
    for j in range(nu):
        p = pu[j]
        for u in range(nb):
            prodf[u] *= (g0[j, u] - p * g1[j, u]) if zm[j, u] else 1.0
    big = nu > NU_BLOCK
    if any_two and big:
        _adf_block(nb, nu, zm, pu, qb, qu, live, n2, c2, w)
    elif any_two:
        # the subset sum over T ⊆ Z' (subsets of all nu cameras, those leaving Z' weighted ±0),
        # over the occluders of c2 only (any other has factor 1.0 for every particle)
        for u in range(nb):
            coef[0, u] = 1.0
            gin[0, u] = 1.0
            gout[0, u] = 1.0
            tot[u] = 1.0
        for c in range(n2):
            m = c2[c]
            for u in range(nb):
                v = qb[m, u]
                acc[0, c, u] = v
                tot[u] *= max(1.0 - v, 0.0) if two[c, u] else 1.0
        for t in range(1, ns):
            prev = t & (t - 1)
            low = 0
            while not (t >> low) & 1:
                low += 1
            p = pu[low]
            for u in range(nb):
                coef[t, u] = -coef[prev, u] * (p if zm[low, u] else 0.0)
                gin[t, u] = gin[prev, u] * g1[low, u]
                gout[t, u] = gout[prev, u] * g0[low, u]
        for u in range(nb):
            tot[u] *= gout[full, u]
        for t in range(1, ns):
            prev = t & (t - 1)
            low = 0
            while not (t >> low) & 1:
                low += 1
            for u in range(nb):
                prod[u] = gin[t, u] * gout[full ^ t, u]
            for c in range(n2):
                m = c2[c]
                for u in range(nb):
                    v = acc[prev, c, u] + qu[low, m, u]
                    acc[t, c, u] = v
                    prod[u] *= max(1.0 - v, 0.0) if two[c, u] else 1.0
            for u in range(nb):
                tot[u] += coef[t, u] * prod[u]
    for u in range(nb):
        nzu = 0
        for j in range(nu):
            nzu += zm[j, u]
        c = common[u]
        r = (prodf[u] if nm[u] == 0 else tot[u]) if c > 0.0 else 0.0
        total[u] = r * c
        need[u] = big and c > 0.0 and nm[u] > 0 and nzu <= NZ_EXACT


@njit(cache=True, error_model="numpy")
def _adf_block(nb, nu, zm, pu, qb, qu, live, n2, c2, w):
    """`_pattern_adf` for every particle of the block at once into w.tot (SIMD over u), its
    occluders touching two cameras of Z' (w.two) among c2[:n2], g0/g1 from `_pattern_block`'s
    grouping: the same operations in the same order per particle (a camera outside Z' or an
    occluder outside the particle's set multiplies by 1.0, its λ is left alone; a particle whose
    per-particle form returns 0 early is marked dead, and its lane's later values unused)."""
    g0, g1, two, tot, prod = w.g0, w.g1, w.two, w.tot, w.prod
    lam, sv, fac, zer, dead = w.lam, w.sv, w.fac, w.zer, w.dead
    for u in range(nb):
        tot[u] = 1.0
    for c in range(n2):
        m = c2[c]
        for u in range(nb):
            f0 = max(1.0 - qb[m, u], 0.0)
            tot[u] *= f0 if two[c, u] else 1.0
            lam[c, u] = 1.0 / f0 if f0 > 0.0 else 0.0
    for u in range(nb):
        dead[u] = tot[u] == 0.0
    for j in range(nu):
        p = pu[j]
        zj = zm[j]
        g0j = g0[j]
        g1j = g1[j]
        for u in range(nb):
            dead[u] = dead[u] | (zj[u] & (g0j[u] <= 0.0))
            sv[u] = g1j[u] / g0j[u]
            prod[u] = 1.0
            zer[u] = 0.0
        for c in range(n2):
            m = c2[c]
            if not live[j, m]:  # q = 0 for the whole block: π = 0, factor 1.0, λ unchanged
                continue
            lc = lam[c]
            tc = two[c]
            qj = qu[j, m]
            for u in range(nb):
                pi = min(lc[u] * qj[u], 1.0)
                t = tc[u]
                zer[u] += 1.0 if t & (pi >= 1.0) else 0.0
                prod[u] *= (1.0 - pi) if t & (pi < 1.0) else 1.0  # (not NaN: λ, q finite)
        for u in range(nb):
            clear = sv[u] * prod[u] if zer[u] == 0.0 else 0.0
            factor = 1.0 - p * clear
            tot[u] *= g0j[u] * factor if zj[u] else 1.0
            dead[u] = dead[u] | (zj[u] & (factor <= 0.0))
            fac[u] = factor
        for c in range(n2):
            m = c2[c]
            if not live[j, m]:
                continue
            lc = lam[c]
            tc = two[c]
            qj = qu[j, m]
            for u in range(nb):
                q = qj[u]
                lcu = lc[u]
                pi = min(lcu * q, 1.0)
                sp = sv[u] * prod[u]
                r1 = sp if zer[u] == 1.0 else 0.0
                r0 = sp / (1.0 - pi) if zer[u] == 0.0 else 0.0
                r = r1 if pi >= 1.0 else r0
                upd = zj[u] & tc[u] & (q != 0.0)
                lc[u] = lcu * ((1.0 - p * r) / fac[u]) if upd else lcu
    for u in range(nb):
        tot[u] = 0.0 if dead[u] else tot[u]
