"""The q rows turned inside out (occlusion_kernels._q_block, SIMD over a block of particles) and
eq. 6 for a whole block (pattern_kernels._pattern_block) give every particle's log p(η | x) bit
for bit as the f4e4232 kernel's per-particle rows, with partial visibility (Z' differing between
the particles of a block), isotropic and general priors, clouds that are not a whole number of
blocks, and more unseen cameras than the block form takes (the per-particle path)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import reference_kernel_f4e4232 as f4e4232  # noqa: E402
from test_pattern_scaling import D, ring  # noqa: E402

from occplan.tracking import kernels  # noqa: E402
from occplan.tracking.likelihood import GaussianPriors, camera_table  # noqa: E402
from occplan.tracking.pattern_kernels import NU_BLOCK  # noqa: E402


def covariances(rng, k):
    """Half isotropic, half elongated and turned (the rows' two paths)."""
    out = []
    for m in range(k):
        if m % 2:
            out.append(np.eye(2) * rng.uniform(0.3, 1.5) ** 2)
        else:
            t = rng.uniform(0, np.pi)
            r = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
            out.append(r @ np.diag([rng.uniform(0.05, 0.4), rng.uniform(0.8, 2.0)]) ** 2 @ r.T)
    return np.array(out)


@pytest.mark.parametrize("n_cams,n_seen", [(4, 0), (4, 2), (5, 1), (6, 0), (7, 2)])
def test_block_path_bit_for_bit_the_rows_with_partial_visibility(n_cams, n_seen):
    rng = np.random.default_rng(100 + 10 * n_cams + n_seen)
    for _ in range(3):
        cams = ring(n_cams)
        pts = np.ascontiguousarray(rng.normal(0.0, 1.5, (kernels.BLOCK * 2 + 37, 2)))
        means = rng.normal(0.0, 2.5, (14, 2))
        covs = covariances(rng, 14)
        seen = np.zeros(n_cams, dtype=np.bool_)
        seen[rng.choice(n_cams, n_seen, replace=False)] = True
        vis = rng.random((len(pts), n_cams)) < 0.8
        vis[:, seen] |= rng.random((len(pts), n_seen)) < 0.9  # most particles consistent
        pri = GaussianPriors.build(means, covs, D)
        tab = camera_table(cams)
        tables, _ = pri.tables(tab)
        new = np.empty(len(pts))
        kernels.log_pattern_gaussian(pts, vis, seen, tab, tables, 0.5 * D, False, new)
        old = f4e4232.log_likelihood_pattern(
            pts, vis, seen, tab, pri.means, pri.lam, pri.major, pri.iso,
            pri.sigma_major, pri.sqrt_alpha, 0.5 * D, None,
        )  # fmt: skip
        assert np.isfinite(new).sum() > len(pts) // 2
        assert np.array_equal(new, old)


def test_the_cases_cover_both_forms_of_eq6():
    """The block form (at most NU_BLOCK unseen cameras) and the per-particle one (more) both run."""
    unseen = [n - s for n, s in [(4, 0), (4, 2), (5, 1), (6, 0), (7, 2)]]
    assert min(unseen) <= NU_BLOCK < max(unseen)


def per_particle(nu, zm, pu, qb, qu, u):
    """`_pattern_total` for particle u of a block (the per-particle form of eq. 6)."""
    from occplan.tracking.columns import PDET
    from occplan.tracking.pattern_kernels import NZ_EXACT, _pattern_total

    a = qb.shape[0]
    cams = np.zeros((nu, PDET + 1))
    cams[:, PDET] = pu
    zlist = np.flatnonzero(zm[:, u]).astype(np.int64)
    nz = len(zlist)
    ns = 1 << min(nz, NZ_EXACT)
    qz = np.ascontiguousarray(qu[zlist, :, u]) if nz else np.zeros((1, a))
    g = [np.empty(max(nz, 1)) for _ in range(2)]
    return _pattern_total(
        nz, zlist, np.ascontiguousarray(qb[:, u][None, :]), qz, g[0], g[1],
        np.empty(a, dtype=np.int64), np.empty((ns, a)), np.empty(ns), np.empty(ns),
        np.empty(ns), np.empty(a), cams,
    )  # fmt: skip


@pytest.mark.parametrize("nu", [12, 20])
def test_many_missing_cameras_block_adf_bit_for_bit_the_per_particle_form(nu):
    """Beyond NU_BLOCK unseen cameras the block runs assumed-density filtering for the particles
    with more than NZ_EXACT cameras in Z' (SIMD over the block, `_adf_block`) and flags the others
    for the exact subset sum: every flagged-off particle's total is `_pattern_total`'s, bit for
    bit, including saturated occluders (λ q >= 1), an occluder blocking a view for certain, and
    Z' of every size."""
    from occplan.tracking.pattern_kernels import NZ_EXACT, _pattern_block, pattern_work

    rng = np.random.default_rng(nu)
    a, nb = 23, kernels.BLOCK
    zm = rng.random((nu, nb)) < rng.uniform(0.2, 1.0, nb)  # Z' from a few cameras to all
    pu = rng.uniform(0.5, 1.0, nu)
    qb = np.where(rng.random((a, nb)) < 0.5, rng.uniform(0.0, 0.3, (a, nb)), 0.0)
    qu = np.where(rng.random((nu, a, nb)) < 0.3, rng.uniform(0.0, 0.4, (nu, a, nb)), 0.0)
    qu[:, a - 1, :] = 0.0  # an occluder no unseen camera's q touches (not live)
    qu[:, 3, : nb // 4] = 0.9  # saturates λ q for a quarter of the block
    qb[5, nb // 2 : nb // 2 + 4] = 1.0  # blocks a seen camera for certain: p = 0
    live = (qu != 0.0).any(axis=2)
    w = pattern_work(nu, a, nb)
    total = np.empty(nb)
    need = np.zeros(nb, dtype=np.bool_)
    _pattern_block(nb, nu, zm, pu, qb, qu, live, w, total, need)
    nz = zm.sum(axis=0)
    assert need.any() and (~need & (nz > NZ_EXACT)).sum() > nb // 4
    assert (total[~need] > 0.0).sum() > nb // 4
    for u in np.flatnonzero(~need):
        assert total[u] == per_particle(nu, zm, pu, qb, qu, u), u
    assert all(nz[u] <= NZ_EXACT for u in np.flatnonzero(need))


def rows_oracle(pts, vis, seen, tab, tables, half_d):
    """log p(η | x) per particle by the per-(particle, camera) rows: `_q_rows` (the rectangle and
    the capsule's half-discs, `capsule_kernels._q_row_ends`), `capsule_overlap` (the disc
    B(x, D/2) by `disc_row`) and `_pattern_total` (the capsule's path before the blocks)."""
    from occplan.tracking.capsule_kernels import capsule_overlap
    from occplan.tracking.pattern_kernels import NZ_EXACT, _pattern_total

    n = tab.shape[0]
    a = tables.iso_k.shape[0] + tables.isd.shape[0]
    ns = 1 << min(n, NZ_EXACT)
    out = np.empty(len(pts))
    base2, qz = np.empty((1, a)), np.empty((n, a))
    buf, ibuf = np.empty((5, a)), np.empty(a, dtype=np.int64)
    logp = kernels.log_detect_seen(seen, tab)
    for l, (x, y) in enumerate(pts):  # noqa: E741
        if not vis[l, seen].all():
            out[l] = -np.inf
            continue
        zlist = np.flatnonzero(~seen & vis[l]).astype(np.int64)
        nz = len(zlist)
        kernels._q_rows(x, y, seen, zlist, nz, tab, tables, half_d, False, base2, qz, buf, ibuf)
        extra = capsule_overlap(x, y, seen, tab, tables, half_d, base2, qz, nz, np.empty(a))
        total = _pattern_total(
            nz, zlist, base2, qz, np.empty(n), np.empty(n), np.empty(a, dtype=np.int64),
            np.empty((ns, a)), np.empty(ns), np.empty(ns), np.empty(ns), np.empty(a), tab,
        )  # fmt: skip
        total = total + extra
        out[l] = math.log(total) + logp if total > 0.0 else -np.inf  # libm, as the kernels
    return out


@pytest.mark.parametrize("capsule,erf", [(True, "fast"), (True, "tail"), (False, "tail")])
@pytest.mark.parametrize("n_cams,n_seen", [(4, 0), (4, 2), (6, 0), (7, 2)])
def test_capsule_and_tail_by_blocks_bit_for_bit_their_rows(n_cams, n_seen, capsule, erf):
    """The capsule's half-discs (`_q_block_ends`) and the disc B(x, D/2) of assumption (d)
    (`capsule_overlap_block`) for a block of particles give every particle's log p(η | x) bit
    for bit as the per-particle rows, with priors near the cameras and near the particles (the
    ends and the disc kept for some particles of a block and skipped for others), isotropic and
    elongated, partial visibility, more unseen cameras than the block form of eq. 6 takes, and
    particles exactly at a camera; so does the rectangle with the tail-accurate erf (its sum
    over the seen cameras was a fused multiply-add off the rows by an ulp)."""
    rng = np.random.default_rng(7 + 10 * n_cams + n_seen)
    for _ in range(2):
        cams = ring(n_cams, radius=4.0)
        tab = camera_table(cams)
        pts = np.ascontiguousarray(rng.normal(0.0, 1.2, (kernels.BLOCK * 2 + 37, 2)))
        pts[5] = tab[0, :2]  # a particle at camera 0
        k = 16
        means = np.concatenate([rng.normal(0.0, 1.2, (k - 4, 2)), tab[:4, :2] * 0.9])
        covs = covariances(rng, k) * rng.uniform(0.05, 1.0)
        seen = np.zeros(n_cams, dtype=np.bool_)
        seen[rng.choice(n_cams, n_seen, replace=False)] = True
        vis = rng.random((len(pts), n_cams)) < 0.8
        vis[:, seen] |= rng.random((len(pts), n_seen)) < 0.9
        pri = GaussianPriors.build(means, covs, D)
        tables, _ = pri.tables(tab, tail=erf == "tail", capsule=capsule)
        new = np.empty(len(pts))
        kernels.log_pattern_gaussian(pts, vis, seen, tab, tables, 0.5 * D, False, new)
        old = rows_oracle(pts, vis, seen, tab, tables, 0.5 * D)
        assert np.isfinite(new).sum() > len(pts) // 2
        assert np.array_equal(new, old), np.abs(new - old).max()
        if not capsule:
            continue
        # the capsule moved these likelihoods (its terms were computed, not skipped)
        rect, _ = pri.tables(tab, tail=erf == "tail")
        plain = np.empty(len(pts))
        kernels.log_pattern_gaussian(pts, vis, seen, tab, rect, 0.5 * D, False, plain)
        fin = np.isfinite(new) & np.isfinite(plain)
        assert (np.abs(new - plain)[fin] > 1e-3).sum() > len(pts) // 4


def test_capsule_scratch_holds_a_block():
    from occplan.tracking.occlusion_kernels import CAPSULE_BLOCK_MAX

    assert kernels.BLOCK <= CAPSULE_BLOCK_MAX


@pytest.mark.parametrize("n_cams,n_seen", [(4, 0), (4, 2), (6, 1)])
def test_capsule_blocks_of_wide_priors_bit_for_bit_their_rows(n_cams, n_seen):
    """Priors wide against the disc (the Kalman filter's: r/σ from 0.3 to 0.7, about the half-
    disc's Taylor switch RHO_TAYLOR = 0.6; isotropic, so P_B takes its series, SIMD over the
    block's points, and elongated ones) and particles in clusters far apart, so that whole blocks
    are skipped per occluder by the boxes of their ends and points and others are not: every
    log p(η | x) bit for bit the rows."""
    rng = np.random.default_rng(40 + n_cams + n_seen)
    cams = ring(n_cams, radius=12.0)
    tab = camera_table(cams)
    r = 0.5 * D
    centres = rng.uniform(-10.0, 10.0, (6, 2))
    pts = np.concatenate([c + rng.normal(0.0, 0.8, (kernels.BLOCK, 2)) for c in centres])
    pts = np.ascontiguousarray(pts[rng.permutation(len(pts))[: len(pts) - 21]])
    pts[: kernels.BLOCK * 2] = np.sort(pts[: kernels.BLOCK * 2], axis=0)  # some compact blocks
    k = 14
    means = np.concatenate([rng.uniform(-12.0, 12.0, (k - 3, 2)), tab[:3, :2] * 0.95])
    sig = r / rng.uniform(0.3, 0.7, k)
    covs = np.array([np.eye(2) * s * s for s in sig])
    for m in range(0, k, 3):  # some elongated and turned
        t = rng.uniform(0, np.pi)
        rot = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
        covs[m] = rot @ np.diag([sig[m] * 1.7, sig[m]]) ** 2 @ rot.T
    seen = np.zeros(n_cams, dtype=np.bool_)
    seen[rng.choice(n_cams, n_seen, replace=False)] = True
    vis = rng.random((len(pts), n_cams)) < 0.85
    pri = GaussianPriors.build(means, covs, D)
    tables, _ = pri.tables(tab, tail=False, capsule=True)
    new = np.empty(len(pts))
    kernels.log_pattern_gaussian(pts, vis, seen, tab, tables, r, False, new)
    old = rows_oracle(pts, vis, seen, tab, tables, r)
    assert np.isfinite(new).sum() > len(pts) // 2
    assert np.array_equal(new, old), np.abs(new - old).max()
