"""Perfect priors with soft edges (`tracking/perfect_kernels.py`, issue 16): the compiled kernel
against a NumPy/SciPy oracle of its formula, the paper's 0/1 model as its σ_e → 0 limit, and a
cloud that is no longer lost when the object steps out of a person's shadow."""

import numpy as np
import pytest
from reference_likelihood import segment_distance
from scipy.stats import norm

from occplan.errors import ParameterError
from occplan.model.camera import Cameras
from occplan.model.room import load_room, select_mounts
from occplan.tracking.filter import TrackerSettings
from occplan.tracking.likelihood import KnownPositions, Likelihood, camera_table
from occplan.tracking.perfect_kernels import SoftKnownPositions, log_phi, soften

D = 3.33


@pytest.fixture(scope="module")
def setup():
    room = load_room("rooms/paper-sim-open.toml")
    cams = Cameras.from_mounts(select_mounts(room, "n4-mid"))
    like = Likelihood(cams, D)
    rng = np.random.default_rng(5)
    occ = rng.uniform(10.0, 90.0, (40, 2))
    return cams, like, occ, rng


def oracle(points, cams, occ, visible, seen, softness, p_detect=1.0) -> np.ndarray:
    """log p(η | x) of the module docstring, written out with SciPy's log Φ (2-D: whole segment)."""
    pos = cams.positions
    out = np.zeros(len(points))
    for l, x in enumerate(points):  # noqa: E741
        for i in range(len(pos)):
            if not visible[l, i]:
                out[l] += -np.inf if seen[i] else 0.0
                continue
            r = segment_distance(occ, pos[i][None, :], x[None, :])
            log_clear = norm.logcdf((r - D / 2) / softness).sum()
            if seen[i]:
                out[l] += np.log(p_detect) + log_clear
            else:
                out[l] += np.log(-np.expm1(log_clear)) if log_clear < 0 else -np.inf
    return out


def test_log_phi_matches_scipy_far_into_the_tail():
    u = np.array([30.0, 9.0, 6.0, 1.0, 0.0, -2.0, -9.0, -30.0, -36.9, -37.1, -60.0, -500.0])
    got = np.array([log_phi(v) for v in u])
    assert np.allclose(got, norm.logcdf(u), rtol=1e-9, atol=0.0)


@pytest.mark.parametrize("softness", [0.3, 1.5])
def test_kernel_matches_the_oracle(setup, softness):
    cams, like, occ, rng = setup
    pts = rng.uniform(0.0, 100.0, (300, 2))
    vis = like.visible(pts)
    for seen in (np.array([True, True, False, True]), np.array([False, True, False, False])):
        got = SoftKnownPositions(occ, D, softness).log_pattern(pts, vis, seen, like.cams)
        want = oracle(pts, cams, occ, vis, seen, softness)
        fin = np.isfinite(want)
        assert np.array_equal(np.isfinite(got), fin)
        assert fin.sum() > 50
        assert np.allclose(got[fin], want[fin], rtol=1e-9, atol=1e-12)


def test_the_paper_model_is_the_limit_of_small_softness(setup):
    cams, like, occ, rng = setup
    pts = rng.uniform(0.0, 100.0, (2000, 2))
    # keep points whose sight lines pass no person's edge within 1e-4 (the limit holds off edges)
    pos = cams.positions
    r = segment_distance(occ[None, None], pos[None, :, None], pts[:, None, None])
    pts = pts[np.all(np.abs(r - D / 2) > 1e-4, axis=(1, 2))]
    vis = like.visible(pts)
    seen = np.array([True, False, True, False])
    hard = KnownPositions(occ, D).log_pattern(pts, vis, seen, like.cams)
    soft = soften(KnownPositions(occ, D), 1e-7).log_pattern(pts, vis, seen, like.cams)
    ok = np.isfinite(hard)
    assert 0 < ok.sum() < len(pts)
    assert np.allclose(soft[ok], hard[ok], atol=1e-12)
    assert np.all(~np.isfinite(soft[~ok]) | (soft[~ok] < -1e6))  # ruled out in the limit


def test_a_cloud_just_inside_a_shadow_is_not_lost(setup):
    """The object has stepped out of a person's shadow and the camera sees it again; the cloud is
    still just inside the shadow. The paper's model rules every particle out (a re-seed); soft
    edges keep them, preferring those nearest the edge."""
    cams, like, _, _ = setup
    c = cams.positions[0]
    x = np.array([50.0, 50.0])
    u = (x - c) / np.linalg.norm(x - c)
    n = np.array([-u[1], u[0]])
    person = c + 0.5 * (x - c)  # halfway along camera 0's line of sight to x
    depth = np.array([0.05, 0.2, 0.5])  # how far inside the shadow's edge (D/2 from its axis)
    pts = x - 2.0 * n[None, :] * (D / 2 - depth)[:, None]  # sight lines pass D/2 - depth from it
    seen = np.array([True, False, False, False])
    vis = np.zeros((len(pts), 4), bool)
    vis[:, 0] = True
    tab = camera_table(cams)
    occ = person[None, :]
    hard = KnownPositions(occ, D).log_pattern(pts, vis, seen, tab)
    soft = SoftKnownPositions(occ, D, 0.3).log_pattern(pts, vis, seen, tab)
    assert np.all(np.isneginf(hard))
    assert np.all(np.isfinite(soft)) and np.all(np.diff(soft) < 0)


def test_softness_is_checked_and_off_by_default():
    assert TrackerSettings().perfect_softness == 0.0
    with pytest.raises(ParameterError) as e:
        TrackerSettings(perfect_softness=-0.1)
    assert e.value.parameter == "perfect_softness"
