"""Tail accuracy (issue 16): with erf="tail", q_s^m(x) of eq. 4, 1 - q and p(η | x) are accurate
to 1e-3 relative (in fact ~1e-6) down to 1e-12, against mpmath at 40 digits evaluating eq. 4's
erf form from Σ directly (Var b = e⊥ᵀΣe⊥, E[a | b = 0] = eᵀadj(Σ)(μ - c)/Var b, Var(a | b = 0) =
det Σ / Var b). The fast A&S erf is off by 2% to 100% there (and gives 0 below ~1e-10)."""

import mpmath as mp
import numpy as np
import pytest

from occplan.model.camera import Cameras
from occplan.model.room import Mount, load_room
from occplan.tracking.erf import erf_pair_tail_array, erfc_tail, exp_neg
from occplan.tracking.likelihood import occlusion_probability, pattern_probability

mp.mp.dps = 40
D = 3.33


def test_erf_pair_is_accurate_relative_to_its_value():
    """erf x + erf y to 5e-5 relative for x + y >= 0.01 (eq. 4's factors: x + y = k D across,
    k |x - c| along), down to 1e-12; nearer cancellation loses 1.2e-7 / (2 |x| (x + y))."""
    rng = np.random.default_rng(1)
    x = rng.uniform(-7, 7, 4000)
    y = np.concatenate([rng.uniform(-7, 7, 3000), -x[3000:] + rng.uniform(0.01, 0.1, 1000)])
    small = rng.uniform(-0.5, 0.5, 1000)  # both arguments small: erfc differences near 1
    x = np.concatenate([x, small])
    y = np.concatenate([y, -small + rng.uniform(0.01, 0.5, 1000)])
    flip = x + y < 0
    x[flip], y[flip] = -x[flip], -y[flip]
    keep = x + y >= 0.01
    x, y = x[keep], y[keep]
    got = erf_pair_tail_array(x, y)
    worst = 0.0
    for a, b, g in zip(x, y, got, strict=True):
        true = mp.erf(mp.mpf(a)) + mp.erf(mp.mpf(b))
        if true > 1e-12:  # erfc is clipped at 6 (2e-17 absolute)
            worst = max(worst, float(abs(g - true) / true))
    assert worst < 5e-5, worst


def test_erfc_and_exp_pieces():
    for z in np.linspace(0, 6, 61):
        assert erfc_tail(z) == pytest.approx(float(mp.erfc(z)), rel=1.3e-7)
    for y in np.linspace(-37.0, 0.0, 75):
        assert exp_neg(y) == pytest.approx(float(mp.exp(y)), rel=1e-9)


def _q_oracle(c, x, mu, cov):
    """Eq. 4's erf form at 40 digits: (q, 1 - q)."""
    c, x, mu = (mp.matrix([float(v) for v in a]) for a in (c, x, mu))
    s = mp.matrix([[float(cov[0, 0]), float(cov[0, 1])], [float(cov[1, 0]), float(cov[1, 1])]])
    d = x - c
    r = mp.sqrt(d[0] ** 2 + d[1] ** 2)
    e = d / r
    ep = mp.matrix([-e[1], e[0]])
    w = mu - c
    adj = mp.matrix([[s[1, 1], -s[0, 1]], [-s[1, 0], s[0, 0]]])
    vb = (ep.T * s * ep)[0]
    det = s[0, 0] * s[1, 1] - s[0, 1] * s[1, 0]
    mb = (ep.T * w)[0]
    ma = (e.T * adj * w)[0] / vb
    va = det / vb
    kb, ka = 1 / mp.sqrt(2 * vb), 1 / mp.sqrt(2 * va)
    h = mp.mpf(D) / 2
    across = (mp.erf(kb * (h - mb)) + mp.erf(kb * (h + mb))) / 2
    along = (mp.erf(ka * (r - ma)) + mp.erf(ka * ma)) / 2
    q = across * along
    return q, 1 - q


def _camera():
    m = Mount("c", (0.0, 0.0), 0.0, load_room("rooms/paper-sim-open.toml").camera_model)
    return Cameras.from_mounts([m])


def _tail_cases():
    """Priors whose q runs from ~1 through 1e-4 .. 1e-12 (off the line, before the camera, past x),
    isotropic and tilted."""
    out = []
    for off in [0.0, 4.0, 8.0, 12.0, 14.0, 16.0, 17.5]:
        out.append(((12.0, 3.0 + off), np.eye(2) * 3.3**2))
        out.append(((20.0 + off, 5.0), np.eye(2) * 2.0**2))
        out.append(((10.0 - off, 2.5 + 0.5 * off), _rot_cov(3.0, 1.5, 0.6)))
    out.append(((12.0, 3.0), np.eye(2) * 0.5**2))  # q ~ 1: 1 - q small
    out.append(((8.0, 2.0), np.eye(2) * 0.3**2))
    return out


def _rot_cov(a, b, t):
    c, s = np.cos(t), np.sin(t)
    r = np.array([[c, -s], [s, c]])
    return r @ np.diag([a * a, b * b]) @ r.T


def test_q_and_one_minus_q_to_1e_3_down_to_1e_12():
    cams = _camera()
    x = np.array([24.0, 6.0])
    seen_small = []
    for mu, cov in _tail_cases():
        q_true, clear_true = _q_oracle((0, 0), x, mu, cov)
        q = occlusion_probability(x[None], cams, np.array([mu]), cov[None], D, erf="tail")
        q = q[0, 0, 0]
        if q_true >= 1e-12:
            assert abs(q - q_true) <= 1e-3 * q_true, (mu, q, q_true)
            seen_small.append(float(q_true))
        if clear_true >= 1e-12:
            assert abs((1 - q) - clear_true) <= 1e-3 * clear_true + 2e-16, (mu, q, clear_true)
        # the likelihood itself: one camera, p(miss) = q, p(seen) = 1 - q (p_detect = 1)
        for seen, true in ((False, q_true), (True, clear_true)):
            p = pattern_probability(
                x[None],
                np.array([seen]),
                cams,
                np.array([mu]),
                cov[None],
                D,
                visibility=np.ones((1, 1), bool),
                erf="tail",
            )[0]
            if true >= 1e-12:
                assert abs(p - true) <= 1e-3 * true + 2e-16, (mu, seen, p, true)
    assert min(seen_small) < 1e-10 and max(seen_small) > 0.1  # the cases span the range


def test_the_fast_erf_is_what_the_tail_form_fixes():
    """The paper-default fast erf is off by more than 1e-3 relative in the tails, or gives 0."""
    cams = _camera()
    x = np.array([24.0, 6.0])
    worst = 0.0
    for mu, cov in _tail_cases():
        q_true = float(_q_oracle((0, 0), x, mu, cov)[0])
        if 1e-12 <= q_true <= 1e-5:
            q = occlusion_probability(x[None], cams, np.array([mu]), cov[None], D, erf="fast")
            worst = max(worst, abs(q[0, 0, 0] - q_true) / q_true)
    assert worst > 1e-2
