"""Step 4 beside the recommendation (issue 14): "one camera less / one more" as edits of the
recommended deployment, and the predicted error map's calibration against the simulation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from planner_fakes import FakeEvaluator, paper_room

from occplan.engine.fidelity import fidelity_of
from occplan.planning import candidates, placement, tradeoffs
from occplan.planning.configuration import Configuration
from occplan.planning.race import Race


@pytest.fixture(scope="module")
def setting():
    room = paper_room()
    model = placement.information_model(room, 40, n_grid=60)
    prior = candidates.prior_options(room)[0]
    return room, model, prior


def _config(room, model, prior, ids, source="set"):
    return Configuration(candidates.camera_candidate(room, model, ids, (source,)), prior)


def _race(room):
    effort = fidelity_of("quick").planner
    return Race(room, FakeEvaluator(), effort, 0.95, 3.0, (40,))


def test_neighbours_are_edits_of_the_recommendation_not_other_sets(setting):
    """The race's best 3- and 5-camera sets share little with the chosen four midpoint mounts;
    the neighbours are still the chosen set minus one camera and plus one."""
    room, model, prior = setting
    race = _race(room)
    chosen = _config(room, model, prior, ("c2", "c4", "c6", "c8"))
    others = [
        _config(room, model, prior, ids)
        for ids in (("c1", "c3", "c5"), ("c1", "c3", "c5", "c7", "c8"), ("c2", "c4", "c6"))
    ]
    race.refine([chosen, *others], 2)
    nbs = tradeoffs.neighbours(race, [chosen, *others], chosen, model)
    less, more = nbs.one_less, nbs.one_more
    assert set(less.mounts) < set(chosen.mounts) and less.n_cameras == 3
    assert set(more.mounts) > set(chosen.mounts) and more.n_cameras == 5
    assert less.mounts == ("c2", "c4", "c6")  # the simulated edit, from the race
    # "one more" was not simulated: the information model's best addition, refined now
    add = placement.best_addition(model, chosen.mounts)[0]
    assert set(more.mounts) == {*chosen.mounts, add} and more.refined
    assert less.prior.spec == more.prior.spec == chosen.prior.spec


def test_one_less_drops_the_camera_whose_loss_hurts_least(setting):
    room, model, prior = setting
    race = _race(room)
    chosen = _config(room, model, prior, ("c1", "c3", "c4", "c5", "c7", "c8"))
    race.refine([chosen], 2)
    nbs = tradeoffs.neighbours(race, [chosen], chosen, model)
    ranking = placement.loss_ranking(model, chosen.mounts)
    least = ranking[-1][0]
    assert set(nbs.one_less.mounts) == set(chosen.mounts) - {least}
    assert nbs.one_less.refined and nbs.one_more.refined
    # the edit's predicted RMSE is the ranking's
    assert nbs.one_less.cameras.predicted_rmse == pytest.approx(ranking[-1][1])


def test_prediction_quality_gives_the_calibration_scale_and_its_spread():
    rng = np.random.default_rng(1)
    pred = np.linspace(2.0, 8.0, 12)
    noise = rng.normal(0, 0.1, 12)
    sim = 0.7 * pred * np.exp(noise - noise.mean())
    q = tradeoffs.quality_of(pred, sim)
    assert q.ratio == pytest.approx(0.7, rel=1e-12)
    assert q.spread == pytest.approx(math.exp(np.std(noise, ddof=1)), rel=1e-12)
    assert q.n == 12 and q.spearman > 0.9
    lo, hi = q.band
    assert lo < 0.7 < hi
    assert q.calibrate(4.0) == pytest.approx(2.8)
    # a bound whose pessimism grows with the error: the power law finds it, a scale cannot
    q = tradeoffs.quality_of(pred, 2.0 * pred**0.5)
    assert q.exponent == pytest.approx(0.5) and q.fit_spread == pytest.approx(1.0)
    assert q.spread > 1.1
    assert q.calibrated_rmse(9.0) == pytest.approx(6.0)


def test_advice_names_the_missed_requirement_when_rmse_is_met():
    """The best achievable meets RMSE_tr and misses a zone's DORI (the l-shaped room without its
    options): the advice names that, not 'a target of at least ...' or a smaller crowd."""
    from types import SimpleNamespace

    from occplan.output.words import API_WORDING
    from occplan.planning.configuration import Configuration
    from occplan.planning.tradeoffs import Need, what_is_needed

    best = Configuration.__new__(Configuration)
    best.note = "refined; misses zone 'entrance' DORI identify (250 px/m)"
    best.meets = lambda target, confidence: True  # RMSE_tr met by its bound
    race = SimpleNamespace(target=1.0, confidence=0.95, levels=(15,))
    room = SimpleNamespace(mounts=[object()] * 12)
    (first, *_) = what_is_needed(room, best, [], race, 6, [])
    assert first.need is Need.OTHER_REQUIREMENT
    text = API_WORDING.advice_text(first, "m")
    assert "zone 'entrance' DORI identify" in text and "at least" not in text
    best.note = "undecided after 4 runs (not shown to meet): zone 'tills' DORI identify"
    (first, *_) = what_is_needed(room, best, [], race, 6, [])
    assert first.undecided and "higher fidelity" in API_WORDING.advice_text(first, "m")
    assert "zone 'tills' DORI identify" in API_WORDING.advice_text(first, "m")


def test_advice_asks_the_judge_when_the_best_achievable_has_no_note():
    """The best achievable is picked without being judged (its note says only that it costs more):
    the advice asks the race's judge what it misses."""
    from types import SimpleNamespace

    from occplan.output.words import API_WORDING
    from occplan.planning.tradeoffs import Need, what_is_needed

    best = SimpleNamespace(
        note="costs more than the recommendation",
        mounts=("c1",),
        refined={},
        meets=lambda target, confidence: True,
    )
    judge = SimpleNamespace(extra=True, failures=lambda mounts, refined: ["zone 'tills' DORI"])
    race = SimpleNamespace(target=1.0, confidence=0.95, levels=(15,), judge=judge)
    (first, *_) = what_is_needed(SimpleNamespace(mounts=[object()] * 3), best, [], race, 3, [])
    assert first.need is Need.OTHER_REQUIREMENT
    assert "zone 'tills' DORI" in API_WORDING.advice_text(first, "m")
