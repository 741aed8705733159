"""Determinism: the same seed gives bit-identical world traces and run results, whatever the order
of calls, the global random state, the process (hash seed, thread counts), the executor (in-process,
process pool, Dask) and the number of workers. Tiny sizes throughout."""

from __future__ import annotations

import hashlib
import json
import os
import random
import subprocess
import sys
import textwrap
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from occplan.engine.execute import tracker_settings
from occplan.engine.executors import DaskExecutor, LocalExecutor
from occplan.engine.run import run_once
from occplan.engine.store import dumps
from occplan.engine.sweep import Sweep, run_sweep
from occplan.model.camera import Cameras
from occplan.model.room import Room, load_room, select_mounts
from occplan.model.world import simulate_world
from occplan.tracking.filter import TrackerSettings

ROOMS = Path(__file__).resolve().parent.parent / "rooms"


def is_timing(key: str) -> bool:
    """Wall-clock fields of a result (they differ run to run): seconds, *ms_per_step, *_seconds."""
    return key == "seconds" or key.endswith(("ms_per_step", "_seconds"))


@cache
def room(name: str = "paper-sim") -> Room:
    return load_room(ROOMS / f"{name}.toml")


def trace_digest(trace) -> str:
    """SHA-256 of every array of a world trace, bit for bit (NaN payloads included)."""
    h = hashlib.sha256()
    for a in (trace.object_positions, trace.occluder_positions, trace.measurements, trace.causes):
        a = np.ascontiguousarray(a)
        h.update(str((a.dtype, a.shape)).encode())
        h.update(a.tobytes())
    h.update(json.dumps([trace.camera_ids, trace.diameter, trace.seed, trace.steps]).encode())
    return h.hexdigest()


def result_text(result) -> str:
    """A run result as canonical JSON without its timings (floats written exactly: repr)."""
    d = result.to_dict() if hasattr(result, "to_dict") else dict(result)
    return dumps({k: v for k, v in d.items() if not is_timing(k)})


def _trace(seed: int, cams: str = "n4", m: int = 12, steps: int = 40, name: str = "paper-sim"):
    r = room(name)
    return simulate_world(r, Cameras.from_mounts(select_mounts(r, cams)), m, steps, seed)


def _run(seed: int, prior: str = "sigma-v=8", cams: str = "n4", name: str = "paper-sim"):
    r = room(name)
    return run_once(r, select_mounts(r, cams), 8, prior, 30, seed, TrackerSettings(n_particles=80))


# ---------------------------------------------------------------------------------------------
# In one process
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["paper-sim", "l-shaped", "retail-store"])
def test_world_trace_is_bit_identical_and_ignores_call_order_and_global_state(name) -> None:
    a1 = trace_digest(_trace(1, m=6, name=name))
    # other work in between, and the global generators moved: nothing may depend on them
    _trace(2, m=6, name=name)
    np.random.seed(987)
    np.random.random(10)
    random.seed(5)
    b2 = trace_digest(_trace(2, m=6, name=name))
    assert trace_digest(_trace(1, m=6, name=name)) == a1
    assert b2 != a1


def test_run_result_is_bit_identical_and_ignores_call_order_and_global_state() -> None:
    first = result_text(_run(11))
    other = result_text(_run(12, prior="none"))
    np.random.seed(1)
    random.seed(1)
    assert result_text(_run(11)) == first
    assert result_text(_run(12, prior="none")) == other
    assert first != other


def test_common_random_numbers_across_camera_sets_and_priors() -> None:
    """Changing the cameras changes neither the people nor the object (the world's streams do not
    depend on the cameras), and a camera kept in both sets measures exactly the same."""
    t4 = _trace(3, cams="n4")  # c1, c3, c5, c7
    t8 = _trace(3, cams="n8")  # c1 .. c8
    assert np.array_equal(t4.object_positions, t8.object_positions)
    assert np.array_equal(t4.occluder_positions, t8.occluder_positions)
    idx = [t8.camera_ids.index(c) for c in t4.camera_ids]
    assert np.array_equal(t4.measurements, t8.measurements[:, idx], equal_nan=True)
    assert np.array_equal(t4.causes, t8.causes[:, idx])


# ---------------------------------------------------------------------------------------------
# Across processes: another hash seed and other thread counts give the same bits
# ---------------------------------------------------------------------------------------------

_CHILD = textwrap.dedent(
    """
    import sys
    sys.path.insert(0, {tests!r})
    from test_determinism import _run, _trace, result_text, trace_digest
    print(trace_digest(_trace(21)))
    print(result_text(_run(21)))
    """
)


def _in_child(env: dict[str, str]) -> list[str]:
    code = _CHILD.format(tests=str(Path(__file__).parent))
    out = subprocess.run(
        [sys.executable, "-c", code],
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    return out.stdout.strip().splitlines()


def test_bit_identical_in_another_process_with_other_hash_seed_and_threads() -> None:
    here = [trace_digest(_trace(21)), result_text(_run(21))]
    env = {"PYTHONHASHSEED": "4242", "OMP_NUM_THREADS": "2", "OPENBLAS_NUM_THREADS": "2"}
    assert _in_child(env) == here


@pytest.mark.slow
def test_bit_identical_in_a_single_threaded_process() -> None:
    here = [trace_digest(_trace(21)), result_text(_run(21))]
    env = {"PYTHONHASHSEED": "0", "OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
    assert _in_child(env) == here


# ---------------------------------------------------------------------------------------------
# Across executors and worker counts (real runs, tiny sizes)
# ---------------------------------------------------------------------------------------------


def _sweep() -> Sweep:
    return Sweep(
        room=room("paper-sim"),
        camera_sets=(("c1", "c3"), ("c1", "c3", "c5", "c7")),
        priors=("none", "sigma-v=8"),
        crowd_sizes=(6,),
        runs=2,
        steps=20,
        particles=50,
        base_seed=17,
    )


def _texts(result) -> list[tuple[str, str]]:
    return [(rec.config.key(), result_text(rec.result)) for rec in result.records]


@pytest.fixture(scope="module")
def in_process():
    return _texts(run_sweep(room("paper-sim"), _sweep(), workers=1))


# (tests/test_executors.py compares in-process, a pool of 2 and Dask threads x 2; these add other
# worker counts and Dask worker processes)


@pytest.mark.slow
def test_sweep_is_bit_identical_on_a_process_pool_of_three(in_process) -> None:
    with LocalExecutor(3) as ex:
        assert _texts(run_sweep(room("paper-sim"), _sweep(), executor=ex)) == in_process


def test_sweep_is_bit_identical_on_dask_with_three_workers(in_process) -> None:
    with DaskExecutor(workers=3, processes=False) as ex:
        assert _texts(run_sweep(room("paper-sim"), _sweep(), executor=ex)) == in_process


@pytest.mark.slow
def test_sweep_is_bit_identical_on_dask_worker_processes(in_process) -> None:
    with DaskExecutor(workers=2, processes=True) as ex:
        assert _texts(run_sweep(room("paper-sim"), _sweep(), executor=ex)) == in_process


def test_a_run_in_a_sweep_equals_the_run_alone(in_process) -> None:
    """The engine adds nothing: a sweep's stored result is run_once of its config."""
    sw = _sweep()
    cfg = sw.configs()[-1]
    alone = run_once(
        sw.room,
        tuple(sw.room.mount(m) for m in cfg.cameras),
        cfg.n_occluders,
        cfg.prior,
        cfg.steps,
        cfg.seed,
        tracker_settings(cfg),
    )
    assert dict(in_process)[cfg.key()] == result_text(alone)
