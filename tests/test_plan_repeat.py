"""The plan repeated with the results store (issue 17): the placements are read back, so a repeat
solves no relaxation and imports no cvxpy, and recommends and reports exactly what the first plan did.
"""

from __future__ import annotations

import dataclasses
import json
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from occplan.engine.placement_table import PlacementTable
from occplan.engine.store import ResultStore
from occplan.planning import candidates, placement
from occplan.planning.plan import plan
from tests.planner_fakes import FAST, FakeEvaluator, paper_room

ROOT = Path(__file__).resolve().parent.parent


class StoreEvaluator(FakeEvaluator):
    """The fake simulations with a results store beside them (as `EngineEvaluator` has)."""

    def __init__(self, store: ResultStore) -> None:
        super().__init__()
        self.store = store  # plan() keeps its placements in the store's table


def _solves(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    calls: list[int] = []
    real = placement.relaxed_selection

    def counting(model, n, *args, **kwargs):
        calls.append(n)
        return real(model, n, *args, **kwargs)

    monkeypatch.setattr(placement, "relaxed_selection", counting)
    return calls


def _report(p) -> object:
    """The plan's JSON report without its timings (seconds differ from run to run)."""
    from occplan.cli.words import CLI_WORDING
    from occplan.output.serialise import plan_json

    def drop(x: object) -> object:
        if isinstance(x, dict):
            return {k: drop(v) for k, v in x.items() if "seconds" not in k}
        if isinstance(x, list):
            return [drop(v) for v in x]
        return x

    return drop(json.loads(plan_json(p, CLI_WORDING)))


def test_a_repeat_reads_every_placement_back_and_plans_the_same(tmp_path, monkeypatch):
    r = paper_room()
    calls = _solves(monkeypatch)
    with ResultStore(tmp_path / "s.sqlite") as st:
        first = plan(r, 4.55, 40, evaluator=StoreEvaluator(st), **FAST)
        solved = list(calls)
        calls.clear()
        again = plan(r, 4.55, 40, evaluator=StoreEvaluator(st), **FAST)
    assert solved and not calls, "the repeat solved the relaxation again"
    assert again.selections == first.selections  # every field, the certificate included
    assert _report(again) == _report(first)
    assert again.recommendation.mounts == first.recommendation.mounts
    # without a store every N is solved again
    plan(r, 4.55, 40, evaluator=FakeEvaluator(), **FAST)
    assert sorted(calls) == sorted(solved)


def test_a_stored_placement_is_keyed_by_what_it_depends_on(tmp_path):
    r = paper_room()
    base = candidates.placement_key(r, 40, 60, 3)
    assert base != candidates.placement_key(r, 20, 60, 3)  # the crowd size
    assert base != candidates.placement_key(r, 40, 200, 3)  # the grid
    assert base != candidates.placement_key(r, 40, 60, 4)  # N
    moved = dataclasses.replace(r, mounts=r.mounts[1:])
    assert base != candidates.placement_key(moved, 40, 60, 3)  # the room's content


def test_a_placement_that_does_not_fit_the_model_is_solved_again(tmp_path, monkeypatch):
    """A damaged or foreign row is a cache miss, never a wrong camera set."""
    r = paper_room()
    with ResultStore(tmp_path / "s.sqlite") as st:
        first = candidates.Placer(r, 40, 60, PlacementTable(st))
        first.add(3)
        key = candidates.placement_key(r, 40, 60, 3)
        record = PlacementTable(st).get_placement(key)
        record["selection"]["mount_ids"] = ["nowhere"] * 3
        PlacementTable(st).put_placement(key, record)
        calls = _solves(monkeypatch)
        again = candidates.Placer(r, 40, 60, PlacementTable(st))
        again.add(3)
    assert calls == [3]
    assert again.selections[3].mount_ids == first.selections[3].mount_ids
    assert st_value(tmp_path, key)["selection"]["mount_ids"] == list(first.selections[3].mount_ids)


def test_a_store_of_before_the_placements_table_opens_and_gains_it(tmp_path):
    """docs/reliability.md: an older store stays readable; the table is added on first write."""
    path = tmp_path / "old.sqlite"
    with ResultStore(path):
        pass
    db = sqlite3.connect(path)
    assert "placements" not in {r[0] for r in db.execute("SELECT name FROM sqlite_master")}
    db.close()
    with ResultStore(path) as st:
        assert PlacementTable(st).get_placement("k") is None
        assert not PlacementTable(st).holds_room("h", "v")
        PlacementTable(st).put_placement("k", {"a": [1, 2]})
    with ResultStore(path) as st:
        assert PlacementTable(st).get_placement("k") == {"a": [1, 2]}
        assert len(st) == 0


def st_value(tmp_path: Path, key: str) -> dict:
    with ResultStore(tmp_path / "s.sqlite") as st:
        return PlacementTable(st).get_placement(key)


SMALL = {"max_cameras": 3, "n_grid": 60}

_REPEAT = """
import sys
from occplan.engine.store import ResultStore
from occplan.planning.plan import plan
from tests.planner_fakes import FakeEvaluator, paper_room
from tests.test_plan_repeat import SMALL, StoreEvaluator
with ResultStore(sys.argv[1]) as st:
    p = plan(paper_room(), 4.55, 40, evaluator=StoreEvaluator(st), **SMALL)
print(",".join(p.chosen.mounts), "cvxpy" in sys.modules)
"""


@pytest.mark.slow
def test_a_repeated_plan_imports_no_cvxpy(tmp_path):
    store = tmp_path / "s.sqlite"
    with ResultStore(store) as st:  # the first plan, here: it solves the relaxations
        first = plan(paper_room(), 4.55, 40, evaluator=StoreEvaluator(st), **SMALL)
    out = subprocess.run(
        [sys.executable, "-c", _REPEAT, str(store)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    assert out.stdout.split() == [",".join(first.chosen.mounts), "False"]


def _sees_calls(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    calls: list[int] = []
    real = placement.static_visibility

    def counting(room, n_grid=placement.DEFAULT_GRID_POINTS, mounts=None):
        calls.append(n_grid)
        return real(room, n_grid, mounts)

    monkeypatch.setattr(placement, "static_visibility", counting)
    return calls


def test_a_repeat_reads_the_static_visibility_back_and_builds_the_same_model(tmp_path, monkeypatch):
    """The information model's point query (the only compiled call of a repeated plan: loading
    numba's cache for it took ~0.6 s) is kept in the store; the model read back is the same array
    for array, and a damaged or foreign record is computed again, never used."""
    r = paper_room()
    fresh = placement.information_model(r, 40, n_grid=60)
    calls = _sees_calls(monkeypatch)
    with ResultStore(tmp_path / "s.sqlite") as st:
        first = candidates.Placer(r, 40, 60, PlacementTable(st))
        assert calls == [60]
        again = candidates.Placer(r, 40, 60, PlacementTable(st))
        assert calls == [60], "the repeat queried the visibility again"
        for model in (first.model, again.model):
            assert np.array_equal(model.visible, fresh.visible)
            assert np.array_equal(model.weighted, fresh.weighted)
        other_grid = candidates.Placer(r, 40, 200, PlacementTable(st))
        assert calls == [60, 200]
        assert other_grid.model.visible.shape[0] != first.model.visible.shape[0]
        key = candidates.visibility_key(r, 60)
        record = PlacementTable(st).get_placement(key)
        for damaged in (
            {**record, "bits": record["bits"][:-8]},
            {**record, "shape": [record["shape"][0], record["shape"][1] + 1]},
            {**record, "bits": "not base64!"},
            {"shape": record["shape"]},
        ):
            PlacementTable(st).put_placement(key, damaged)
            redone = candidates.Placer(r, 40, 60, PlacementTable(st))
            assert np.array_equal(redone.model.visible, fresh.visible)
        assert calls == [60, 200, 60, 60, 60, 60]
    moved = dataclasses.replace(r, mounts=r.mounts[1:])
    assert candidates.visibility_key(moved, 60) != key


def test_a_repeat_reads_the_coverage_maps_query_back(tmp_path, monkeypatch):
    """The coverage map of all mounts (the judge's, the N-1 table's) is kept the same way: the
    repeat's map equals a fresh one and makes no point query."""
    from occplan.model.coverage import coverage_map
    from occplan.model.visibility import VisibilityMap

    r = paper_room()
    fresh = coverage_map(r, r.mount_ids)
    with ResultStore(tmp_path / "s.sqlite") as st:
        first = candidates.Placer(r, 40, 60, PlacementTable(st)).coverage_map()
        queries: list[int] = []
        real = VisibilityMap.sees
        monkeypatch.setattr(
            VisibilityMap, "sees", lambda self, pts: queries.append(len(pts)) or real(self, pts)
        )
        repeat = candidates.Placer(r, 40, 60, PlacementTable(st)).coverage_map()
    assert queries == [], "the repeat queried the visibility again"
    for m in (first, repeat):
        assert np.array_equal(m.sees, fresh.sees) and np.array_equal(m.density, fresh.density)
