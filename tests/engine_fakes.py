"""A small deterministic stand-in for `occplan.engine.run.run_once`, shared by the engine's tests.

A plain support module (not a test module): worker processes import `fake_run` by this module's
name, so it must stay importable as `engine_fakes` (pytest puts tests/ on sys.path; child
processes add it themselves).
"""

from __future__ import annotations

import math
import os
import time
import zlib
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from occplan.engine.sweep import Sweep


@dataclass(frozen=True)
class FakeResult:
    """A typed run result with the fields the engine reads (`RunOutcome`) and one more number."""

    rmse_tr: float
    rmse_occ: float
    rmse_max: float
    recoveries: int
    visibility: dict[str, dict[str, float]]
    seconds: float
    ms_per_step: float
    draws: int = 0  # a further numeric field: summaries average it into `extra`

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FakeResult:
        """Back from the store, whose JSON has null for a non-finite float."""
        kw = {f.name: d[f.name] for f in fields(cls) if f.name in d}
        return cls(**{k: math.nan if v is None else v for k, v in kw.items()})


def fake_run(room, mounts, n_occluders, prior, steps, seed, settings, **world) -> FakeResult:
    """Numbers that depend only on the arguments (as a real run's do), plus optional slowness
    (environment variable OCCPLAN_FAKE_DELAY, seconds) for the interruption tests."""
    delay = float(os.environ.get("OCCPLAN_FAKE_DELAY", "0"))
    if delay:
        time.sleep(delay)
    ids = [m.id for m in mounts]
    prior = str(prior)
    rng = np.random.default_rng(
        [seed, n_occluders, steps, zlib.crc32(prior.encode()), zlib.crc32(",".join(ids).encode())]
    )
    base = 10.0 / len(ids) + 0.05 * n_occluders + (0.0 if prior == "perfect" else 1.0)
    return FakeResult(
        rmse_tr=float(base + rng.normal(0, 0.3)),
        rmse_occ=0.0 if prior == "perfect" else float(rng.uniform(2, 20)),
        rmse_max=21.3 + float(rng.normal(0, 0.1)),
        recoveries=int(rng.integers(0, 3)),
        visibility={i: {"seen": float(rng.uniform()), "people": float(rng.uniform())} for i in ids},
        seconds=0.01,
        ms_per_step=float(rng.uniform(0.5, 1.0)),
        draws=int(rng.integers(0, 100)),
    )


def comparable(result) -> list:
    """Everything of a sweep's results except timings (which differ run to run)."""
    out = []
    for rec in result.records:
        d = rec.result.to_dict()
        v = {k: x for k, x in d.items() if k != "seconds" and "ms_per_step" not in k}
        out.append((rec.config.key(), v))
    return out


def small_sweep(room, **kw) -> Sweep:
    """2 camera sets x 3 priors x 2 crowd sizes x 3 runs of 50 steps (36 runs)."""
    args: dict[str, Any] = dict(
        room=room,
        camera_sets=(("c1", "c3"), ("c1", "c3", "c5", "c7")),
        priors=("none", "sigma-v=8", "perfect"),
        crowd_sizes=(10, 40),
        runs=3,
        steps=50,
        particles=100,
        base_seed=7,
    )
    args.update(kw)
    return Sweep(**args)


def store_config(**overrides) -> dict:
    """A minimal stored run config (the fields the results store indexes), for store-level tests."""
    cfg = {
        "room_hash": "ab" * 32,
        "cameras": ["c1"],
        "prior": "none",
        "n_occluders": 1,
        "steps": 1,
        "particles": 1,
        "resampler": "systematic",
        "seed": 1,
        "run": 0,
        "model_version": "1",
    }
    return {**cfg, **overrides}
