"""Sweeps that survive: a local sweep killed with SIGKILL at random points resumes; a Dask worker
killed mid-sweep is replaced; two sweeps writing one store at once lose nothing. Each ends with
every result stored exactly once and equal to an uninterrupted sweep. A store file that is not
SQLite, truncated or damaged gives one clear line and is never written to (bytes compared).

The run function is the engine's deterministic stand-in (tests/engine_fakes.py: `fake_run`,
slowed by OCCPLAN_FAKE_DELAY seconds per run), since what is tested is the engine and the store.
"""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from engine_fakes import FakeResult, comparable, fake_run, small_sweep, store_config

from occplan.cli import main
from occplan.engine.store import ResultStore
from occplan.engine.sweep import run_sweep
from occplan.errors import InputError

ROOMS = Path(__file__).resolve().parent.parent / "rooms"
ROOM_FILE = ROOMS / "paper-sim-open.toml"
TESTS = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def room(paper_sim_open):
    return paper_sim_open


@pytest.fixture(scope="module")
def reference(room):
    """The uninterrupted sweep (in this process, no store)."""
    return run_sweep(room, small_sweep(room), workers=1, run_fn=fake_run, result_type=FakeResult)


def _without_timings(d: dict) -> dict:
    return {k: v for k, v in d.items() if k not in ("seconds", "ms_per_step")}


def assert_store_matches(path: Path, reference) -> None:
    """Every run of the reference sweep is in the store exactly once, with the same result."""
    want = {k: v for k, v in comparable(reference)}
    db = sqlite3.connect(path)
    try:
        rows = db.execute("SELECT key, result FROM runs").fetchall()
        dupes = db.execute("SELECT key FROM runs GROUP BY key HAVING COUNT(*) > 1").fetchall()
    finally:
        db.close()
    assert dupes == []
    got = {k: _without_timings(json.loads(r)) for k, r in rows}
    assert set(got) == set(want)
    for k, v in want.items():
        assert got[k] == _without_timings(json.loads(json.dumps(v))), k


def _rows(path: Path) -> int:
    if not path.exists():
        return 0
    try:
        with sqlite3.connect(path, timeout=5) as db:
            return int(db.execute("SELECT COUNT(*) FROM runs").fetchone()[0])
    except sqlite3.OperationalError:
        return 0


# ---------------------------------------------------------------------------------------------
# A local sweep killed with SIGKILL at random points, resumed
# ---------------------------------------------------------------------------------------------

_CHILD = textwrap.dedent(
    """
    import json, sys
    sys.path.insert(0, {tests!r})
    from engine_fakes import FakeResult, fake_run, small_sweep
    from occplan.engine.executors import LocalExecutor
    from occplan.engine.sweep import run_sweep
    from occplan.model.room import load_room
    from occplan.engine.store import ResultStore

    room = load_room({room!r})
    kw = {{k: tuple(v) if isinstance(v, list) else v for k, v in json.loads(sys.argv[2]).items()}}
    with ResultStore(sys.argv[1]) as store:
        res = run_sweep(room, small_sweep(room, **kw), store=store,
                        executor=LocalExecutor(int(sys.argv[3])), run_fn=fake_run,
                        result_type=FakeResult)
    print(res.computed, flush=True)
    """
)


def _start(store: Path, delay: float, workers: int = 2, sweep_kw: str = "{}") -> subprocess.Popen:
    return subprocess.Popen(
        [
            sys.executable,
            "-c",
            _CHILD.format(tests=str(TESTS), room=str(ROOM_FILE)),
            str(store),
            sweep_kw,
            str(workers),
        ],
        env={**os.environ, "OCCPLAN_FAKE_DELAY": str(delay)},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group: killpg reaches the sweep and its workers
    )


def _kill_after(proc: subprocess.Popen, store: Path, rows: int, extra: float) -> int:
    """SIGKILL the sweep's process group once the store has `rows` rows and `extra` s more."""
    deadline = time.time() + 120
    try:
        while _rows(store) < rows:
            assert proc.poll() is None, proc.communicate()[1]
            assert time.time() < deadline, "the sweep wrote too few rows"
            time.sleep(0.02)
        time.sleep(extra)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return _rows(store)


def _kill_points(n: int, total: int, seed: int) -> list[tuple[int, float]]:
    rng = np.random.default_rng(seed)
    return [(int(rng.integers(1, total - 4)), float(rng.uniform(0, 0.3))) for _ in range(n)]


