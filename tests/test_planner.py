"""Planner: cost logic, racing, recommendation, infeasible case, Pareto front, Fig. 11 need.

Simulations are replaced by `FakeEvaluator`, a deterministic function of the configuration with
per-run noise shared across configurations (common random numbers), so the right answer is known.
"""

from __future__ import annotations

import math
import zlib
from functools import cache

import numpy as np
import pytest

from occplan.engine.sweep import canonical_prior, prior_sigma_v
from occplan.errors import InputError
from occplan.model.room import load_room, room_from_dict
from occplan.planning import plan as planner

ROOM = "rooms/paper-sim.toml"
FAST = {"max_cameras": 5, "n_grid": 60}


class FakeEvaluator:
    """RMSE_tr = (1.5 + 16/N²)(1 + 1.2 RMSE_occ/RMSE_max)(1 + M/80) x (1 + 0.3 x share of wall-
    midpoint mounts) x (1 + noise (common_r + own_r / 2)); RMSE_occ = 0.8 σ_v."""

    def __init__(self, noise: float = 0.005, rmse_max: float = 21.0) -> None:
        self.noise, self.rmse_max = noise, rmse_max
        self.requests: list[planner.EvalRequest] = []
        self.computed = 0

    def rmse_occ(self, prior: str) -> float:
        s = prior_sigma_v(prior)
        if s is None:
            return 0.5 * self.rmse_max  # visual hull
        return self.rmse_max if math.isinf(s) else min(0.8 * s, self.rmse_max)

    def true_mean(self, cams: tuple[str, ...], prior: str, m: int) -> float:
        n = len(cams)
        mid = sum(c[-1:] in "2468" for c in cams) / n
        occ = self.rmse_occ(prior)
        return (1.5 + 16 / n**2) * (1 + 1.2 * occ / self.rmse_max) * (1 + m / 80) * (1 + 0.3 * mid)

    def __call__(self, room, requests):
        out = []
        for r in requests:
            self.requests.append(r)
            self.computed += r.runs
            mu = self.true_mean(r.cameras, r.prior, r.n_occluders)
            vals = []
            for k in range(r.runs):
                common = np.random.default_rng(k).normal()
                key = zlib.crc32(repr((r.cameras, r.prior, r.n_occluders, r.steps, k)).encode())
                own = np.random.default_rng(key).normal()
                vals.append(mu * (1 + self.noise * (common + 0.5 * own)))
            occ = self.rmse_occ(r.prior)
            out.append(planner.Samples(tuple(vals), (occ,) * r.runs, self.rmse_max))
        return out


@cache
def room():
    return load_room(ROOM)


def run_plan(target, occluders=40, noise=0.005, **kw):
    ev = FakeEvaluator(noise)
    p = planner.plan(room(), target, occluders, evaluator=ev, **{**FAST, **kw})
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
    assert rec.upper(p.confidence) <= 4.55 and rec.status == "recommended"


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
    p = planner.plan(r, 4.55, 40, evaluator=ev, **FAST)
    assert [o.spec for o in p.priors] == ["none", "sigma-v=8", "perfect"]
    for c in p.configurations:
        cams = sum(100.0 + 10 * int(m[1:]) - 10 for m in c.mounts)
        fixed, per = {"none": (0, 0), "sigma-v=8": (50, 5), "perfect": (1000, 20)}[c.prior.spec]
        assert c.cost == pytest.approx(cams + fixed + per * c.n_cameras)
    d = p.to_dict()
    assert d["currency"] == "EUR"
    assert d["recommendation"]["cost"] == pytest.approx(p.recommendation.cost)
    # the recommendation is still the cheapest meeting the target with these prices
    truth = {c.key: worst_true(ev, c, p.crowd_levels) for c in p.configurations}
    ok = [c for c in p.configurations if truth[c.key] <= 4.55]
    assert p.recommendation.cost == pytest.approx(min(c.cost for c in ok))


def test_visual_hull_is_offered_only_when_available():
    specs = [o.spec for o in planner.prior_options(room(), visual_hull=False)]
    assert "visual-hull" not in specs
    assert specs == ["none", "sigma-v=16", "sigma-v=8", "sigma-v=4", "perfect"]
    assert "visual-hull" in [o.spec for o in planner.prior_options(room(), visual_hull=True)]
    for s in specs:
        assert canonical_prior(s) == s  # spelled as --prior takes it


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


def test_infeasible_target_reports_best_achievable_and_needs():
    p, ev = run_plan(1.0)
    assert not p.feasible and p.recommendation is None
    best = p.best_achievable
    assert best is not None and best.status == "best achievable"
    lowest = min(p.configurations, key=lambda c: worst_true(ev, c, p.crowd_levels))
    assert worst_true(ev, best, p.crowd_levels) <= worst_true(ev, lowest, p.crowd_levels) * 1.02
    assert p.needed and any("target of at least" in s for s in p.needed)
    assert any("--max-cameras" in s for s in p.needed)  # FAST limits to 5 of 8 mounts
    d = p.to_dict()
    assert d["feasible"] is False and d["recommendation"] is None
    assert d["best_achievable"]["mounts"] == list(best.mounts)


