"""Stand-ins for the planner's simulations (a support module for the planner, report and security
tests; not a test module).

`FakeEvaluator` is a deterministic function of the configuration with per-run noise shared across
configurations (common random numbers), so the right answer of a plan is known.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence
from functools import cache

import numpy as np

from occplan.engine.run import RunResult
from occplan.model.room import Room, load_room
from occplan.planning import candidates
from occplan.planning.evaluate import EvalRequest, Samples
from occplan.prior_spec import PriorSpec

ROOM = "rooms/paper-sim.toml"
#: A small plan: five of the eight mounts, a coarse floor grid.
FAST = {"max_cameras": 5, "n_grid": 60}


class FakeEvaluator:
    """RMSE_tr = (1.5 + 16/N²)(1 + 1.2 RMSE_occ/RMSE_max)(1 + M/80) x (1 + 0.3 x share of wall-
    midpoint mounts) x (1 + noise (common_r + own_r / 2)); RMSE_occ = 0.8 σ_v."""

    def __init__(self, noise: float = 0.005, rmse_max: float = 21.0) -> None:
        self.noise, self.rmse_max = noise, rmse_max
        self.requests: list[EvalRequest] = []
        self.computed = 0
        self.cached = 0

    def rmse_occ(self, prior: PriorSpec | str) -> float:
        s = PriorSpec.of(prior).equivalent_sigma_v
        if s is None:
            return 0.5 * self.rmse_max  # visual hull
        return self.rmse_max if math.isinf(s) else min(0.8 * s, self.rmse_max)

    def true_mean(self, cams: Sequence[str], prior: PriorSpec | str, m: int) -> float:
        n = len(cams)
        mid = sum(c[-1:] in "2468" for c in cams) / n
        occ = self.rmse_occ(prior)
        return (1.5 + 16 / n**2) * (1 + 1.2 * occ / self.rmse_max) * (1 + m / 80) * (1 + 0.3 * mid)

    def factor(self, z: float) -> float:
        """The run's RMSE_tr over the true mean, from its standard normal draws."""
        return 1 + self.noise * z

    def __call__(self, room: Room, requests: Sequence[EvalRequest]) -> list[Samples]:
        out = []
        for r in requests:
            self.requests.append(r)
            self.computed += r.runs
            mu = self.true_mean(r.cameras, r.prior, r.n_occluders)
            vals = []
            for k in range(r.runs):
                common = np.random.default_rng(k).normal()
                key = (r.cameras, str(r.prior), r.n_occluders, r.steps, k)
                own = np.random.default_rng(zlib.crc32(repr(key).encode())).normal()
                vals.append(mu * self.factor(common + 0.5 * own))
            occ = self.rmse_occ(r.prior)
            out.append(Samples(tuple(vals), (occ,) * r.runs, self.rmse_max))
        return out


class SpreadEvaluator(FakeEvaluator):
    """Per-run RMSE_tr = true mean x exp(noise (common_r + own_r / 2)): never negative, however
    wide the spread (a tracker that loses the person in some runs and not in others)."""

    def factor(self, z: float) -> float:
        return math.exp(self.noise * z)


class EngineStandIn(FakeEvaluator):
    """Takes `EngineEvaluator`'s arguments (for the CLI, which builds one) and ignores them."""

    def __init__(self, **_kw: object) -> None:
        super().__init__()


@cache
def paper_room() -> Room:
    return load_room(ROOM)


@cache
def paper_placements(n_occluders: int = 40, max_cameras: int = 5, n_grid: int = 60):
    """Step 1 of a FAST plan of the paper room, computed once for the session (pass it as
    `plan(..., placements=)`)."""
    return candidates.placements(paper_room(), n_occluders, range(2, max_cameras + 1), n_grid)


def stand_in_run(room, mounts, n_occluders, prior, steps, seed, settings) -> RunResult:
    """A run function for the engine: the fake's mean with seed-dependent noise."""
    ev = FakeEvaluator()
    mu = ev.true_mean(tuple(m.id for m in mounts), prior, n_occluders)
    noise = np.random.default_rng(seed).normal()
    return RunResult(
        rmse_tr=mu * (1 + 0.01 * noise),
        rmse_occ=ev.rmse_occ(prior),
        rmse_max=21.0,
        recoveries=0,
        visibility={},
        seconds=0.0,
        ms_per_step=0.0,
    )
