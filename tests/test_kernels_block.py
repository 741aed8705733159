"""The q rows turned inside out (occlusion_kernels._q_block, SIMD over a block of particles) and
eq. 6 for a whole block (pattern_kernels._pattern_block) give every particle's log p(η | x) bit
for bit as the f4e4232 kernel's per-particle rows, with partial visibility (Z' differing between
the particles of a block), isotropic and general priors, clouds that are not a whole number of
blocks, and more unseen cameras than the block form takes (the per-particle path)."""

from __future__ import annotations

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
