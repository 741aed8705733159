"""The plan at the scale of real buildings (issue 17): a hall of 40 candidate mounts.

A user planning a hall of hundreds of mounts waits for every camera count the planner screens; it
must screen only the counts the recommendation and its trade-offs need (not one set per N up to
the mount count), and recommend what screening every N would (the oracle below: the race with
every N placed and screened, as before issue 17)."""

from __future__ import annotations

import math

import pytest
from planner_fakes import FakeEvaluator

from occplan.engine.fidelity import fidelity_of
from occplan.model.room import Room, room_from_dict
from occplan.planning import candidates
from occplan.planning.configuration import Configuration
from occplan.planning.plan import plan
from occplan.planning.race import Race, run_race

W, H = 40.0, 25.0
GRID = 60


def hall(n: int = 40) -> Room:
    """n mounts evenly along the walls of a 40 m x 25 m hall with one column, aimed inwards."""
    per = 2 * (W + H)
    mounts = []
    for k in range(n):
        s = (k + 0.5) * per / n
        if s < W:
            p, d = (s, 0.0), (0.0, 1.0)
        elif s < W + H:
            p, d = (W, s - W), (-1.0, 0.0)
        elif s < 2 * W + H:
            p, d = (W - (s - W - H), H), (0.0, -1.0)
        else:
            p, d = (0.0, H - (s - 2 * W - H)), (1.0, 0.0)
        mounts.append(
            {"id": f"m{k + 1}", "position": list(p), "aim_at": [p[0] + d[0], p[1] + d[1]]}
        )
    return room_from_dict(
        {
            "format": "occplan-room/1",
            "name": "hall",
            "units": "m",
            "time_step_s": 1.0,
            "floor": {"outline": [[0, 0], [W, 0], [W, H], [0, H]]},
            "static_occluders": [
                {"name": "column", "polygon": [[19, 12], [21, 12], [21, 13], [19, 13]]}
            ],
            "camera_model": {
                "fov_deg": 100.0,
                "image_width_px": 1280,
                "sigma_pos": 0.05,
                "sigma_theta": 0.01,
                "sigma_read_px": 2.0,
                "max_range": 0,
                "cost": 1.0,
            },
            "mounts": mounts,
            "crowd": {"count": 30, "diameter": 0.5, "speed": 0.5, "motion_noise": 0.15},
            "target": {"speed": 0.5, "motion_noise": 0.15},
            "costs": {
                "currency": "unit",
                "prior_modes": [
                    {"mode": "none", "cost": 0.0},
                    {"mode": "sensors", "cost": 1.0, "sigma_v": 4.0},
                    {"mode": "sensors", "cost": 2.0, "sigma_v": 2.0},
                    {"mode": "perfect", "cost": 20.0},
                ],
            },
        },
        "<hall>",
    )


class OptimisticScreening(FakeEvaluator):
    """Screening runs (the quick fidelity's 200 steps) 20% below the refined runs: the set that
    looks clearly feasible at screening misses when refined, and the race must look further."""

    def __call__(self, room, requests):
        out = super().__call__(room, requests)
        screen_steps = fidelity_of("quick").planner.screen_steps
        fixed = []
        for r, s in zip(requests, out, strict=True):
            if r.steps == screen_steps:
                s = type(s)(tuple(0.8 * v for v in s.rmse_tr), s.rmse_occ, s.rmse_max)
            fixed.append(s)
        return fixed


def every_n_recommendation(room: Room, evaluator, target: float):
    """The oracle: every N placed and screened (the race without a cost floor), as before."""
    m = room.crowd.count
    ns = range(2, len(room.mounts) + 1)
    geo = candidates.placements(room, m, ns, GRID)
    priors = candidates.prior_options(room)
    configs = [Configuration(c, p) for c in geo.candidates for p in priors]
    race = Race(room, evaluator, fidelity_of("quick").planner, 0.95, target, (m,))
    return run_race(race, configs, ns, 4, lambda _m: None)


@pytest.fixture(scope="module")
def room() -> Room:
    return hall(40)


@pytest.mark.parametrize("evaluator_type", [FakeEvaluator, OptimisticScreening])
def test_a_40_mount_hall_gets_the_recommendation_screening_every_n_gives(room, evaluator_type):
    got = plan(room, 3.0, 30, fidelity="quick", evaluator=evaluator_type(), n_grid=GRID)
    want = every_n_recommendation(room, evaluator_type(), 3.0)
    assert want is not None and got.recommendation is not None
    assert got.recommendation.key == want.key
    assert math.isclose(got.recommendation.cost, want.cost)


def test_the_plan_screens_no_camera_count_the_recommendation_and_its_trade_offs_do_not_need(room):
    ev = FakeEvaluator()
    p = plan(room, 3.0, 30, fidelity="quick", evaluator=ev, n_grid=GRID)
    rec = p.recommendation
    assert rec is not None

    def floor(n: int) -> float:  # every mount costs 1: the cheapest N-camera configuration
        return n + min(o.cost(n) for o in p.priors)

    # the largest N a configuration as cheap as the recommendation could have, and one more for
    # the trade-offs (one camera more, the RMSE_occ needed at N + 1)
    needed = max(n for n in range(2, len(room.mounts) + 1) if floor(n) <= rec.cost) + 1
    asked = {r.cameras for r in ev.requests}
    assert max(len(c) for c in asked) <= needed + 1  # + 1: the one-camera-more edit of `needed`
    screened = {c.n_cameras for c in p.configurations if c.screen}
    assert max(screened) <= needed < len(room.mounts)
    assert rec.n_cameras + 1 in screened  # the trade-offs' N + 1 is there
    # and only those N were placed (one relaxation each)
    assert set(p.selections) == screened
