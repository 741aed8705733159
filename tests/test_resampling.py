"""Resampling schemes: unbiased, never pick a zero weight, robust to round-off, schemes' own bounds."""

import numpy as np
import pytest

from occplan.errors import ParameterError
from occplan.tracking.resampling import RESAMPLERS, get_resampler, residual, systematic

SCHEMES = sorted(RESAMPLERS)


def _weights(rng, n=50, zeros=10):
    w = rng.random(n) ** 3
    w[rng.choice(n, zeros, replace=False)] = 0.0
    return w / w.sum()


@pytest.mark.parametrize("name", SCHEMES)
def test_unbiased_counts(name):
    """Mean number of copies of particle l over many resamplings is L w_l."""
    rng = np.random.default_rng(1)
    w = _weights(rng)
    n = len(w)
    reps = 4000
    counts = np.zeros(n)
    for _ in range(reps):
        idx = RESAMPLERS[name](w, rng)
        assert idx.shape == (n,) and idx.dtype.kind == "i"
        counts += np.bincount(idx, minlength=n)
    mean = counts / reps
    # multinomial variance L w (1 - w) per draw set bounds every scheme's standard error
    se = np.sqrt(n * w * (1 - w) / reps) + 1e-12
    assert np.all(np.abs(mean - n * w) <= 5 * se + 1e-9)


@pytest.mark.parametrize("name", SCHEMES)
def test_never_picks_zero_weight_and_stays_in_range(name):
    rng = np.random.default_rng(2)
    for _ in range(200):
        w = _weights(rng, n=30, zeros=rng.integers(0, 29))
        idx = RESAMPLERS[name](w, rng)
        assert idx.min() >= 0 and idx.max() < len(w)
        assert np.all(w[idx] > 0)


@pytest.mark.parametrize("name", SCHEMES)
def test_round_off_in_weights_is_harmless(name):
    """Weights summing to 1 - 1e-12 with all mass at the end (the classic index-past-the-end bug)."""
    rng = np.random.default_rng(3)
    w = np.full(1000, 1e-30)
    w[-1] = 1.0 - 1e-12
    for _ in range(50):
        idx = RESAMPLERS[name](w, rng)
        assert idx.max() == len(w) - 1
    # weights that are not quite normalised are normalised, single particle works
    assert RESAMPLERS[name](np.array([0.3]), rng).tolist() == [0]


def test_systematic_copies_are_floor_or_ceil():
    rng = np.random.default_rng(4)
    w = _weights(rng, n=200, zeros=20)
    for _ in range(100):
        c = np.bincount(systematic(w, rng), minlength=len(w))
        nw = len(w) * w
        assert np.all(c >= np.floor(nw) - 1e-9) and np.all(c <= np.ceil(nw) + 1e-9)


def test_residual_keeps_the_integer_parts():
    rng = np.random.default_rng(5)
    w = _weights(rng, n=200, zeros=20)
    for _ in range(50):
        c = np.bincount(residual(w, rng), minlength=len(w))
        assert np.all(c >= np.floor(len(w) * w))
        assert c.sum() == len(w)


def test_same_generator_state_same_indices():
    w = _weights(np.random.default_rng(6))
    for name in SCHEMES:
        a = RESAMPLERS[name](w, np.random.default_rng(7))
        b = RESAMPLERS[name](w, np.random.default_rng(7))
        assert np.array_equal(a, b)


def test_bad_inputs():
    with pytest.raises(ParameterError, match="^resampler: unknown scheme 'bogus'"):
        get_resampler("bogus")
    with pytest.raises(ParameterError, match="^weights: .*not all zero"):
        systematic(np.zeros(5), np.random.default_rng(0))
    with pytest.raises(ParameterError, match="^weights: "):
        systematic(np.array([0.5, np.nan]), np.random.default_rng(0))


@pytest.mark.parametrize("name", SCHEMES)
def test_draw_fewer_than_candidates(name):
    """n = 100 draws from 1000 candidates: right count, unbiased in total mass per block."""
    rng = np.random.default_rng(8)
    w = rng.random(1000)
    w /= w.sum()
    idx = RESAMPLERS[name](w, rng, 100)
    assert idx.shape == (100,) and idx.max() < 1000 and np.all(w[idx] > 0)
    counts = np.zeros(1000)
    for _ in range(300):
        counts += np.bincount(RESAMPLERS[name](w, rng, 100), minlength=1000)
    block = counts.reshape(10, 100).sum(axis=1) / 300
    assert np.allclose(block, 100 * w.reshape(10, 100).sum(axis=1), atol=1.5)