@pytest.mark.parametrize(
    ("seed", "kills"), [(0, 1), pytest.param(1, 2, marks=pytest.mark.slow)], ids=["once", "twice"]
)
def test_sigkill_at_random_points_then_resume(room, reference, tmp_path, seed, kills) -> None:
    """Killed (the second time while resuming), then resumed in this process: every run exactly
    once, equal to the uninterrupted sweep, and the resume computes only what is missing."""
    store = tmp_path / "r.sqlite"
    total = len(reference.records)
    kept = 0
    for rows, extra in _kill_points(kills, total, seed):
        kept = _kill_after(_start(store, 0.1), store, max(rows, kept + 1), extra)
        assert kept < total
    with ResultStore(store) as st:
        assert len(st) == kept
        calls: list[int] = []

        def counting(*args, **kw):
            calls.append(1)
            return fake_run(*args, **kw)

        res = run_sweep(
            room, small_sweep(room), store=st, workers=1, run_fn=counting, result_type=FakeResult
        )
        assert res.computed == len(calls) == total - kept and res.cached == kept
    assert_store_matches(store, reference)


@pytest.mark.slow
def test_sigkill_at_many_random_points(room, reference, tmp_path) -> None:
    store = tmp_path / "r.sqlite"
    total = len(reference.records)
    for rows, extra in _kill_points(6, total, 99):
        kept = _kill_after(
            _start(store, 0.05, workers=2), store, max(rows, _rows(store) + 1), extra
        )
        if kept >= total - 1:
            break
    proc = _start(store, 0.0)
    assert proc.wait(timeout=300) == 0, proc.communicate()[1]
    assert_store_matches(store, reference)


# ---------------------------------------------------------------------------------------------
# A Dask worker killed mid-sweep
# ---------------------------------------------------------------------------------------------


class _KillAWorker:
    """A progress hook that SIGKILLs one Dask worker process after `after` results arrived."""

    def __init__(self, executor, after: int) -> None:
        self.executor, self.after, self.seen, self.killed = executor, after, 0, None

    def start(self, total: int, cached: int) -> None:
        pass

    def advance(self) -> None:
        self.seen += 1
        if self.seen == self.after and self.killed is None:
            pids = self.executor.client.run(os.getpid)  # {worker address: pid}
            addr, pid = sorted(pids.items())[0]
            os.kill(pid, signal.SIGKILL)
            self.killed = addr

    def stop(self) -> None:
        pass


@pytest.mark.slow  # ~15 s: a cluster of worker processes, one killed and restarted
def test_a_dask_worker_killed_mid_sweep_is_replaced(room, reference, tmp_path, monkeypatch):
    from occplan.engine.executors import DaskExecutor

    monkeypatch.setenv("OCCPLAN_FAKE_DELAY", "0.1")  # inherited by the worker processes
    store = tmp_path / "r.sqlite"
    with DaskExecutor(workers=2, processes=True) as ex, ResultStore(store) as st:
        hook = _KillAWorker(ex, after=5)
        res = run_sweep(
            room,
            small_sweep(room),
            store=st,
            executor=ex,
            run_fn=fake_run,
            result_type=FakeResult,
            progress=hook,
        )
        assert hook.killed is not None
        assert res.computed == len(reference.records)
    assert comparable(res) == comparable(reference)
    assert_store_matches(store, reference)


# ---------------------------------------------------------------------------------------------
# Two sweeps writing one store at once
# ---------------------------------------------------------------------------------------------


def test_two_sweeps_into_one_store_at_once_lose_nothing(room, reference, tmp_path) -> None:
    """One sweep, and a second one over the same runs plus more, started together on one store."""
    store = tmp_path / "r.sqlite"
    more = json.dumps({"crowd_sizes": [10, 40, 25]})
    a = _start(store, 0.02, workers=1)
    b = _start(store, 0.02, workers=1, sweep_kw=more)
    for p in (a, b):
        out, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
    bigger = run_sweep(
        room,
        small_sweep(room, crowd_sizes=(10, 40, 25)),
        workers=1,
        run_fn=fake_run,
        result_type=FakeResult,
    )
    assert_store_matches(store, bigger)
    # the first sweep's runs are among them, with the reference's values
    with ResultStore(store) as st:
        again = run_sweep(
            room, small_sweep(room), store=st, workers=1, run_fn=fake_run, result_type=FakeResult
        )
        assert again.computed == 0
    assert comparable(again) == comparable(reference)


