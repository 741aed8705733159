"""A writer SIGKILLed at random moments, many inside a checkpoint: the store opens, every row whole.

The writer is occplan's `ResultStore` committing one row per `put` (WAL, synchronous=NORMAL) with an
explicit `PRAGMA wal_checkpoint` every few commits (automatic checkpoints off, so the writer can
say when it enters and leaves one). It writes each event to a pipe the moment it happens: `+i` after
row i committed, `C` entering a checkpoint, `c` leaving it. What reached the pipe before the kill
stays readable, so the parent knows every commit the writer saw succeed and where the kill landed.

Kills come in three kinds, in turn: at a random time; at a random moment inside a checkpoint (a
random fraction of the checkpoints' median length after one starts); and inside a checkpoint's page
writes (the parent watches the main file and kills as soon as its header counts more pages than the
file holds: the state, WAL beside a main file shorter than its header says, that the old
hand-written size check refused). After each kill the store is opened through `ResultStore` and
must hold every logged commit, whole, and nothing else but the one row that may have committed
unlogged; then the next writer resumes it.

`python3 tests/test_store_kills.py --kills 200` prints the figures quoted in docs/reliability.md.
"""

from __future__ import annotations

import argparse
import inspect
import os
import random
import shutil
import signal
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from engine_fakes import store_config

from occplan.engine.store import ResultStore
from occplan.errors import InputError

KINDS = ("at a random time", "aimed inside a checkpoint", "aimed at its page writes")
KILLS_PER_STORE = 10  # then a fresh store, so that reopening stays quick


def _pad(i: int) -> str:
    return (f"{i}:" * 2000)[: 500 + (i * 7919) % 8000]


_WRITER = """
import os, sys, time
from occplan.engine.store import ResultStore
from occplan.errors import InputError

cfg = {"room_hash": "ab" * 32, "cameras": ["c1"], "prior": "none", "n_occluders": 1, "steps": 1,
       "particles": 1, "resampler": "systematic", "seed": 1, "run": 0, "model_version": "1"}
store = ResultStore(sys.argv[1])
store._db.execute("PRAGMA wal_autocheckpoint=0")  # checkpoints only where the log says
i = len(store)
os.write(1, b"R\\n")
while True:
    store.put(f"k{i}", {**cfg, "run": i}, {"rmse_tr": float(i), "pad": _pad(i)})
    os.write(1, b"+%d\\n" % i)
    i += 1
    if i % 32 == 0:
        mode = "TRUNCATE" if i % 128 == 0 else "PASSIVE"
        os.write(1, b"C%r\\n" % time.monotonic())
        store._db.execute(f"PRAGMA wal_checkpoint({mode})")
        os.write(1, b"c%r\\n" % time.monotonic())
"""
WRITER = inspect.getsource(_pad) + _WRITER


@dataclass
class KillFigures:
    kills: int = 0
    inside_checkpoint: int = 0
    short_main_file: int = 0  # main file shorter than its header says, -wal beside it
    reopened_whole: int = 0
    by_kind: dict[str, tuple[int, int]] = field(default_factory=dict)  # (inside, kills) per kind
    failures: list[str] = field(default_factory=list)

    def line(self) -> str:
        kinds = "; ".join(f"{i} of {n} kills {k}" for k, (i, n) in self.by_kind.items())
        return (
            f"{self.kills} kills, {self.inside_checkpoint} inside a checkpoint ({kinds}); "
            f"{self.short_main_file} left the main file shorter than its header says, "
            f"{self.reopened_whole} stores reopened with every committed row whole"
        )


def main_file_shorter_than_header(path: Path) -> bool:
    """The state the old check refused: the header counts more pages than the file holds."""
    with path.open("rb") as fh:
        head = fh.read(100)
    if len(head) < 100:
        return False
    page = int.from_bytes(head[16:18], "big")
    page = 65536 if page == 1 else page
    return path.stat().st_size < page * int.from_bytes(head[28:32], "big")


