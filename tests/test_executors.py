"""Executors: same numbers on every executor and worker count; interrupted sweeps resume."""

from __future__ import annotations

import os
import re
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
from engine_fakes import FakeResult, comparable, fake_run, small_sweep

from occplan.engine.executors import DaskExecutor, LocalExecutor, make_executor
from occplan.engine.store import ResultStore
from occplan.engine.sweep import run_sweep
from occplan.errors import ParameterError

ROOMS = Path(__file__).resolve().parent.parent / "rooms"
TESTS = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def room(paper_sim_open):
    return paper_sim_open


@pytest.fixture(scope="module")
def reference(room):
    return run_sweep(room, small_sweep(room), workers=1, run_fn=fake_run, result_type=FakeResult)


def test_process_pool_matches_in_process(room, reference):
    with LocalExecutor(2) as ex:
        res = run_sweep(
            room, small_sweep(room), executor=ex, run_fn=fake_run, result_type=FakeResult
        )
        # the pool is reused by a second sweep
        again = run_sweep(
            room, small_sweep(room, runs=1), executor=ex, run_fn=fake_run, result_type=FakeResult
        )
    assert comparable(res) == comparable(reference)
    assert comparable(again) == comparable(reference)[: len(again.records)]


def test_dask_local_cluster_matches_local_executor(room, reference):
    with DaskExecutor(workers=2, processes=False) as ex:
        res = run_sweep(
            room, small_sweep(room), executor=ex, run_fn=fake_run, result_type=FakeResult
        )
    assert comparable(res) == comparable(reference)


def test_the_dev_extra_installs_what_the_tls_tests_need():
    """`pip install -e '.[dev]'` must give the TLS tests `cryptography` (distributed's
    `Security.temporary` and the tests' certificates need it), or CI skips them unseen."""
    extras = tomllib.loads((TESTS.parent / "pyproject.toml").read_text())["project"]
    dev = {
        re.split(r"[<>=!~;\[ ]", r, maxsplit=1)[0] for r in extras["optional-dependencies"]["dev"]
    }
    assert "cryptography" in dev


def test_dask_over_tls(room, reference):
    from distributed import Security  # Security.temporary needs cryptography: in [dev], no skip

    with DaskExecutor(workers=1, processes=False, security=Security.temporary()) as ex:
        assert ex.client.scheduler.address.startswith("tls://")
        res = run_sweep(
            room, small_sweep(room, runs=1), executor=ex, run_fn=fake_run, result_type=FakeResult
        )
    assert comparable(res) == comparable(reference)[: len(res.records)]


@pytest.mark.parametrize(
    "make, parameter",
    [
        (lambda: LocalExecutor(0), "workers"),
        (lambda: DaskExecutor(workers=0), "workers"),
        (lambda: make_executor("slurm"), "executor"),
        (lambda: make_executor("local", scheduler="tcp://127.0.0.1:1"), "scheduler"),
    ],
)
def test_executor_options_are_checked(make, parameter):
    with pytest.raises(ParameterError) as exc:
        make()
    assert exc.value.parameter == parameter


# A sweep in a child process, slow enough to be stopped part-way.
_CHILD = textwrap.dedent(
    """
    import sys
    sys.path.insert(0, {tests!r})
    from engine_fakes import FakeResult, fake_run, small_sweep
    from occplan.engine.executors import LocalExecutor
    from occplan.engine.sweep import SweepInterrupted, run_sweep
    from occplan.model.room import load_room
    from occplan.engine.store import ResultStore

    room = load_room({room!r})
    with ResultStore(sys.argv[1]) as store:
        try:
            run_sweep(room, small_sweep(room), store=store, executor=LocalExecutor(2),
                      run_fn=fake_run, result_type=FakeResult)
        except SweepInterrupted as exc:
            print(exc.done, exc.total, flush=True)
            sys.exit(130)
    """
)