# ---------------------------------------------------------------------------------------------
# Store files that are not stores: a clear error, never written to
# ---------------------------------------------------------------------------------------------


def _good_store(path: Path, n: int = 300) -> bytes:
    cfg = store_config()
    with ResultStore(path) as s:
        for i in range(n):
            s.put(f"k{i}", {**cfg, "run": i}, {"rmse_tr": float(i), "pad": "x" * 500})
    return path.read_bytes()


def _bad_store(kind: str, path: Path) -> None:
    rng = np.random.default_rng(5)
    if kind == "random-bytes":
        path.write_bytes(rng.bytes(10_000))
        return
    if kind == "text":
        path.write_text("key,rmse_tr\nk1,3.5\n" * 100)
        return
    if kind == "other-application":
        db = sqlite3.connect(path)
        db.execute("CREATE TABLE accounts (id INTEGER, balance REAL)")
        db.execute("INSERT INTO accounts VALUES (1, 100.0)")
        db.commit()
        db.close()
        return
    good = _good_store(path)
    page = int.from_bytes(good[16:18], "big")
    cut = {
        "truncated-header": 60,
        "truncated-to-header": 100,
        "truncated-one-page": page,
        "truncated-half": (len(good) // 2 // page) * page,
        "truncated-last-page": len(good) - page,
        "truncated-mid-page": len(good) - page // 2,
    }
    if kind in cut:
        path.write_bytes(good[: cut[kind]])
    elif kind == "zeroed-header":
        path.write_bytes(bytes(100) + good[100:])
    elif kind == "damaged-pages":
        data = bytearray(good)
        for p in range(2, len(good) // page, 3):  # overwrite every third b-tree page
            data[p * page : (p + 1) * page] = rng.bytes(page)
        path.write_bytes(bytes(data))
    elif kind == "future-format":
        db = sqlite3.connect(path)
        db.execute("UPDATE meta SET value = 'occplan-results/9' WHERE key = 'format'")
        db.commit()
        db.close()
    else:
        raise AssertionError(kind)


BAD_STORES = [
    "random-bytes",
    "text",
    "other-application",
    "truncated-header",
    "truncated-to-header",
    "truncated-one-page",
    "truncated-half",
    "truncated-last-page",
    "truncated-mid-page",
    "zeroed-header",
    "damaged-pages",
    "future-format",
]


def _siblings(path: Path) -> set[str]:
    return {p.name for p in path.parent.iterdir()}


def _cli(args: list[str], capsys) -> tuple[int, str]:
    try:
        main([str(a) for a in args])
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    return code, capsys.readouterr().err


@pytest.mark.parametrize("kind", BAD_STORES)
def test_a_bad_store_file_is_refused_and_never_written(kind, tmp_path, capsys) -> None:
    path = tmp_path / "results.sqlite"
    _bad_store(kind, path)
    before, files = path.read_bytes(), _siblings(path)
    with pytest.raises(InputError) as info:
        ResultStore(path)
    msg = str(info.value)
    assert "\n" not in msg and str(path) in msg
    commands = [
        ["store", "info", "--store", path],
        ["store", "export", "--store", path, "-o", tmp_path / "x.csv"],
        ["store", "prune", "--store", path, "--outdated"],
        ["sweep", ROOM_FILE, "-c", "n2", "-m", "4", "-r", "1", "-t", "5", "-l", "20"]
        + ["-w", "1", "--store", path],
    ]
    for args in commands:
        code, err = _cli(args, capsys)
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert code == 2, (args, err)
        assert len(lines) == 1 and lines[0].startswith("error: ") and str(path) in lines[0], err
    assert path.read_bytes() == before, "the store file was modified"
    assert _siblings(path) == files, "files appeared beside the store"


@pytest.mark.slow
def test_a_store_killed_mid_sweep_is_not_mistaken_for_a_damaged_one(room, tmp_path) -> None:
    """The checks that refuse damaged files accept every state a killed sweep leaves (WAL file
    beside the store, main file shorter than the data): kill at several points, open each time."""
    store = tmp_path / "r.sqlite"
    for rows in (3, 9, 15):
        kept = _kill_after(_start(store, 0.02), store, rows, 0.05)
        with ResultStore(store) as st:
            assert len(st) == kept