def _wait_for_page_writes(path: Path, proc: subprocess.Popen, give_up: float) -> None:
    """Spin until the main file's header counts more pages than the file holds (or give up)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        while time.monotonic() < give_up and proc.poll() is None:
            head = os.pread(fd, 32, 0)
            page = int.from_bytes(head[16:18], "big") if len(head) == 32 else 0
            page = 65536 if page == 1 else page
            if page and os.fstat(fd).st_size < page * int.from_bytes(head[28:32], "big"):
                return
    finally:
        os.close(fd)


def _kill_once(
    path: Path, kind: str, rng: random.Random, lengths: list[float]
) -> list[bytes] | None:
    """Start a writer on `path`, SIGKILL it at a moment of `kind`; the events it logged (None if
    it could not open the store)."""
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(path)], stdout=subprocess.PIPE)
    assert proc.stdout is not None
    seen: list[bytes] = []
    try:
        if proc.stdout.readline() != b"R\n":  # the writer could not open the store
            return None
        if kind == KINDS[0]:
            time.sleep(rng.uniform(0.0, 0.15))
        else:
            entered, target = 0, rng.randint(1, 4)
            while entered < target and (line := proc.stdout.readline()):
                seen.append(line)
                entered += line.startswith(b"C")
            if kind == KINDS[1]:
                time.sleep(rng.uniform(0.0, 1.0) * (statistics.median(lengths[-50:] or [1e-3])))
            else:
                _wait_for_page_writes(path, proc, time.monotonic() + 0.5)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        rest = proc.stdout.read()
        proc.wait()
    return b"".join([*seen, rest]).split()


def kill_loop(folder: Path, kills: int, seed: int = 0) -> KillFigures:
    """Kill `kills` writers (three kinds in turn); reopen and check the store after each."""
    rng = random.Random(seed)
    figures = KillFigures(by_kind=dict.fromkeys(KINDS, (0, 0)))
    lengths: list[float] = []  # checkpoint lengths seen so far (s), to aim inside the next ones
    committed: set[int] = set()
    path, problem = folder / "none", ""
    for k in range(kills):
        if k % KILLS_PER_STORE == 0 or problem:  # a refused store cannot be resumed
            path, committed = folder / f"store{k}.sqlite", set()
        kind = KINDS[k % len(KINDS)]
        events = _kill_once(path, kind, rng, lengths)
        figures.kills += 1
        if events is None:
            problem = "the writer could not open the store it resumes"
            figures.failures.append(f"kill {k} ({kind}): {problem}")
            continue
        entered = None
        for ev in events:
            if ev.startswith(b"+"):
                committed.add(int(ev[1:]))
            elif ev.startswith(b"C"):
                entered = float(ev[1:])
            elif ev.startswith(b"c") and entered is not None:
                lengths.append(float(ev[1:]) - entered)
                entered = None
        last = next((ev[:1] for ev in reversed(events) if ev[:1] in (b"C", b"c")), b"")
        inside, n = figures.by_kind[kind]
        figures.by_kind[kind] = (inside + (last == b"C"), n + 1)
        figures.inside_checkpoint += last == b"C"
        if path.exists() and main_file_shorter_than_header(path):
            figures.short_main_file += 1
        problem = _check_store(path, committed)
        if problem:
            figures.failures.append(
                f"kill {k} ({kind}, inside a checkpoint: {last == b'C'}): {problem}"
            )
        else:
            figures.reopened_whole += 1
    return figures


def _check_store(path: Path, committed: set[int]) -> str:
    """'' if `path` opens through ResultStore holding every committed row whole, else why not."""
    try:
        with ResultStore(path) as store:
            rows = {r["key"]: r for r in store.rows()}
    except Exception as exc:  # noqa: BLE001  (a refusal is the failure this test looks for)
        return f"{type(exc).__name__}: {exc}"
    n = len(rows)
    if set(rows) != {f"k{i}" for i in range(n)}:
        return "the rows are not k0..k(n-1)"
    missing = [i for i in committed if f"k{i}" not in rows]
    if missing:
        return f"{len(missing)} committed rows missing (first k{min(missing)})"
    if n > len(committed) + 1:
        return f"{n - len(committed)} rows beyond the logged commits (at most one may be unlogged)"
    for i in range(n):
        row = rows[f"k{i}"]
        if row["config"]["run"] != i or row["result"] != {"rmse_tr": float(i), "pad": _pad(i)}:
            return f"row k{i} is not whole"
    return ""


def _assert_every_kill_left_a_whole_store(figures: KillFigures, kills: int) -> None:
    assert figures.failures == [], "\n".join(figures.failures[:5])
    assert figures.reopened_whole == figures.kills == kills
    assert figures.inside_checkpoint > 0, figures.line()


def test_a_writer_killed_at_random_moments_and_inside_checkpoints_keeps_every_row(tmp_path):
    figures = kill_loop(tmp_path, kills=15, seed=1)
    _assert_every_kill_left_a_whole_store(figures, 15)


@pytest.mark.slow
def test_two_hundred_kills_inside_and_outside_checkpoints_keep_every_row(tmp_path):
    figures = kill_loop(tmp_path, kills=200, seed=0)
    print(figures.line())
    _assert_every_kill_left_a_whole_store(figures, 200)
    assert figures.inside_checkpoint >= 100 and figures.short_main_file >= 20, figures.line()


# ---------------------------------------------------------------------------------------------
# The state a kill inside a checkpoint leaves, made on purpose
# ---------------------------------------------------------------------------------------------


def _checkpoint_cut_short(folder: Path, n_rows: int = 200) -> tuple[bytes, bytes, bytes]:
    """(main file before the checkpoint, the -wal, main file after it) of a real store."""
    cfg = store_config()
    path = folder / "source.sqlite"
    store = ResultStore(path)
    store._db.execute("PRAGMA wal_autocheckpoint=0")
    for i in range(n_rows):
        store.put(f"k{i}", {**cfg, "run": i}, {"rmse_tr": float(i), "pad": _pad(i)})
    before, wal = path.read_bytes(), path.with_name(path.name + "-wal").read_bytes()
    store._db.execute("PRAGMA wal_checkpoint(PASSIVE)")
    after = path.read_bytes()
    store.close()
    return before, wal, after


@pytest.mark.parametrize("where", ["first new page", "half way", "last page"])
def test_a_store_killed_inside_a_checkpoint_opens_with_every_row(tmp_path, where):
    """A checkpoint copies the WAL's pages into the main file in page order, page 1 (whose header
    counts the new pages) first; killed part-way it leaves the main file shorter than its header
    says and the -wal whole. SQLite replays the -wal: every row is there."""
    before, wal, after = _checkpoint_cut_short(tmp_path)
    page = int.from_bytes(after[16:18], "big")
    old, new = len(before) // page, len(after) // page
    assert new > old + 2
    written = {"first new page": old + 1, "half way": (old + new) // 2, "last page": new - 1}[where]
    path = tmp_path / "killed.sqlite"
    path.write_bytes(after[: written * page])
    path.with_name(path.name + "-wal").write_bytes(wal)
    assert main_file_shorter_than_header(path)
    assert _check_store(path, set(range(200))) == ""
    with ResultStore(path) as store:
        assert len(store) == 200


def test_the_same_main_file_without_its_wal_is_refused_and_untouched(tmp_path):
    """Without the -wal the short main file has lost rows: SQLite calls it malformed, and the store
    refuses it, leaving it as it was and nothing beside it."""
    before, wal, after = _checkpoint_cut_short(tmp_path)
    page = int.from_bytes(after[16:18], "big")
    path = tmp_path / "lost" / "killed.sqlite"
    path.parent.mkdir()
    cut = after[: (len(before) // page + len(after) // page) // 2 * page]
    path.write_bytes(cut)
    with pytest.raises(InputError, match="(damaged|truncated).*left untouched"):
        ResultStore(path)
    assert path.read_bytes() == cut
    assert sorted(p.name for p in path.parent.iterdir()) == ["killed.sqlite"]


def test_another_applications_wal_database_is_refused_and_nothing_is_left_beside_it(tmp_path):
    path = tmp_path / "other.db"
    db = sqlite3.connect(path)
    db.execute("PRAGMA journal_mode=WAL")
    db.execute("CREATE TABLE accounts (id INTEGER)")
    db.commit()
    db.close()
    before = path.read_bytes()
    with pytest.raises(InputError, match="another application"):
        ResultStore(path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["other.db"]


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kills", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="store-kills-"))
    try:
        t0 = time.perf_counter()
        result = kill_loop(folder, args.kills, args.seed)
        print(result.line(), f"({time.perf_counter() - t0:.0f} s)")
        for failure in result.failures:
            print("FAILED", failure)
    finally:
        shutil.rmtree(folder)
    sys.exit(1 if result.failures else 0)
