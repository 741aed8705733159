"""The race with a zone requirement judged on few steps (issue 14, K1): a small zone that the person
enters for a few steps in some runs and not at all in others. Before, a zone's DORI probability was
bounded by the mean of per-run shares (a run with 3 steps weighed as much as one with 30, a run that
never entered gave nothing), no configuration was ever shown to meet it at quick fidelity, and the
race refined every configuration to its max runs, then screened more camera counts.
"""

from __future__ import annotations

import numpy as np
from planner_fakes import FAST, FakeEvaluator, paper_placements, paper_room
from shapely.geometry import box
from test_requirements_plan import ZONE, fake_coverage, room_with

from occplan.engine.fidelity import QUICK
from occplan.model.requirements import Zone
from occplan.planning.evaluate import Samples
from occplan.planning.plan import plan

TARGET = 7.0
NEED = 0.8


def true_share(cams) -> float:
    """The zone's true DORI share: only sets of four or more cameras see faces there."""
    return 0.95 if len(cams) >= 4 else 0.6


class SmallZoneEvaluator(FakeEvaluator):
    """The fake's RMSE_tr; per run the person spends 0-14 steps in the zone (the world's: common
    to every configuration), in visits of 3 steps each seen or not with the set's true share."""

    def __call__(self, room, requests):
        out = []
        for r, s in zip(requests, super().__call__(room, requests), strict=True):
            zones = []
            for k in range(r.runs):
                rng = np.random.default_rng([k, r.steps])
                visits = int(rng.integers(0, 5))
                seen = rng.random(visits) < true_share(r.cameras)
                n = 3 * visits
                share = float(seen.mean()) if visits else float("nan")
                zones.append({ZONE: {"dori_probability": share, "steps": n}})
            out.append(Samples(s.rmse_tr, s.rmse_occ, s.rmse_max, zones=tuple(zones)))
        return out


def _all_seen(ids):
    """Static coverage: the zone's density reached everywhere (the static reach is not the point)."""
    return fake_coverage(ids)(ids)


def _plan(zones=()):
    ev = SmallZoneEvaluator()
    room = room_with(zones=zones) if zones else paper_room()
    kw = dict(FAST)
    if not zones:
        kw["placements"] = paper_placements(40, FAST["max_cameras"], FAST["n_grid"])
    p = plan(room, TARGET, 40, evaluator=ev, fidelity="quick", coverage=_all_seen, **kw)
    return p, ev


def test_a_noisy_zone_requirement_finishes_in_bounded_runs_and_recommends_a_set_meeting_it():
    zone = Zone(ZONE, box(20, 20, 35, 35), min_px_per_m=5.0, dori_probability=NEED)
    plain, ev0 = _plan()
    p, ev = _plan([zone])
    # bounded: at most the plain plan's runs plus one batch of configurations at max runs
    assert ev.computed <= ev0.computed + 4 * QUICK.planner.max_runs * 2 + 60, (
        ev.computed,
        ev0.computed,
    )
    if p.recommendation is not None:
        assert true_share(p.recommendation.mounts) >= NEED
        g = next(g for g in p.guarantees if g.kind == "zone_dori")
        assert g.lower >= NEED
    else:  # an explicit undecided outcome, stated on the configurations
        assert any("undecided" in c.note for c in p.configurations)


def test_zone_share_is_pooled_over_the_steps_of_all_runs():
    """A run with 3 steps weighs 3 steps: 28 of 30 steps seen -> 0.933, not the per-run mean."""
    z = (
        {ZONE: {"dori_probability": 1.0, "steps": 27}},
        {ZONE: {"dori_probability": 1 / 3, "steps": 3}},
    )
    s = Samples((1.0, 1.0), zones=z)
    m, lo, hi = s.metric_interval("zone_dori", 0.95, ZONE)
    assert abs(m - 28 / 30) < 1e-12 and 0 <= lo < m <= hi <= 1
    # seen in every step of every run still has a lower bound below 1 (the Wilson bound)
    s = Samples((1.0, 1.0), zones=({ZONE: {"dori_probability": 1.0, "steps": 5}},) * 2)
    assert s.metric_interval("zone_dori", 0.95, ZONE)[1] < 0.9