def test_racing_screens_refines_few_and_drops_only_clear_losers():
    p, ev = run_plan(4.55)
    fid = p.fidelity
    screens = [r for r in ev.requests if r.steps == fid.screen_steps]
    screened = [c for c in p.configurations if c.screen]
    assert len(screens) == len(screened)  # each screened once
    # A configuration is left out of screening only when (a) it costs more than one clearly meeting
    # the target at screening, (b) another camera set of its size is better at both extremes, or
    # (c) its own extremes decide it: perfect clearly misses, or none clearly meets the target.
    cut = min(c.cost for c in screened if c.screen[40].bounds(p.confidence)[1] <= 4.55)
    by_key = {c.key: c for c in p.configurations}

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
        assert c.status == "not screened"
        if c.cost > cut:
            reasons.add("cost")
            continue
        assert c.prior.spec not in ("none", "perfect")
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
        kinds = {c.prior.spec for c in screened if c.n_cameras == n}
        assert {"none", "perfect"} <= kinds
    refined = [c for c in p.configurations if c.refined]
    assert 0 < len(refined) < len(p.configurations) / 2
    for c in p.configurations:
        t = worst_true(ev, c, p.crowd_levels)
        if c.status == "infeasible":
            assert t > 4.55  # never drops one that actually meets the target
            lcb = c.screen[40].bounds(p.confidence)[0]
            assert lcb > 4.55 * (1 + fid.screen_slack)
        if c.status == "dominated":
            assert "costs no more" in c.note
    for c in refined:
        for s in c.refined.values():
            assert fid.min_runs <= s.runs <= fid.max_runs


def test_undecided_configurations_get_more_runs():
    # noisy runs and a target right at a configuration's mean: its CI straddles the target
    ev = FakeEvaluator(noise=0.08)
    target = ev.true_mean(("c1", "c3", "c5", "c7"), "sigma-v=8", 40) * 1.005
    p = planner.plan(room(), target, 40, evaluator=ev, **FAST)
    runs = [s.runs for c in p.configurations for s in c.refined.values()]
    assert max(runs) > p.fidelity.min_runs
    race_ok = planner._Race(room(), ev, p.fidelity, p.confidence, target, p.crowd_levels, print)
    for c in p.configurations:
        if c.refined and c.status != "sensitivity":
            assert (
                race_ok.decided(c) or max(s.runs for s in c.refined.values()) == p.fidelity.max_runs
            )


def test_paired_comparison_uses_common_random_numbers():
    rng = np.random.default_rng(0)
    common = rng.normal(size=5)
    a = planner.Samples(tuple(5.0 * (1 + 0.2 * common)))
    b = planner.Samples(tuple(5.1 * (1 + 0.2 * common)))
    # independent confidence intervals overlap, the paired difference is clear
    assert a.bounds(0.95)[1] > b.bounds(0.95)[0]
    assert planner.paired_better(a, b, 0.95)
    assert not planner.paired_better(b, a, 0.95)
    assert not planner.paired_better(planner.Samples((1.0,)), b, 0.95)  # one run decides nothing


def test_refined_configurations_beaten_on_the_same_seeds_stop_getting_runs():
    cands = planner.camera_candidates(
        room(), planner.placement.information_model(room(), 40, n_grid=40), [4]
    )
    cam = cands[0]
    none, vh, perfect = (
        planner.PriorOption("none", "none", 0, 0),
        planner.PriorOption("visual-hull", "visual-hull", 0, 0.05),
        planner.PriorOption("perfect", "perfect", 20, 0),
    )
    common = np.random.default_rng(1).normal(size=4)
    a = planner.Configuration(
        cam, none, refined={40: planner.Samples(tuple(3.0 * (1 + 0.3 * common)))}
    )
    b = planner.Configuration(
        cam, vh, refined={40: planner.Samples(tuple(3.5 * (1 + 0.3 * common)))}
    )
    c = planner.Configuration(
        cam, perfect, refined={40: planner.Samples(tuple(2.0 * (1 + 0.3 * common)))}
    )
    planner.prune_refined([a, b, c], 0.95)
    assert b.status == "dominated" and "costs no more" in b.note  # dearer and worse
    assert a.status != "dominated" and c.status != "dominated"  # c is dearer but better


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
    assert planner._largest_meeting([(0, 2.0), (10, 4.0), (20, 6.0)], 3.0) == pytest.approx(5.0)
    assert planner._largest_meeting([(0, 4.0), (10, 5.0)], 3.0) is None
    assert planner._largest_meeting([(0, 1.0), (21, 2.0)], 3.0) == 21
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
    less, more = p.neighbours["one_less"], p.neighbours["one_more"]
    assert less.n_cameras == rec.n_cameras - 1 and more.n_cameras == rec.n_cameras + 1
    assert less.prior.spec == more.prior.spec == rec.prior.spec
    assert less.refined and more.refined
    assert less.worst_mean() > rec.worst_mean() > more.worst_mean()


