"""The SQLite results store: plain rows, refuses files it must not touch (kills: test_store_kills.py)."""

from __future__ import annotations

import csv
import io
import sqlite3

import pytest

from occplan.cli import main
from occplan.engine.config import MODEL_VERSION
from occplan.engine.store import EXPORT_COLUMNS, ResultStore
from occplan.errors import InputError, ParameterError

CONFIG = {
    "room_hash": "ab" * 32,
    "cameras": ["c1", "c3"],
    "prior": "none",
    "n_occluders": 40,
    "steps": 100,
    "particles": 200,
    "resampler": "systematic",
    "seed": 12345,
    "run": 0,
    "tracker_options": {},
    "world_options": {},
    "model_version": MODEL_VERSION,
}


def put(store: ResultStore, key: str, **over) -> None:
    cfg = {**CONFIG, **over}
    store.put(key, cfg, {"rmse_tr": 3.5, "rmse_occ": float("nan"), "seconds": 1.0}, "room")


def cli(*args: str) -> int:
    """Run the occplan command in this process; its exit code."""
    try:
        main(list(args))
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


def test_rows_are_plain_json_and_survive_reopening(tmp_path):
    path = tmp_path / "deep" / "dir" / "r.sqlite"
    with ResultStore(path) as s:
        put(s, "k1")
        put(s, "k1", run=9)  # a second result of a key never replaces the first
        assert len(s) == 1
    with ResultStore(path) as s:
        got = s.get("k1")
        assert got == {"rmse_tr": 3.5, "rmse_occ": None, "seconds": 1.0}
        assert s.get("missing") is None
    db = sqlite3.connect(path)
    types = db.execute(
        "SELECT typeof(config), typeof(result), typeof(rmse_tr) FROM runs"
    ).fetchone()
    assert types == ("text", "text", "real")
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    db.close()


@pytest.mark.parametrize(
    "content",
    [b"hello, this is a text file\n" * 10, b"\x80\x04\x95" + bytes(200)],
    ids=["text", "pickle-like"],
)
def test_a_file_that_is_not_sqlite_is_refused_and_untouched(tmp_path, content):
    path = tmp_path / "x.sqlite"
    path.write_bytes(content)
    with pytest.raises(InputError, match="not an SQLite file"):
        ResultStore(path)
    assert path.read_bytes() == content


def test_a_truncated_store_is_refused_and_untouched(tmp_path):
    path = tmp_path / "r.sqlite"
    with ResultStore(path) as s:
        for i in range(200):
            put(s, f"k{i}")
    data = path.read_bytes()
    cut = data[: len(data) // 2 + 100]
    path.write_bytes(cut)
    with pytest.raises(InputError, match="truncated|damaged"):
        ResultStore(path)
    assert path.read_bytes() == cut
    path.write_bytes(data[:60])  # not even a whole header
    with pytest.raises(InputError):
        ResultStore(path)


def test_another_applications_database_is_refused(tmp_path):
    path = tmp_path / "other.db"
    db = sqlite3.connect(path)
    db.execute("CREATE TABLE accounts (id INTEGER)")
    db.commit()
    db.close()
    before = path.read_bytes()
    with pytest.raises(InputError, match="another application"):
        ResultStore(path)
    assert path.read_bytes() == before


def test_missing_store_for_reading(tmp_path):
    with pytest.raises(InputError, match="no results store"):
        ResultStore(tmp_path / "none.sqlite", create=False)
    assert not (tmp_path / "none.sqlite").exists()


def test_info_export_prune(tmp_path):
    path = tmp_path / "r.sqlite"
    with ResultStore(path) as s:
        for i in range(4):
            put(s, f"a{i}", run=i)
        for i in range(3):
            put(s, f"b{i}", run=i, model_version="0", room_hash="cd" * 32)
        info = s.info()
        assert info.runs == 7
        assert dict(info.model_versions) == {"0": 3, MODEL_VERSION: 4}
        assert {h: n for h, _, n in info.rooms} == {"ab" * 32: 4, "cd" * 32: 3}
        buf = io.StringIO()
        assert s.export_csv(buf) == 7
        rows = list(csv.DictReader(io.StringIO(buf.getvalue())))
        assert len(rows) == 7 and tuple(rows[0])[: len(EXPORT_COLUMNS)] == EXPORT_COLUMNS
        assert {r["cameras"] for r in rows} == {"c1,c3"}
        with pytest.raises(ParameterError, match="at least one"):
            s.prune()
        assert s.prune(model_version="0", dry_run=True) == 3 and len(s) == 7
        assert s.prune(model_version="0") == 3 and len(s) == 4
        assert s.prune(older_than_s=3600) == 0
        assert s.prune(room_hash="ab") == 4 and len(s) == 0


def test_store_commands(rooms_dir, tmp_path, capsys):
    path = tmp_path / "r.sqlite"
    with ResultStore(path) as s:
        for i in range(3):
            put(s, f"a{i}", run=i)
        put(s, "old", model_version="0")
    assert cli("store", "info", "--store", str(path)) == 0
    out = capsys.readouterr().out
    assert "4 runs" in out and "outdated" in out
    out_csv = tmp_path / "runs.csv"
    assert cli("store", "export", "--store", str(path), "-o", str(out_csv)) == 0
    assert len(list(csv.DictReader(out_csv.open()))) == 4
    capsys.readouterr()
    assert cli("store", "prune", "--store", str(path), "--outdated") == 0
    assert "removed 1 runs" in capsys.readouterr().out
    with ResultStore(path) as s:
        assert len(s) == 3
    assert cli("store", "prune", "--store", str(path), "--older-than", "2w") == 0  # all are new
    assert "removed 0 runs; 3 runs" in " ".join(capsys.readouterr().out.split())
    assert cli("store", "prune", "--store", str(path), "--older-than", "soon") == 2
    assert "--older-than" in capsys.readouterr().err
    assert cli("store", "prune", "--store", str(path)) == 2  # no filter: nothing removed
    assert "--outdated" in capsys.readouterr().err
    with ResultStore(path) as s:
        assert len(s) == 3
    room = rooms_dir / "paper-sim.toml"
    assert cli("store", "prune", "--store", str(path), "--room", str(room)) == 0
    assert "removed 0 runs" in capsys.readouterr().out  # the rows belong to another room hash
    bad = tmp_path / "bad.sqlite"
    bad.write_text("not a database at all, not even close" * 5)
    assert cli("store", "info", "--store", str(bad)) == 2
    err = capsys.readouterr().err
    assert "not an SQLite file" in err and "Traceback" not in err
