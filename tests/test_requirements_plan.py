"""The planner with requirements (issue 14): each kind of requirement in a plan built so that only
one camera set meets it, the binding requirement, survive_camera_loss and the N-1 table, the plan
JSON, and a plan without requirements that stays today's plan.

Simulation is not the point here: `ReqEvaluator` (the planner fakes' evaluator) adds a P95 error,
a track loss and a zone per run, and `fake_coverage` stands in for the static coverage, each good
only for the camera set `GOOD`.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from planner_fakes import FAST, FakeEvaluator, paper_placements, paper_room
from shapely.geometry import box

from occplan.errors import ParameterError
from occplan.model.coverage import CoverageSummary, ZoneCoverage
from occplan.model.requirements import Coverage, Requirements, Zone
from occplan.output.serialise import plan_to_dict
from occplan.planning.evaluate import Samples
from occplan.planning.plan import plan
from occplan.planning.status import Status

TARGET = 7.0  # a plain plan: 3 cameras; the good set (5 cameras) meets it with the visual hull
ZONE = "door"


def good_set() -> tuple[str, ...]:
    """A camera set of the paper room's FAST candidates that a plain plan does not recommend:
    the optimised 5-camera selection."""
    return paper_placements().selections[5].mount_ids


class ReqEvaluator(FakeEvaluator):
    """The fake's RMSE_tr; P95 = 1.5 RMSE_tr for `good`, 4 RMSE_tr for every other set; the zone's
    DORI probability 0.97 for `good`, 0.5 otherwise; track loss 1% / 20%."""

    def __init__(self, good: tuple[str, ...], noise: float = 0.005) -> None:
        super().__init__(noise)
        self.good = tuple(sorted(good))

    def is_good(self, cams) -> bool:
        return tuple(sorted(cams)) == self.good

    def __call__(self, room, requests):
        out = []
        for r, s in zip(requests, super().__call__(room, requests), strict=True):
            g = self.is_good(r.cameras)
            k = 1.5 if g else 4.0
            p95 = tuple(k * v for v in s.rmse_tr)
            zone = {ZONE: {"rmse": s.mean, "p95": k * s.mean, "steps": 50}}
            zones = tuple(
                {ZONE: dict(zone[ZONE], dori_probability=(0.97 if g else 0.5) + 0.001 * i)}
                for i in range(s.runs)
            )
            loss = tuple((0.01 if g else 0.2) for _ in s.rmse_tr)
            out.append(replace(s, p95_error=p95, track_loss=loss, zones=zones))
        return out


def fake_coverage(good: tuple[str, ...], *, blind=(0.02, 0.2), k2=(0.9, 0.3), zone_min=(2, 1)):
    """A coverage function: `good` gets the first value of each pair, every other set the second."""
    good = tuple(sorted(good))

    def summary(ids):
        i = 0 if tuple(sorted(ids)) == good else 1
        return CoverageSummary(
            blind_fraction=blind[i],
            k_fractions={1: 1 - blind[i], 2: k2[i], 3: k2[i] / 2, 4: 0.0},
            zones={ZONE: ZoneCoverage(zone_min[i], None, None)},
            cameras=tuple(ids),
        )

    return summary


def run(room=None, *, good=None, coverage=None, **kw):
    room = room or paper_room()
    good = good or good_set()
    ev = ReqEvaluator(good)
    kw = {**FAST, **kw}
    if room is paper_room():
        kw["placements"] = paper_placements(40, FAST["max_cameras"], FAST["n_grid"])
    p = plan(room, kw.pop("target_rmse", TARGET), 40, evaluator=ev, coverage=coverage, **kw)
    return p, ev


def room_with(requirements=None, zones=()):
    r = paper_room()
    return replace(r, requirements=requirements or r.requirements, zones=tuple(zones))


def door_zone(**kw) -> Zone:
    return Zone(ZONE, box(1, 1, 5, 5), **kw)


def _assert_only_good_recommended(p, good):
    assert p.feasible, [(c.label, c.status, c.note) for c in p.configurations if c.refined]
    assert tuple(sorted(p.recommendation.mounts)) == tuple(sorted(good))


def test_a_plain_plan_recommends_another_set_than_the_good_one():
    """The premise of the tests below: without requirements the good set is not the answer."""
    p, _ = run(coverage=fake_coverage(good_set()))
    assert p.feasible and tuple(sorted(p.recommendation.mounts)) != tuple(sorted(good_set()))


def test_p95_requirement_recommends_the_only_set_meeting_it():
    good = good_set()
    p, ev = run(p95_error=1.6 * TARGET, coverage=fake_coverage(good))
    _assert_only_good_recommended(p, good)
    g = next(g for g in p.guarantees if g.kind == "p95_error")
    assert g.required == pytest.approx(1.6 * TARGET) and g.met and g.simulated
    assert g.upper >= g.value  # judged by its upper bound
    # every refined set that meets RMSE_tr but not P95 misses the target, saying why
    others = [
        c for c in p.configurations if c.status is Status.MISSES_TARGET and not ev.is_good(c.mounts)
    ]
    assert all("P95" in c.note for c in others if c.upper(p.confidence) <= TARGET)


def test_blind_floor_requirement_recommends_the_only_set_meeting_it():
    good = good_set()
    p, _ = run(max_blind_fraction=0.05, coverage=fake_coverage(good))
    _assert_only_good_recommended(p, good)
    g = next(g for g in p.guarantees if g.kind == "blind_fraction")
    assert g.required == 0.05 and g.value == 0.02 and not g.simulated and g.met
    dropped = [c for c in p.configurations if "static coverage misses blind floor" in c.note]
    assert dropped and all(not c.screen for c in dropped)  # never simulated


def test_k_coverage_requirement_recommends_the_only_set_meeting_it():
    good = good_set()
    room = room_with(Requirements(min_coverage=Coverage(2, 0.8)))
    p, _ = run(room, coverage=fake_coverage(good))
    _assert_only_good_recommended(p, good)
    ks = {g.requirement: g for g in p.guarantees if g.kind == "k_coverage"}
    assert set(ks) == {"1-coverage", "2-coverage", "3-coverage"}
    assert ks["2-coverage"].required == 0.8 and ks["2-coverage"].met
    assert ks["1-coverage"].required is None  # reported, not required


def test_zone_min_cameras_recommends_the_only_set_meeting_it():
    good = good_set()
    p, _ = run(room_with(zones=[door_zone(min_cameras=2)]), coverage=fake_coverage(good))
    _assert_only_good_recommended(p, good)
    g = next(g for g in p.guarantees if g.kind == "zone_min_cameras")
    assert g.zone == ZONE and g.value == 2 and g.met


def test_zone_dori_requirement_recommends_the_only_set_meeting_it():
    good = good_set()
    # a density every camera reaches over the zone (the static reach is not the point here)
    zone = Zone(ZONE, box(20, 20, 35, 35), min_px_per_m=5.0, dori_probability=0.9)
    p, _ = run(room_with(zones=[zone]), coverage=fake_coverage(good))
    _assert_only_good_recommended(p, good)
    g = next(g for g in p.guarantees if g.kind == "zone_dori")
    assert g.sense.value == ">=" and g.lower <= g.value and g.lower >= 0.9  # by its lower bound
    assert "5 px/m" in g.requirement


def test_binding_is_the_requirement_with_the_smallest_relative_margin():
    good = good_set()
    p, _ = run(p95_error=1.6 * TARGET, max_blind_fraction=0.05, coverage=fake_coverage(good))
    req = [g for g in p.guarantees if g.required is not None]
    assert len(req) >= 3
    binding = [g for g in p.guarantees if g.binding]
    assert binding == [p.binding]
    assert p.binding.relative_margin == min(g.relative_margin for g in req)


def test_survive_camera_loss_needs_a_set_whose_every_loss_still_meets():
    cover = fake_coverage(good_set(), blind=(0.1, 0.1), k2=(0.5, 0.5), zone_min=(1, 1))
    plain, ev = run(coverage=cover, target_rmse=4.5)
    p, ev = run(coverage=cover, target_rmse=4.5, survive_camera_loss=True)
    assert plain.feasible and p.feasible
    rec = p.recommendation
    assert rec.n_cameras > plain.recommendation.n_cameras or rec.cost > plain.recommendation.cost
    # the N-1 table: every camera, simulated (at most 6 cameras), each loss meeting the target
    assert [x.camera for x in p.camera_loss] and {x.camera for x in p.camera_loss} == set(
        rec.mounts
    )
    assert all(x.simulated and x.meets for x in p.camera_loss)
    for x in p.camera_loss:
        rest = tuple(m for m in rec.mounts if m != x.camera)
        assert ev.true_mean(rest, rec.prior.spec, 40) <= 4.5
    # the plain recommendation fails with some camera out
    assert not all(x.meets for x in plain.camera_loss)


def test_a_plan_without_requirements_reports_coverage_and_camera_loss_but_keeps_its_json():
    cover = fake_coverage(good_set())
    p, _ = run(coverage=cover)
    kinds = [g.kind for g in p.guarantees]
    assert kinds.count("k_coverage") == 3 and "blind_fraction" in kinds
    assert all(g.required is None for g in p.guarantees if g.kind != "rmse_tr")
    assert p.binding is not None and p.binding.kind == "rmse_tr"
    assert len(p.camera_loss) == p.recommendation.n_cameras
    doc = plan_to_dict(p)
    assert "guarantees" not in doc and "camera_loss" not in doc  # the README plan's document


def test_plan_json_carries_requirements_guarantees_binding_and_options():
    p, _ = run(p95_error=1.6 * TARGET, coverage=fake_coverage(good_set()))
    doc = plan_to_dict(p)
    assert doc["requirements"]["p95_error"] == pytest.approx(1.6 * TARGET)
    assert doc["binding"] == p.binding.requirement
    assert {g["kind"] for g in doc["guarantees"]} >= {"rmse_tr", "p95_error", "blind_fraction"}
    assert [r["camera"] for r in doc["camera_loss"]] == [x.camera for x in p.camera_loss]
    dep = doc["deployment"]
    assert [d["camera"] for d in dep] == list(p.recommendation.mounts)
    assert all({"model_id", "model_name", "heading_deg", "height", "mount"} <= set(d) for d in dep)


@pytest.mark.parametrize(
    ("kwargs", "parameter"),
    [
        ({"p95_error": -1.0}, "p95_error"),
        ({"max_blind_fraction": 1.5}, "max_blind_fraction"),
        ({"target_rmse": None}, "target_rmse"),
    ],
)
def test_bad_requirements_name_the_parameter(kwargs, parameter):
    with pytest.raises(ParameterError) as e:
        run(**{"target_rmse": TARGET, **kwargs})
    assert e.value.parameter == parameter


def test_the_rooms_target_is_used_when_none_is_given():
    room = room_with(Requirements(target_rmse=TARGET))
    p, _ = run(room, target_rmse=None, coverage=fake_coverage(good_set()))
    assert p.target_rmse == TARGET and p.requirements.target_rmse == TARGET


def test_samples_bound_each_metric_by_its_own_runs():
    s = Samples((1.0, 1.2, 1.1), p95_error=(2.0, 2.4, 2.2), zones=({"a": {"p95": 3.0}},) * 3)
    m, lo, hi = s.metric_interval("p95_error", 0.95)
    assert m == pytest.approx(2.2) and lo < m < hi
    assert s.metric_interval("zone_p95", 0.95, "a")[0] == 3.0
    assert all(math.isnan(v) for v in s.metric_interval("track_loss", 0.95))


def test_the_n_minus_1_table_of_a_large_deployment_simulates_the_two_worst_losses():
    from occplan.engine.fidelity import QUICK
    from occplan.planning.camera_loss import LOSSES_SIMULATED, LossCheck
    from occplan.planning.candidates import CameraCandidate, PriorOption
    from occplan.planning.configuration import Configuration
    from occplan.planning.race import Race
    from occplan.prior_spec import PriorSpec

    room = paper_room()
    ev = FakeEvaluator()
    race = Race(room, ev, QUICK.planner, 0.95, 10.0, (40,))
    ids = room.mount_ids[:7]
    c = Configuration(
        CameraCandidate(ids, ("test",), 7.0, 1.0), PriorOption(PriorSpec.of("none"), 0, 0)
    )
    race.refine([c], 3)
    rank = [(m, 10.0 - i) for i, m in enumerate(reversed(ids))]  # worst first: the last mount
    check = LossCheck(race, lambda _ids: rank)
    before = len(ev.requests)
    rows = check.table(c)
    assert [r.camera for r in rows] == [m for m, _ in rank]
    assert [r.simulated for r in rows] == [True] * LOSSES_SIMULATED + [False] * 5
    simulated = {r.cameras for r in ev.requests[before:]}
    assert simulated == {tuple(i for i in ids if i != m) for m, _ in rank[:LOSSES_SIMULATED]}
    assert all(math.isnan(r.rmse_tr) and r.predicted_rmse > 0 for r in rows if not r.simulated)
    assert all(r.meets for r in rows)  # the fake's 6-camera sets meet RMSE_tr 10
    assert check(c) and check.known(c) is True
    assert len(ev.requests) == before + LOSSES_SIMULATED  # survival reused the table's runs