def test_json_shape_and_track_arguments():
    p, _ = run_plan(4.55)
    d = p.to_dict()
    for key in ("recommendation", "configurations", "pareto", "target_rmse", "fidelity", "room"):
        assert key in d
    r = d["recommendation"]
    for key in ("cameras", "mounts", "prior_mode", "cost", "rmse_tr", "rmse_tr_ci95", "occluders"):
        assert key in r
    assert r["cameras"] == len(r["mounts"]) and set(r["mounts"]) <= set(room().mount_ids)
    assert canonical_prior(r["prior_mode"]) == r["prior_mode"]
    lo, hi = r["rmse_tr_ci95"]
    assert lo <= r["rmse_tr"] <= hi
    assert d["fidelity"] == "standard" and d["target_rmse"] == 4.55
    assert len(d["configurations"]) == len(p.configurations)


def test_same_evaluations_give_the_same_plan():
    a, _ = run_plan(4.55)
    b, _ = run_plan(4.55)
    da, db = a.to_dict(), b.to_dict()
    for d in (da, db):
        d.pop("seconds")
    assert da == db


def test_input_errors():
    with pytest.raises(InputError, match="--target-rmse"):
        planner.plan(room(), -1, 40, evaluator=FakeEvaluator(), **FAST)
    with pytest.raises(InputError, match="--fidelity"):
        planner.fidelity_of("ultra")
    with pytest.raises(InputError, match="--occluders"):
        planner.parse_occluders("40:20", room())
    with pytest.raises(InputError, match="--occluders"):
        planner.parse_occluders("many", room())
    assert planner.parse_occluders("20:60", room()) == (20, 40, 60)
    assert planner.parse_occluders(None, room()) == (room().crowd.count,)


def test_paper_fidelity_is_the_papers_protocol():
    f = planner.FIDELITIES["paper"]
    assert (f.particles, f.steps) == (1000, 4000) and f.min_runs >= 5
    for f in planner.FIDELITIES.values():
        assert f.screen_steps < f.steps and f.min_runs <= f.max_runs


def stand_in_run(room, mounts, n_occluders, prior, steps, seed, settings):
    """A run function for the engine: the fake's mean with seed-dependent noise."""
    ev = FakeEvaluator()
    mu = ev.true_mean(tuple(m.id for m in mounts), prior, n_occluders)
    noise = np.random.default_rng(seed).normal()
    return {"rmse_tr": mu * (1 + 0.01 * noise), "rmse_occ": ev.rmse_occ(prior), "rmse_max": 21.0}


def test_a_repeated_plan_reuses_the_results_store(tmp_path):
    from occplan.engine.executors import LocalExecutor
    from occplan.engine.store import open_store

    results = []
    for _ in range(2):
        with open_store(tmp_path / "r.sqlite") as st, LocalExecutor(1) as ex:
            ev = planner.EngineEvaluator(store=st, executor=ex, run_fn=stand_in_run)
            p = planner.plan(room(), 4.55, 40, evaluator=ev, max_cameras=4, n_grid=60)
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
    p = planner.plan(r, 8.0, None, evaluator=ev, max_cameras=3, n_grid=40)
    d = p.to_dict()
    chosen = d["recommendation"] or d["best_achievable"]
    assert chosen is not None and set(chosen["mounts"]) <= set(r.mount_ids)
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
    tiny = planner.Fidelity("tiny", 60, 40, 3, 80, 60, 3, 3, 0.5, 0.3, False)
    with open_store(tmp_path / "s.sqlite") as st, LocalExecutor(1) as ex:
        ev = planner.EngineEvaluator(store=st, executor=ex)
        p = planner.plan(r, 50.0, 10, evaluator=ev, max_cameras=2, fidelity=tiny, n_grid=40)
    assert p.feasible  # 50 units is within reach of anything
    rec = p.recommendation
    assert rec.n_cameras == 2 and rec.prior.spec == "none"  # the cheapest
    s = rec.refined[10]
    assert s.runs == 3 and all(math.isfinite(x) and x > 0 for x in s.rmse_tr)
    assert math.isfinite(s.rmse_max) and s.rmse_max > 0


def test_odd_rooms_one_mount_and_only_sensor_priors():
    d = room().to_dict()
    d["mounts"] = d["mounts"][:1]
    d["camera_sets"] = []
    d["costs"]["prior_modes"] = [{"mode": "sensors", "sigma_v": 4, "cost": 1}]
    r = room_from_dict(d)
    p = planner.plan(r, 100.0, 10, evaluator=FakeEvaluator(), n_grid=40)
    assert p.feasible and p.recommendation.mounts == ("c1",)
    assert p.recommendation.prior.spec == "sigma-v=4"
    assert p.neighbours == {"one_less": None, "one_more": None}
