"""The shadow-aware importance density (issue 16): the targets lie in the shadows that explain a
miss, and the weighted cloud it draws is unbiased for the random-waypoint transition (the weights
are p(ν)/q(ν)), also where walls block steps."""

import numpy as np
import pytest

from occplan.model.motion import MotionParams
from occplan.model.room import load_room
from occplan.model.scene import Scene
from occplan.tracking.likelihood import KnownPositions, camera_table
from occplan.tracking.proposal import RandomWaypointProposal, shadow_propagate, shadow_targets

ROOM = "rooms/paper-sim-open.toml"


@pytest.fixture(scope="module")
def scene():
    return Scene(load_room(ROOM), 4)


def test_targets_lie_in_the_shadow_that_explains_the_miss(scene):
    """Beside a person's shadow from camera j, the target is a point where the known person blocks
    j's view (KnownPositions: camera j's miss is then consistent); a point already in the shadow,
    a point out of reach, or a camera that detected the object get none."""
    cams = scene.cameras
    j = 0
    c = cams.positions[j]
    ahead = np.array([np.cos(cams.headings[j]), np.sin(cams.headings[j])])
    side = np.array([-ahead[1], ahead[0]])
    person = c + 20.0 * ahead
    half_d = 0.5 * scene.room.crowd.diameter
    edge = 35.0 * np.tan(np.arcsin(half_d / 20.0))  # the wedge's half-width 15 beyond
    beside = c + 35.0 * ahead + (edge + 0.3) * side  # just outside the wedge
    inside = c + 35.0 * ahead
    far = c + 35.0 * ahead + 30.0 * side
    pts = np.array([beside, inside, far])
    missing = np.zeros(len(cams), dtype=bool)
    missing[j] = True
    vis = np.ones((3, len(cams)), dtype=bool)
    delta, ok = shadow_targets(pts, cams.positions, missing, vis, person[None], half_d, 3.0)
    assert ok.tolist() == [True, False, False]
    target = beside + delta[0]
    assert np.linalg.norm(delta[0]) < 3.0
    seen = np.ones(len(cams), dtype=bool)
    seen[j] = False
    table = camera_table(cams)
    model = KnownPositions(person[None], 2.0 * half_d)
    one = np.ones((1, len(cams)), dtype=bool)
    blocked = np.isfinite(model.log_pattern(target[None], one, seen, table))[0]
    before = np.isfinite(model.log_pattern(beside[None], one, seen, table))[0]
    assert blocked and not before  # the perfect prior explains the miss at the target only
    _, ok_seen = shadow_targets(pts, cams.positions, ~missing, vis, person[None], half_d, 3.0)
    assert not ok_seen[0]


def _cloud(scene, n):
    """Parents: one mid-room walker, one heading into the outer wall (its steps get blocked)."""
    x = np.array([[50.0, 50.0], [99.3, 40.0]])
    tau = np.array([[80.0, 60.0], [140.0, 40.0]])
    s = np.array([1.0, 1.0])
    parents = np.repeat(np.arange(2), n // 2)
    return x, tau, s, parents


def test_weighted_shadow_cloud_is_unbiased(scene):
    """E_q[(p/q) f(x)] = E_p[f(x)]: the shadow-drawn positions weighted by exp(correction) have
    the plain transition's mean and second moment per parent (within 4 standard errors), while the
    same positions unweighted are far off (the test can tell a wrong weight)."""
    space = scene.object_space
    prop = RandomWaypointProposal(MotionParams(), space, 0.33)
    n = 200_000
    x, tau, s, parents = _cloud(scene, n)

    def shadow(m):
        delta = np.tile([0.5, 0.4], (len(m), 1))  # 2σ towards +x, +y: into the wall for parent 1
        return delta, m[:, 1] < 60.0

    rng = np.random.default_rng(4)
    xp, _, _, _ = prop.propagate(x, tau, s, parents, rng)
    xq, _, _, _, corr = shadow_propagate(prop, x, tau, s, parents, rng, shadow, 0.5)
    w = np.exp(corr)
    for k in range(2):
        sel = parents == k
        blocked = np.all(xq[sel] == x[k], axis=1)
        if k == 1:
            assert blocked.mean() > 0.2  # the wall blocks many shadow steps
        for f in (lambda v: v[:, 0], lambda v: v[:, 1], lambda v: v[:, 0] ** 2):
            fp, fq = f(xp[sel]), f(xq[sel])
            est = np.mean(w[sel] * fq)
            se = np.hypot(np.std(fp), np.std(w[sel] * fq)) / np.sqrt(sel.sum())
            assert abs(est - fp.mean()) < 4 * se
        if k == 0:
            bias = np.abs(xq[sel].mean(axis=0) - xp[sel].mean(axis=0)).max()
            assert bias > 0.1
    assert abs(np.mean(w) - 1.0) < 0.01  # E_q[p/q] = 1


def test_share_zero_is_the_plain_density(scene):
    space = scene.object_space
    prop = RandomWaypointProposal(MotionParams(), space, 0.33)
    x, tau, s, parents = _cloud(scene, 100)
    a = prop.propagate(x, tau, s, parents, np.random.default_rng(1))
    b = shadow_propagate(
        prop, x, tau, s, parents, np.random.default_rng(1), lambda m: (m, m[:, 0] > 0), 0.0
    )
    for u, v in zip(a, b[:4], strict=True):
        np.testing.assert_array_equal(u, v)
    assert not b[4].any()


def test_reseed_shadow_density_is_the_sampler_density():
    """The re-seed's shadow component: its density integrates to 1, and for the draws it makes,
    E_q[g / q] = ∫ g (g: the indicator of a box), i.e. the re-seed's weights are p/q."""
    from occplan.tracking.recovery import _draw_wedges, _wedge_density, shadow_wedges

    cams = np.array([[0.0, 0.0], [10.0, 0.0]])
    occ = np.array([[3.0, 4.0], [6.0, 2.0], [-2.0, 5.0]])
    wedges = shadow_wedges(cams, np.array([True, True]), occ, 0.8)
    assert len(wedges[1]) == 6
    reach = 12.0
    rng = np.random.default_rng(2)
    box = np.array([[-30.0, -30.0], [40.0, 40.0]])
    u = box[0] + (box[1] - box[0]) * rng.random((400_000, 2))
    integral = np.mean(_wedge_density(wedges, reach, u)) * np.prod(box[1] - box[0])
    assert abs(integral - 1.0) < 0.02
    draws = _draw_wedges(wedges, reach, 200_000, rng)
    q = _wedge_density(wedges, reach, draws)
    assert np.all(q > 0)
    g = np.all((draws >= [2.0, 3.0]) & (draws <= [8.0, 9.0]), axis=1)
    est = np.mean(g / q)
    ug = np.all((u >= [2.0, 3.0]) & (u <= [8.0, 9.0]), axis=1)
    exact = 36.0 * np.mean(_wedge_density(wedges, reach, u[ug]) > 0)  # area of the box in shadow
    assert abs(est - exact) < 0.05 * exact
