"""Planner: cost logic, racing, recommendation, infeasible case, Pareto front, Fig. 11 need.

Simulations are replaced by `FakeEvaluator`, a deterministic function of the configuration with
per-run noise shared across configurations (common random numbers), so the right answer is known.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from planner_fakes import (
    FAST,
    FakeEvaluator,
    SpreadEvaluator,
    paper_placements,
    paper_room,
    stand_in_run,
)
from scipy import stats

from occplan.engine.fidelity import FIDELITIES, QUICK, PlannerEffort
from occplan.engine.stats import t_interval
from occplan.errors import ParameterError
from occplan.model.room import load_room, room_from_dict
from occplan.output.serialise import plan_to_dict
from occplan.planning import placement
from occplan.planning.candidates import PriorOption, camera_candidates, prior_options
from occplan.planning.configuration import Configuration
from occplan.planning.evaluate import EngineEvaluator, Samples
from occplan.planning.plan import parse_occluders, plan
from occplan.planning.race import Race, paired_better, prune_refined
from occplan.planning.status import TRANSITIONS, IllegalTransition, Status
from occplan.planning.tradeoffs import Advice, Need
from occplan.prior_spec import PriorMode, PriorSpec, parse_prior

room = paper_room


def run_plan(target, occluders=40, noise=0.005, **kw):
    """A FAST plan of the paper room with the fake (step 1's geometry shared by the session)."""
    ev = FakeEvaluator(noise)
    m = max(parse_occluders(occluders, room()))
    geometry = paper_placements(m, FAST["max_cameras"], FAST["n_grid"])
    p = plan(room(), target, occluders, evaluator=ev, placements=geometry, **{**FAST, **kw})
    return p, ev


def worst_true(ev, c, levels):
    return max(ev.true_mean(c.mounts, c.prior.spec, m) for m in levels)


def test_recommendation_is_the_cheapest_configuration_meeting_the_target():
    p, ev = run_plan(4.55)
    assert p.feasible
    rec = p.recommendation
    truth = {c.key: worst_true(ev, c, p.crowd_levels) for c in p.configurations}
    meeting = [c for c in p.configurations if truth[c.key] <= 4.55]
    assert truth[rec.key] <= 4.55
    assert rec.cost == pytest.approx(min(c.cost for c in meeting))
    # among equally cheap ones it is the most accurate
    same = [c for c in meeting if c.cost == rec.cost]
    assert truth[rec.key] <= min(truth[c.key] for c in same) * 1.02
    assert rec.upper(p.confidence) <= 4.55 and rec.status is Status.RECOMMENDED


def test_costs_are_cameras_plus_prior_mode_fixed_and_per_camera():
    d = room().to_dict()
    for i, m in enumerate(d["mounts"]):
        m["cost"] = 100.0 + 10 * i
    d["costs"] = {
        "currency": "EUR",
        "prior_modes": [
            {"mode": "none"},
            {"mode": "sensors", "sigma_v": 8, "cost": 50, "cost_per_camera": 5},
            {"mode": "perfect", "cost": 1000, "cost_per_camera": 20},
        ],
    }
    r = room_from_dict(d)
    ev = FakeEvaluator()
    p = plan(r, 4.55, 40, evaluator=ev, **FAST)
    assert [o.spec for o in p.priors] == [
        PriorSpec(PriorMode.NONE),
        PriorSpec.sensors(8),
        PriorSpec(PriorMode.PERFECT),
    ]
    prices = {"none": (0, 0), "sigma-v=8": (50, 5), "perfect": (1000, 20)}
    for c in p.configurations:
        cams = sum(100.0 + 10 * int(m[1:]) - 10 for m in c.mounts)
        fixed, per = prices[str(c.prior.spec)]
        assert c.cost == pytest.approx(cams + fixed + per * c.n_cameras)
    d = plan_to_dict(p)
    assert d["currency"] == "EUR"
    assert d["recommendation"]["cost"] == pytest.approx(p.recommendation.cost)
    # the recommendation is still the cheapest meeting the target with these prices
    truth = {c.key: worst_true(ev, c, p.crowd_levels) for c in p.configurations}
    ok = [c for c in p.configurations if truth[c.key] <= 4.55]
    assert p.recommendation.cost == pytest.approx(min(c.cost for c in ok))


def test_prior_options_are_the_costs_table_as_specs():
    specs = [str(o.spec) for o in prior_options(room(), visual_hull=False)]
    assert specs == ["none", "sigma-v=16", "sigma-v=8", "sigma-v=4", "perfect"]
    assert "visual-hull" in [str(o.spec) for o in prior_options(room())]
    for o in prior_options(room()):
        assert parse_prior(str(o.spec)) == o.spec  # the costs table's `sensors` = `sigma-v=S`


def test_worst_crowd_size_governs_a_range():
    p, ev = run_plan(4.55, "10:70")
    assert p.crowd_levels == (10, 40, 70)
    rec = p.recommendation
    assert set(rec.refined) == {10, 40, 70}
    for s in rec.refined.values():
        assert s.bounds(p.confidence)[1] <= 4.55
    # a cheaper configuration that meets the target at 10 people but not at 70 is not chosen
    cheaper_at_10 = [
        c
        for c in p.configurations
        if c.cost < rec.cost and ev.true_mean(c.mounts, c.prior.spec, 10) <= 4.0
    ]
    assert cheaper_at_10, "the test needs a configuration good only for small crowds"
    assert rec.worst(p.confidence)[0] == 70
    sens = {c.prior.spec: c for c in p.sensitivity}
    assert set(sens[rec.prior.spec].refined) == {10, 40, 70}


def test_infeasible_target_reports_best_achievable_and_structured_advice():
    p, ev = run_plan(1.0)
    assert not p.feasible and p.recommendation is None
    best = p.best_achievable
    assert best is not None and best.status is Status.BEST_ACHIEVABLE
    lowest = min(p.configurations, key=lambda c: worst_true(ev, c, p.crowd_levels))
    assert worst_true(ev, best, p.crowd_levels) <= worst_true(ev, lowest, p.crowd_levels) * 1.02
    by_need = {a.need: a for a in p.advice}
    assert all(isinstance(a, Advice) for a in p.advice)
    assert by_need[Need.LOOSER_TARGET].target == pytest.approx(best.upper(p.confidence))
    assert by_need[Need.LOOSER_TARGET].target > 1.0
    # FAST considers 5 of the 8 mounts: more cameras, with both numbers
    assert by_need[Need.MORE_CAMERAS] == Advice(Need.MORE_CAMERAS, max_cameras=5, mounts=8)
    assert Need.MORE_MOUNTS not in by_need
    assert Need.BETTER_PRIORS not in by_need  # the costs table lists perfect priors
    d = plan_to_dict(p)
    assert d["feasible"] is False and d["recommendation"] is None
    assert d["best_achievable"]["mounts"] == list(best.mounts)
    assert len(d["needed"]) == len(p.advice)
    assert any("more than 5 cameras" in text for text in d["needed"])  # worded by the output


def test_racing_screens_refines_few_and_drops_only_clear_losers():
    p, ev = run_plan(4.55)
    fid = p.fidelity.planner
    screens = [r for r in ev.requests if r.steps == fid.screen_steps]
    screened = [c for c in p.configurations if c.screen]
    assert len(screens) == len(screened)  # each screened once
    assert all(isinstance(r.prior, PriorSpec) for r in ev.requests)
    # A configuration is left out of screening only when (a) it costs more than one clearly meeting
    # the target at screening, (b) another camera set of its size is better at both extremes, or
    # (c) its own extremes decide it: perfect clearly misses, or none clearly meets the target.
    cut = min(c.cost for c in screened if c.screen[40].bounds(p.confidence)[1] <= 4.55)
    by_key = {(c.mounts, str(c.prior.spec)): c for c in p.configurations}

    def extremes_mean(mounts, n):
        sets = {c.mounts for c in screened if c.n_cameras == n}
        kinds = [k for k in ("none", "perfect") if all(by_key[(s, k)].screen for s in sets)]
        return np.mean([by_key[(mounts, k)].screen[40].mean for k in kinds])

    def decided_by_extremes(mounts):
        lo = by_key[(mounts, "perfect")].screen
        hi = by_key[(mounts, "none")].screen
        return (lo and lo[40].bounds(p.confidence)[0] > 4.55 * (1 + fid.screen_slack)) or (
            hi and hi[40].bounds(p.confidence)[1] <= 4.55
        )

    reasons = set()
    for c in p.configurations:
        if c.screen:
            continue
        assert c.status is Status.NOT_SCREENED
        if c.cost > cut:
            reasons.add("cost")
            continue
        assert c.prior.spec.mode not in (PriorMode.NONE, PriorMode.PERFECT)
        if c.note.startswith("camera set"):
            reasons.add("other set")
            better = tuple(c.note.split()[2].split(","))
            assert extremes_mean(better, c.n_cameras) <= extremes_mean(c.mounts, c.n_cameras)
        else:
            reasons.add("extremes")
            assert decided_by_extremes(c.mounts)
    assert reasons == {"cost", "other set", "extremes"}
    # every N has a camera set screened with both extremes
    for n in range(2, 6):
        kinds = {str(c.prior.spec) for c in screened if c.n_cameras == n}
        assert {"none", "perfect"} <= kinds
    refined = [c for c in p.configurations if c.refined]
    assert 0 < len(refined) < len(p.configurations) / 2
    for c in p.configurations:
        t = worst_true(ev, c, p.crowd_levels)
        if c.status is Status.INFEASIBLE:
            assert t > 4.55  # never drops one that actually meets the target
            lcb = c.screen[40].bounds(p.confidence)[0]
            assert lcb > 4.55 * (1 + fid.screen_slack)
        if c.status is Status.DOMINATED:
            assert "costs no more" in c.note
    for c in refined:
        for s in c.refined.values():
            assert fid.min_runs <= s.runs <= fid.max_runs


def test_undecided_configurations_get_more_runs():
    # noisy runs and a target right at a configuration's mean: its CI straddles the target
    ev = FakeEvaluator(noise=0.08)
    target = ev.true_mean(("c1", "c3", "c5", "c7"), "sigma-v=8", 40) * 1.005
    p = plan(room(), target, 40, evaluator=ev, placements=paper_placements(), **FAST)
    effort = p.fidelity.planner
    runs = [s.runs for c in p.configurations for s in c.refined.values()]
    assert max(runs) > effort.min_runs
    race = Race(room(), ev, effort, p.confidence, target, p.crowd_levels)
    for c in p.configurations:
        if c.refined:
            assert race.decided(c) or max(s.runs for s in c.refined.values()) == effort.max_runs


def test_paired_comparison_uses_common_random_numbers():
    rng = np.random.default_rng(0)
    common = rng.normal(size=5)
    a = Samples(tuple(5.0 * (1 + 0.2 * common)))
    b = Samples(tuple(5.1 * (1 + 0.2 * common)))
    # independent confidence intervals overlap, the paired difference is clear
    assert a.bounds(0.95)[1] > b.bounds(0.95)[0]
    assert paired_better(a, b, 0.95)
    assert not paired_better(b, a, 0.95)
    assert not paired_better(Samples((1.0,)), b, 0.95)  # one run decides nothing
    # the paired difference is signed: a symmetric t-bound on a_r - b_r, not an error's interval
    d = np.subtract(a.rmse_tr, b.rmse_tr)
    assert t_interval(d, 0.95, two_sided=False, signed=True).upper < 0 < b.mean - a.mean


def test_a_plan_of_widely_spread_runs_reports_no_bound_below_zero():
    """Runs spread over a factor of ten: every interval and bound the plan reports (and decides
    on) stays at or above zero; the symmetric t-interval went below zero on these runs."""
    p = plan(
        room(), 4.55, 40, evaluator=SpreadEvaluator(0.8), placements=paper_placements(), **FAST
    )
    reported = [c for c in plan_to_dict(p)["configurations"] if c["rmse_tr_ci95"]]
    assert reported
    symmetric = []
    for c in reported:
        for row in c["by_crowd"]:
            x = row["rmse_tr_runs"]
            lo, hi = row["rmse_tr_ci95"]
            assert 0.0 < lo <= row["rmse_tr"] <= hi and row["rmse_tr"] <= row["rmse_tr_upper"]
            symmetric.append(np.mean(x) - stats.t.ppf(0.975, len(x) - 1) * stats.sem(x))
    assert min(symmetric) < 0.0
    for c in p.configurations:  # the decisions read the same one-sided bounds
        for s in c.results().values():
            assert (
                s.bounds(p.confidence)
                == t_interval(s.rmse_tr, p.confidence, two_sided=False).bounds
            )
            assert s.bounds(p.confidence)[0] >= 0.0


def test_refined_configurations_beaten_on_the_same_seeds_stop_getting_runs():
    model = placement.information_model(room(), 40, n_grid=40)
    cam = camera_candidates(room(), model, [4], {4: placement.select_cameras(model, 4)})[0]
    none, vh, perfect = (
        PriorOption(PriorSpec(PriorMode.NONE), 0, 0),
        PriorOption(PriorSpec(PriorMode.VISUAL_HULL), 0, 0.05),
        PriorOption(PriorSpec(PriorMode.PERFECT), 20, 0),
    )
    common = np.random.default_rng(1).normal(size=4)

    def refined(prior, mean):
        return Configuration(
            cam,
            prior,
            refined={40: Samples(tuple(mean * (1 + 0.3 * common)))},
            status=Status.REFINED,
        )

    a, b, c = refined(none, 3.0), refined(vh, 3.5), refined(perfect, 2.0)
    prune_refined([a, b, c], 0.95)
    assert b.status is Status.DOMINATED and "costs no more" in b.note  # dearer and worse
    assert a.status is Status.REFINED and c.status is Status.REFINED  # c is dearer but better


def test_pareto_front_is_non_dominated():
    p, _ = run_plan(4.55)
    front = p.pareto
    assert front == sorted(front, key=lambda c: c.cost)
    pts = [(c.cost, c.worst_mean()) for c in p.configurations if c.results()]
    for c in front:
        assert not any(
            (x <= c.cost and y < c.worst_mean()) or (x < c.cost and y <= c.worst_mean())
            for x, y in pts
        )
    for x, y in pts:
        assert any(c.cost <= x and c.worst_mean() <= y for c in front)


def test_required_rmse_occ_interpolates_the_curve():
    p, ev = run_plan(4.55)
    by_n = {r.n_cameras: r for r in p.required}
    assert set(by_n) == set(range(2, 6))
    for n, r in by_n.items():
        xs = [x for x, _ in r.curve]
        assert xs == sorted(xs) and xs[0] == 0.0 and xs[-1] == pytest.approx(21.0)
        # analytic: (1.5 + 16/N²)(1 + 1.2 x/21)(1.5)(1 + 0.3 mid) = 4.55, with the curve's camera set
        mid = sum(c[-1:] in "2468" for c in r.mounts) / n
        base = (1.5 + 16 / n**2) * 1.5 * (1 + 0.3 * mid)
        exact = (4.55 / base - 1) * 21 / 1.2
        if exact < 0:
            assert r.rmse_occ_needed is None
        elif exact >= 21:
            assert r.no_priors_needed
        else:
            # piecewise-linear through exact points of a linear curve: close, noise aside
            assert r.rmse_occ_needed == pytest.approx(exact, abs=0.6)
    # more cameras never need better priors
    needs = [by_n[n].rmse_occ_needed or 0.0 for n in sorted(by_n)]
    assert needs == sorted(needs)


def test_one_camera_more_and_less_keep_the_prior_mode():
    p, _ = run_plan(4.55)
    rec = p.recommendation
    less, more = p.neighbours.one_less, p.neighbours.one_more
    assert less.n_cameras == rec.n_cameras - 1 and more.n_cameras == rec.n_cameras + 1
    assert less.prior.spec == more.prior.spec == rec.prior.spec
    assert less.refined and more.refined
    assert less.worst_mean() > rec.worst_mean() > more.worst_mean()


def test_json_shape_and_track_arguments():
    p, _ = run_plan(4.55)
    d = plan_to_dict(p)
    for key in ("recommendation", "configurations", "pareto", "target_rmse", "fidelity", "room"):
        assert key in d
    r = d["recommendation"]
    for key in ("cameras", "mounts", "prior_mode", "cost", "rmse_tr", "rmse_tr_ci95", "occluders"):
        assert key in r
    assert r["cameras"] == len(r["mounts"]) and set(r["mounts"]) <= set(room().mount_ids)
    assert parse_prior(r["prior_mode"]) == p.recommendation.prior.spec  # as --prior takes it
    lo, hi = r["rmse_tr_ci95"]
    assert lo <= r["rmse_tr"] <= hi
    assert d["fidelity"] == "standard" and d["target_rmse"] == 4.55
    assert len(d["configurations"]) == len(p.configurations)


def test_same_evaluations_give_the_same_plan():
    a, _ = run_plan(4.55)
    b, _ = run_plan(4.55)
    da, db = plan_to_dict(a), plan_to_dict(b)
    for d in (da, db):
        d.pop("seconds")
    assert da == db


@pytest.mark.parametrize(
    ("kwargs", "parameter"),
    [
        ({"target_rmse": -1}, "target_rmse"),
        ({"target_rmse": math.nan}, "target_rmse"),
        ({"confidence": 1.0}, "confidence"),
        ({"occluders": "40:20"}, "occluders"),
        ({"occluders": [-1]}, "occluders"),
        ({"max_cameras": 0}, "max_cameras"),
        ({"fidelity": "ultra"}, "fidelity"),
    ],
)
def test_bad_input_names_the_parameter_not_a_flag(kwargs, parameter):
    args = {"target_rmse": 4.0, "occluders": 40, **kwargs}
    with pytest.raises(ParameterError) as err:
        plan(
            room(),
            args.pop("target_rmse"),
            args.pop("occluders"),
            evaluator=FakeEvaluator(),
            **args,
        )
    assert err.value.parameter == parameter and "--" not in str(err.value)


def test_parse_occluders():
    assert parse_occluders("20:60", room()) == (20, 40, 60)
    assert parse_occluders(" 40 ", room()) == (40,)
    assert parse_occluders(None, room()) == (room().crowd.count,)
    with pytest.raises(ParameterError, match="not a number"):
        parse_occluders("many", room())


def test_a_plan_is_refused_placements_made_for_another_question():
    with pytest.raises(ParameterError, match="placements"):
        plan(room(), 4.0, 60, evaluator=FakeEvaluator(), placements=paper_placements(40), **FAST)
    with pytest.raises(ParameterError, match="placements"):
        plan(room(), 4.0, 40, evaluator=FakeEvaluator(), placements=paper_placements(40, 4), **FAST)


def test_passing_step_one_changes_nothing():
    fresh = plan(room(), 4.55, 40, evaluator=FakeEvaluator(), **FAST)
    reused, _ = run_plan(4.55)
    a, b = plan_to_dict(fresh), plan_to_dict(reused)
    a.pop("seconds"), b.pop("seconds")
    assert a == b


def test_status_moves_only_along_the_transition_table():
    c = Configuration(paper_placements().candidates[0], prior_options(room())[0])
    assert c.status is Status.PENDING
    with pytest.raises(IllegalTransition):
        c.advance(Status.RECOMMENDED)  # never recommended without being screened and refined
    assert c.status is Status.PENDING
    for step in (Status.SCREENED, Status.FINALIST, Status.REFINED, Status.MEETS_TARGET):
        c.advance(step)
    c.advance(Status.RECOMMENDED, "why")
    assert c.status is Status.RECOMMENDED and c.note == "why"
    with pytest.raises(IllegalTransition):
        c.advance(Status.DOMINATED)  # final
    # every state is reachable from `pending` (or is the sensitivity copies' own)
    seen, todo = {Status.PENDING}, [Status.PENDING]
    while todo:
        for nxt in TRANSITIONS[todo.pop()] - seen:
            seen.add(nxt)
            todo.append(nxt)
    assert seen | {Status.SENSITIVITY} == set(Status)


def test_every_status_a_plan_ends_in_was_reached_legally():
    """The plans of this module end in states the table allows (any illegal move would raise)."""
    for target in (4.55, 1.0):
        p, _ = run_plan(target)
        final = {c.status for c in p.configurations}
        assert Status.PENDING not in final and Status.SCREENED not in final
        assert Status.FINALIST not in final and Status.REFINED not in final
        assert {c.status for c in p.sensitivity} == {Status.SENSITIVITY}


def test_paper_fidelity_is_the_papers_protocol():
    f = FIDELITIES["paper"].planner
    assert (f.particles, f.steps) == (1000, 4000) and f.min_runs >= 5
    for fid in FIDELITIES.values():
        f = fid.planner
        assert f.screen_steps < f.steps and f.min_runs <= f.max_runs


def test_a_repeated_plan_reuses_the_results_store(tmp_path):
    from occplan.engine.executors import LocalExecutor
    from occplan.engine.store import open_store

    results = []
    for _ in range(2):
        with open_store(tmp_path / "r.sqlite") as st, LocalExecutor(1) as ex:
            ev = EngineEvaluator(store=st, executor=ex, run_fn=stand_in_run)
            p = plan(room(), 4.55, 40, evaluator=ev, max_cameras=4, n_grid=60)
            results.append((p, ev.computed, ev.cached))
    (p1, computed1, cached1), (p2, computed2, cached2) = results
    assert computed1 > 0 and computed2 == 0 and cached2 == computed1 + cached1
    assert p1.recommendation.key == p2.recommendation.key


@pytest.mark.parametrize(
    "path",
    [
        "rooms/l-shaped.toml",
        "rooms/paper-sim-open.toml",
        "rooms/paper-lab.toml",
        "rooms/airport-lounge.toml",
        "rooms/retail-store.toml",
    ],
)
def test_plans_every_sample_room(path):
    r = load_room(path)
    ev = FakeEvaluator()
    # a target between the best and worst the fake gives with three cameras
    p = plan(r, 8.0, None, evaluator=ev, max_cameras=3, n_grid=40)
    d = plan_to_dict(p)
    chosen = d["recommendation"] or d["best_achievable"]
    # cameras are the room's mounts, or options of them (issue 14), one per mount
    assert chosen is not None and set(chosen["mounts"]) <= set(p.room.mount_ids)
    sites = [p.room.mount(i).site_id for i in chosen["mounts"]]
    assert len(set(sites)) == len(sites) and set(sites) <= set(r.mount_ids)
    assert d["occluders"] == [r.crowd.count]
    assert all(c["mounts"] for c in d["configurations"])
    assert [s["cameras"] for s in d["placement"]] == [2, 3]


def test_plans_with_the_real_simulation(tmp_path):
    """End to end through the experiment engine and occplan.engine.run.run_once, at a tiny fidelity."""
    from occplan.engine.executors import LocalExecutor
    from occplan.engine.store import open_store

    d = load_room("rooms/paper-sim-open.toml").to_dict()
    d["costs"]["prior_modes"] = [{"mode": "none"}, {"mode": "perfect", "cost": 5}]
    r = room_from_dict(d)
    effort = PlannerEffort(60, 40, 3, 80, 60, 3, 3, 0.5, 0.3, False)
    tiny = replace(QUICK, name="tiny", planner=effort)
    with open_store(tmp_path / "s.sqlite") as st, LocalExecutor(1) as ex:
        ev = EngineEvaluator(store=st, executor=ex)
        p = plan(r, 50.0, 10, evaluator=ev, max_cameras=2, fidelity=tiny, n_grid=40)
    assert p.feasible  # 50 units is within reach of anything
    rec = p.recommendation
    assert rec.n_cameras == 2 and rec.prior.spec == PriorSpec(PriorMode.NONE)  # the cheapest
    s = rec.refined[10]
    assert s.runs == 3 and all(math.isfinite(x) and x > 0 for x in s.rmse_tr)
    assert math.isfinite(s.rmse_max) and s.rmse_max > 0


def test_odd_rooms_one_mount_and_only_sensor_priors():
    d = room().to_dict()
    d["mounts"] = d["mounts"][:1]
    d["camera_sets"] = []
    d["costs"]["prior_modes"] = [{"mode": "sensors", "sigma_v": 4, "cost": 1}]
    r = room_from_dict(d)
    p = plan(r, 100.0, 10, evaluator=FakeEvaluator(), n_grid=40)
    assert p.feasible and p.recommendation.mounts == ("c1",)
    assert p.recommendation.prior.spec == PriorSpec.sensors(4)
    assert p.neighbours.one_less is None and p.neighbours.one_more is None


class _ScriptedRuns:
    """Per-run RMSE_tr by prior mode (run r the r-th value), counting every run it is asked for."""

    def __init__(self, values):
        self.values, self.asked, self.computed, self.cached = values, [], 0, 0

    def __call__(self, room, requests):
        out = []
        for r in requests:
            self.asked.append((str(r.prior), r.runs))
            self.computed += r.runs
            out.append(Samples(tuple(self.values[str(r.prior)][: r.runs])))
        return out


def _one_set_group(ev, target=3.0):
    from occplan.planning.candidates import CameraCandidate
    from occplan.planning.race import _screen_group

    r = room()
    cams = CameraCandidate(("c1", "c5"), ("optimised",), 2.0, 9.0)
    group = [Configuration(cams, p) for p in prior_options(r, True)]
    race = Race(r, ev, FIDELITIES["standard"].planner, 0.95, target, (40,))
    _screen_group(race, group, 2, 40, math.inf, lambda _m: None)
    return group


def test_perfect_priors_get_more_screening_runs_before_the_dearer_modes_are_screened():
    """Perfect priors whose three screening runs miss the target on the mean but do not yet show it
    by their lower bound get three more (the same seeds' next runs); when those show perfect
    priors clearly missing, no other mode of the camera set is simulated."""
    high = [20.0, 1.0, 18.0, 17.0, 19.0, 18.0]  # 3 runs: LCB below 3.75; 6 runs: above
    vals = {str(p.spec): [26.0] * 6 for p in prior_options(room(), True)}
    vals |= {"none": [30.0] * 6, "perfect": high}
    ev = _ScriptedRuns(vals)
    group = _one_set_group(ev)
    perfect = next(c for c in group if c.mode is PriorMode.PERFECT)
    limit = 3.0 * (1 + FIDELITIES["standard"].planner.screen_slack)
    assert Samples(tuple(high[:3])).bounds(0.95)[0] <= limit < perfect.screen[40].bounds(0.95)[0]
    assert perfect.screen[40].runs == 6
    assert {p for p, _ in ev.asked} == {"none", "perfect"}  # no other mode simulated
    others = [c for c in group if c.mode not in (PriorMode.NONE, PriorMode.PERFECT)]
    assert others and all(c.status is Status.NOT_SCREENED for c in others)
    # perfect priors near the target: no extra runs, every mode screened as before
    ev = _ScriptedRuns({k: [2.5, 3.0, 2.8, 2.9, 2.7, 2.6] for k in vals})
    group = _one_set_group(ev)
    assert all(c.screen[40].runs == 3 for c in group)
    assert sum(runs for _, runs in ev.asked) == 3 * len(group)


class _StagedRuns:
    """Per-run RMSE_tr by (camera set, prior mode) and stage: screening runs (the effort's
    `screen_steps`) and refined runs differ, as short runs can rank two configurations otherwise."""

    def __init__(self, effort, screen, refined):
        self.effort, self.screen, self.refined = effort, screen, refined
        self.computed, self.cached = 0, 0

    def __call__(self, room, requests):
        out = []
        for r in requests:
            stage = self.screen if r.steps == self.effort.screen_steps else self.refined
            self.computed += r.runs
            out.append(Samples(tuple(stage[(r.cameras, str(r.prior))][: r.runs])))
        return out


def _race_two_sets(refined_b):
    """Two 2-camera sets costing the same: A's perfect priors clearly beat B's at screening (so B is
    dominated there), then A misses the target of 3 when refined; B's refined runs are `refined_b`."""
    from occplan.planning.candidates import CameraCandidate
    from occplan.planning.race import recommend, run_race

    effort = FIDELITIES["quick"].planner
    a_set = CameraCandidate(("c1", "c5"), ("optimised",), 2.0, 9.0)
    b_set = CameraCandidate(("c3", "c7"), ("optimised",), 2.0, 9.5)
    wiggle = [0.0, 0.05, -0.03, 0.02, -0.04, 0.01, 0.03, -0.02, 0.04, -0.01] * 3
    screen = {
        (a_set.mounts, "perfect"): [2.0 + w for w in wiggle],
        (b_set.mounts, "perfect"): [2.6 + 1.5 * w for w in wiggle],
        (a_set.mounts, "none"): [9.0 + w for w in wiggle],
        (b_set.mounts, "none"): [9.1 + w for w in wiggle],
    }
    refined = {
        (a_set.mounts, "perfect"): [4.0 + w for w in wiggle],
        (b_set.mounts, "perfect"): [refined_b + 1.5 * w for w in wiggle],
        (a_set.mounts, "none"): [9.0 + w for w in wiggle],
        (b_set.mounts, "none"): [9.1 + w for w in wiggle],
    }
    ev = _StagedRuns(effort, screen, refined)
    priors = [
        p for p in prior_options(room()) if p.spec.mode in (PriorMode.NONE, PriorMode.PERFECT)
    ]
    configs = [Configuration(s, p) for s in (a_set, b_set) for p in priors]
    race = Race(room(), ev, effort, 0.95, 3.0, (40,))
    best = run_race(race, configs, [2], 4, lambda _m: None)
    rec, _ = recommend(race, configs, best, lambda _m: None)
    pick = {(c.mounts, c.mode): c for c in configs}
    return rec, pick[a_set.mounts, PriorMode.PERFECT], pick[b_set.mounts, PriorMode.PERFECT]


def test_a_configuration_dominated_by_one_that_misses_when_refined_is_raced_again():
    """B is dominated at screening by A (costing no more, paired better on the screening runs); A
    then misses the target when refined and B meets it: the plan recommends B (before reopening it
    recommended nothing). The reopened B says why, and is reopened once for A."""
    rec, a, b = _race_two_sets(refined_b=2.2)
    assert rec is b
    assert a.status is Status.DOMINATED and a.dominated_by is b  # B's refined runs beat A's
    assert "reopened: " + a.label + ", which dominated it, misses the target" in b.note
    assert b.note.startswith("screening: " + a.label)  # the first reason is kept
    assert b.reopened_for == [a] and b.dominated_by is None
    assert b.screen[40].runs == FIDELITIES["quick"].planner.screen_runs  # its runs kept


def test_reopening_cannot_loop_when_the_reopened_one_misses_too():
    """B reopened and then beaten on the refined runs by A, which dominated it: A cannot dominate it
    again; the race ends with both judged as missing the target."""
    rec, a, b = _race_two_sets(refined_b=4.6)
    assert rec is None
    assert b.reopened_for == [a]
    assert {a.status, b.status} <= {Status.MISSES_TARGET, Status.BEST_ACHIEVABLE}
