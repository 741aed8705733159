"""The order in which a sweep hands its runs to the workers: the longest first (so two workers end
together, not one waiting on the other's last long run), with the same records whatever the order."""

from __future__ import annotations

from engine_fakes import FakeResult, fake_run

from occplan.engine.sweep import Sweep, run_cost, run_sweep
from occplan.model.room import load_room


class RecordingExecutor:
    """Runs in this process in the order given, remembering it."""

    def __init__(self) -> None:
        self.order: list = []

    def map_unordered(self, room, configs, run_fn=None):
        from occplan.engine.execute import execute

        for c in configs:
            self.order.append(c)
            yield c, execute(room, c, run_fn)


def _configs(room):
    short = Sweep(room, (("c1", "c3"),), ("none",), (10,), runs=2, steps=20, particles=50)
    hull = Sweep(room, (("c1", "c3"),), ("visual-hull",), (10,), runs=2, steps=20, particles=50)
    long = Sweep(room, (("c1", "c3"),), ("none",), (10,), runs=2, steps=80, particles=50)
    return short.configs() + hull.configs() + long.configs()


def test_the_longest_runs_start_first_and_the_records_keep_the_configs_order():
    room = load_room("rooms/paper-sim.toml")
    cfgs = _configs(room)
    ex = RecordingExecutor()
    res = run_sweep(room, cfgs, executor=ex, run_fn=fake_run, result_type=FakeResult)
    costs = [run_cost(c) for c in ex.order]
    assert costs == sorted(costs, reverse=True)
    kinds = [(c.prior.mode.value, c.steps, c.run) for c in ex.order]
    assert kinds == [("visual-hull", 20, 0), ("visual-hull", 20, 1), ("none", 80, 0)] + [
        ("none", 80, 1),
        ("none", 20, 0),
        ("none", 20, 1),
    ]  # a hull step costs several plain ones; equal costs keep the run order
    assert [r.config for r in res.records] == cfgs
    plain = run_sweep(room, cfgs, workers=1, run_fn=fake_run, result_type=FakeResult)
    assert [r.result for r in res.records] == [r.result for r in plain.records]
