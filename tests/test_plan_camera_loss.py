"""The recommendation's N-1 table (planning.camera_loss): a loss gets as many runs as its verdict
needs, never more than the deployment's, and the verdicts are those of simulating every loss on all
of the deployment's runs."""

from __future__ import annotations

from planner_fakes import FakeEvaluator, paper_room

from occplan.engine.fidelity import STANDARD
from occplan.planning.camera_loss import LossCheck
from occplan.planning.candidates import CameraCandidate, PriorOption
from occplan.planning.configuration import Configuration
from occplan.planning.race import Race
from occplan.prior_spec import PriorSpec

IDS = ("c1", "c2", "c3", "c4", "c5", "c6")


def _setup(target: float, noise: float):
    room = paper_room()
    ev = FakeEvaluator(noise=noise)
    race = Race(room, ev, STANDARD.planner, 0.95, target, (40,))
    c = Configuration(
        CameraCandidate(IDS, ("test",), 6.0, 1.0), PriorOption(PriorSpec.of("none"), 0, 0)
    )
    race.refine([c], 8)  # a tightened recommendation: 8 runs
    rank = [(m, 10.0 - i) for i, m in enumerate(IDS)]
    return room, ev, race, c, rank


def _runs_per_loss(ev: FakeEvaluator, since: int) -> dict[tuple[str, ...], int]:
    most: dict[tuple[str, ...], int] = {}
    for r in ev.requests[since:]:
        most[r.cameras] = max(most.get(r.cameras, 0), r.runs)
    return most


def test_a_loss_whose_verdict_is_clear_is_not_simulated_on_all_the_deployments_runs():
    ev0 = FakeEvaluator()
    # the even mounts' losses sit just below the target (undecided), the odd ones' miss it
    target = 1.02 * ev0.true_mean(("c1", "c3", "c4", "c5", "c6"), "none", 40)
    room, ev, race, c, rank = _setup(target, 0.02)
    before = len(ev.requests)
    rows = LossCheck(race, lambda _ids: rank).table(c)
    runs = _runs_per_loss(ev, before)
    f = race.effort
    odd = [tuple(i for i in IDS if i != m) for m in ("c1", "c3", "c5")]
    even = [tuple(i for i in IDS if i != m) for m in ("c2", "c4", "c6")]
    assert all(runs[k] == f.min_runs for k in odd)  # above the target at once
    assert max(runs[k] for k in even) == 8  # straddling: up to the deployment's runs
    assert sum(runs.values()) < 6 * 8

    # the same verdicts as every loss on all 8 runs
    _, ev_full, race_full, c_full, _ = _setup(target, 0.02)
    full = LossCheck(race_full, lambda _ids: rank)._rows(c_full, len(IDS))
    assert [(r.camera, r.meets, r.simulated) for r in rows] == [
        (r.camera, r.meets, r.simulated) for r in full
    ]
    assert all(r.rmse_upper >= r.rmse_tr >= r.rmse_lower for r in rows)


def test_survive_camera_loss_reuses_a_table_loss_on_all_runs():
    room, ev, race, c, rank = _setup(100.0, 0.005)  # every loss clearly meets
    check = LossCheck(race, lambda _ids: rank)
    assert check(c)  # the two worst losses on all 8 runs
    before = len(ev.requests)
    rows = check.table(c)
    again = {r.cameras for r in ev.requests[before:]}
    assert tuple(i for i in IDS if i != rank[0][0]) not in again  # reused, not re-asked
    assert all(r.meets and r.simulated for r in rows)