def _start_child(store: Path, room_path: Path) -> subprocess.Popen:
    code = _CHILD.format(tests=str(TESTS), room=str(room_path))
    env = {**os.environ, "OCCPLAN_FAKE_DELAY": "0.15"}
    return subprocess.Popen(
        [sys.executable, "-c", code, str(store)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group: the signal reaches only the sweep
    )


def _wait_rows(store: Path, n: int, proc: subprocess.Popen, timeout: float = 60) -> int:
    deadline = time.time() + timeout
    while time.time() < deadline:
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.1)
        if not store.exists():
            continue
        try:
            with sqlite3.connect(store, timeout=5) as db:
                k = db.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
        except sqlite3.OperationalError:
            continue
        if k >= n:
            return k
    raise AssertionError("the sweep wrote too few rows")


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT], ids=["SIGKILL", "SIGINT"])
def test_an_interrupted_sweep_resumes_with_nothing_lost(room, reference, tmp_path, sig):
    store_path = tmp_path / "r.sqlite"
    proc = _start_child(store_path, ROOMS / "paper-sim-open.toml")
    try:
        _wait_rows(store_path, 6, proc)
        if sig == signal.SIGKILL:
            os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its workers
        else:
            os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C: the whole foreground group gets it
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    total = len(reference.records)
    if sig == signal.SIGINT:
        assert proc.returncode == 130, err
        done, reported_total = map(int, out.split())
        assert reported_total == total
    with ResultStore(store_path) as store:
        kept = len(store)
        assert 6 <= kept < total
        if sig == signal.SIGINT:
            assert kept == done
        calls: list[str] = []

        def counting(*args, **kw):
            calls.append(args[5])
            return fake_run(*args, **kw)

        resumed = run_sweep(
            room, small_sweep(room), store=store, workers=1, run_fn=counting, result_type=FakeResult
        )
        assert resumed.computed == len(calls) == total - kept
        assert comparable(resumed) == comparable(reference)


def test_real_runs_are_identical_on_every_executor(room):
    """End to end with occplan.engine.run.run_once (tiny sizes): in-process, process pool, Dask."""
    from occplan.engine.sweep import Sweep

    sw = Sweep(
        room=room,
        camera_sets=(("c1", "c3"), ("c2", "c4", "c6", "c8")),
        priors=("none", "sigma-v=8", "perfect"),
        crowd_sizes=(8,),
        runs=2,
        steps=25,
        particles=60,
        base_seed=3,
    )
    ref = run_sweep(room, sw, workers=1)
    with LocalExecutor(2) as ex:
        pool = run_sweep(room, sw, executor=ex)
    with DaskExecutor(workers=2, processes=False) as ex:
        dask = run_sweep(room, sw, executor=ex)
    assert comparable(pool) == comparable(ref) == comparable(dask)
    rmse = [r.result.rmse_tr for r in ref.records]
    assert all(np.isfinite(rmse)) and len(set(rmse)) > 1


def dying_run(room, *args, **kwargs):
    """A run whose worker process dies at once (as when the kernel kills it for memory)."""
    os._exit(1)


def test_a_dead_worker_is_one_clear_error_and_finished_runs_are_kept(room, reference, tmp_path):
    """A worker that dies breaks the process pool: the sweep raises WorkerError (one line, exit 1
    in the CLI) naming the likely causes, runs finished before are in the store, and the executor
    still works for the next sweep."""
    from occplan.errors import WorkerError

    with ResultStore(tmp_path / "runs.sqlite") as store, LocalExecutor(2) as ex:
        first = run_sweep(
            room, small_sweep(room, runs=1), store=store, executor=ex, run_fn=fake_run,
            result_type=FakeResult,
        )  # fmt: skip
        with pytest.raises(WorkerError, match="worker process died.*__main__.*in the store"):
            run_sweep(room, small_sweep(room), store=store, executor=ex, run_fn=dying_run)
        again = run_sweep(
            room, small_sweep(room), store=store, executor=ex, run_fn=fake_run,
            result_type=FakeResult,
        )  # fmt: skip
    assert again.cached == len(first.records)  # nothing finished was lost
    assert comparable(again) == comparable(reference)


def test_a_script_without_the_main_guard_gets_a_clear_error(tmp_path):
    """The README's API example written as a script without `if __name__ == "__main__":`: the
    workers cannot start, and the user gets WorkerError's message, not only multiprocessing's."""
    script = tmp_path / "no_guard.py"
    script.write_text(
        textwrap.dedent(
            f"""
            import sys
            sys.path.insert(0, {str(TESTS)!r})
            from engine_fakes import FakeResult, fake_run, small_sweep
            from occplan.errors import WorkerError
            from occplan.engine.sweep import run_sweep
            from occplan.model.room import load_room

            room = load_room({str(ROOMS / "paper-sim-open.toml")!r})
            try:
                run_sweep(room, small_sweep(room), workers=2, run_fn=fake_run,
                          result_type=FakeResult)
            except WorkerError as exc:
                print("WorkerError:", exc)
                sys.exit(exc.exit_code)
            """
        )
    )
    out = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=120, cwd=tmp_path
    )
    assert out.returncode == 1, (out.stdout, out.stderr[-1500:])
    assert "WorkerError: a worker process died" in out.stdout
    assert '`if __name__ == "__main__":`' in out.stdout
