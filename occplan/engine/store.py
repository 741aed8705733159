"""The results store: one SQLite file of finished runs, keyed by the hash of their `RunConfig`.

Rows hold plain values and JSON text only (never pickle), so a store received from someone else is
safe to open. The store uses WAL journaling and commits every row on its own, so a sweep that is
interrupted (Ctrl-C, or the process killed) loses no finished run and leaves a file that opens
cleanly. Before any write, SQLite itself judges the file on a read-only connection (replaying a
-wal left by a killed writer, then `PRAGMA quick_check`); a file that is not an occplan store (not
SQLite, truncated or damaged by SQLite's judgement, another application's database, another store
format) is refused with an `InputError` and never written to.
"""

from __future__ import annotations

import csv
import json
import math
import sqlite3
import time
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from occplan.errors import InputError, ParameterError

DEFAULT_PATH = Path(".occplan") / "results.sqlite"
STORE_FORMAT = "occplan-results/1"
_SQLITE_MAGIC = b"SQLite format 3\x00"

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    key TEXT PRIMARY KEY,
    room_hash TEXT NOT NULL,
    room_name TEXT NOT NULL,
    model_version TEXT NOT NULL,
    cameras TEXT NOT NULL,
    prior TEXT NOT NULL,
    n_occluders INTEGER NOT NULL,
    steps INTEGER NOT NULL,
    particles INTEGER NOT NULL,
    run INTEGER NOT NULL,
    seed INTEGER NOT NULL,
    rmse_tr REAL,
    rmse_occ REAL,
    seconds REAL,
    created REAL NOT NULL,
    config TEXT NOT NULL,
    result TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS runs_room ON runs (room_hash);
CREATE INDEX IF NOT EXISTS runs_version ON runs (model_version);
"""

#: Columns of `export_csv`, in order (config fields, then the headline result numbers).
EXPORT_COLUMNS = (
    "key",
    "room_name",
    "room_hash",
    "model_version",
    "cameras",
    "prior",
    "n_occluders",
    "steps",
    "particles",
    "run",
    "seed",
    "rmse_tr",
    "rmse_occ",
    "seconds",
    "created",
)


@dataclass(frozen=True)
class StoreInfo:
    """What `occplan store info` shows."""

    path: str
    runs: int
    size_bytes: int
    rooms: tuple[tuple[str, str, int], ...]  # (room_hash, room_name, runs)
    model_versions: tuple[tuple[str, int], ...]  # (version, runs)
    oldest: float | None
    newest: float | None
    compute_seconds: float


def _finite_or_none(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _json_default(obj: Any) -> Any:
    # numpy scalars and arrays that slipped through a result's to_dict()
    if hasattr(obj, "tolist"):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def dumps(obj: Any) -> str:
    """Canonical JSON (sorted keys, no NaN literals: non-finite floats become null)."""
    return json.dumps(plain(obj), sort_keys=True, separators=(",", ":"), default=_json_default)


def plain(obj: Any) -> Any:
    """`obj` as plain JSON values: numpy scalars and arrays to lists, non-finite floats to None."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Mapping):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [plain(v) for v in obj]
    if hasattr(obj, "tolist"):
        return plain(obj.tolist())
    return obj


def check_store_file(path: Path) -> None:
    """Refuse a file that exists but is not a sound occplan store, leaving it untouched.

    SQLite judges, on a read-only connection: it replays a -wal file beside the store (a process
    killed inside a checkpoint leaves the main file shorter than its header says while the -wal
    still holds every committed frame), then `PRAGMA quick_check` must find the store whole. Only
    the first 16 bytes are read by hand, to name a file that is not SQLite at all.
    """
    if not path.exists():
        return
    if path.is_dir():
        raise InputError(f"{path}: is a directory, not a results store")
    try:
        with path.open("rb") as fh:
            magic = fh.read(len(_SQLITE_MAGIC))
    except OSError as exc:
        raise InputError(f"{path}: cannot read results store ({exc.strerror or exc})") from None
    if path.stat().st_size == 0:
        return  # an empty file (e.g. created by `touch`): nothing to lose, becomes a new store
    if magic != _SQLITE_MAGIC:
        raise InputError(f"{path}: not an SQLite file, so not an occplan results store")
    beside = [path.with_name(path.name + tail) for tail in ("-wal", "-shm")]
    there = [p.exists() for p in beside]
    try:
        _ask_sqlite(path)
    except BaseException:
        # a read-only connection creates an empty -wal and a -shm beside a WAL-mode file: a
        # refused file keeps no file beside it that was not there before
        for p, was_there in zip(beside, there, strict=True):
            if not was_there and (p.name.endswith("-shm") or _empty(p)):
                p.unlink(missing_ok=True)
        raise


def _empty(path: Path) -> bool:
    try:
        return path.stat().st_size == 0
    except OSError:
        return False


def _ask_sqlite(path: Path) -> None:
    """Open `path` read-only; refuse it unless SQLite reads it as a whole occplan store."""
    try:
        db = sqlite3.connect(path.resolve().as_uri() + "?mode=ro", uri=True, timeout=60.0)
    except sqlite3.Error as exc:
        raise InputError(f"{path}: cannot open results store ({exc})") from None
    try:
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        if not tables:
            return  # an SQLite file without tables (a store created, never written) becomes one
        if "runs" not in tables:
            raise InputError(
                f"{path}: an SQLite database of another application, not an occplan "
                "results store; it was left untouched"
            )
        row = (
            db.execute("SELECT value FROM meta WHERE key='format'").fetchone()
            if "meta" in tables
            else None
        )
        if row is None or row[0] != STORE_FORMAT:
            found = row[0] if row else "none"
            raise InputError(f"{path}: results store format {found!r} is not {STORE_FORMAT!r}")
        found = [r[0] for r in db.execute("PRAGMA quick_check(3)")]
        if found != ["ok"]:
            what = "; ".join(ln.strip("* ") for r in found for ln in str(r).splitlines())
            raise InputError(
                f"{path}: results store is damaged (SQLite's quick_check: {what}); it was left "
                "untouched"
            )
    except sqlite3.Error as exc:
        code = getattr(exc, "sqlite_errorcode", 0) & 0xFF
        if code in (sqlite3.SQLITE_CORRUPT, sqlite3.SQLITE_NOTADB):
            raise InputError(
                f"{path}: results store is damaged or truncated (SQLite: {exc}); it was left "
                "untouched"
            ) from None
        raise InputError(
            f"{path}: cannot read results store ({exc}); it was left untouched"
        ) from None
    finally:
        db.close()


class ResultStore:
    """Finished runs on disk: `get_many(keys)`, `put(...)`, `info()`, `export_csv()`, `prune()`.

    Only the process that owns the store object writes to it (in a sweep, the parent process, from
    the executor's stream of finished runs). Several processes may use one file at once: SQLite's
    locking and a busy timeout serialise their writes.
    """

    def __init__(self, path: str | Path = DEFAULT_PATH, *, create: bool = True) -> None:
        self.path = Path(path)
        check_store_file(self.path)
        if not self.path.exists() or self.path.stat().st_size == 0:
            if not create:
                raise InputError(f"{self.path}: no results store here (run a sweep first)")
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise InputError(
                    f"{self.path}: cannot create the store's folder ({exc.strerror or exc})"
                ) from None
        try:
            self._db = sqlite3.connect(str(self.path), timeout=60.0, isolation_level=None)
        except sqlite3.Error as exc:
            raise InputError(f"{self.path}: cannot open results store ({exc})") from None
        try:
            self._open()
        except sqlite3.DatabaseError as exc:
            self._db.close()
            raise InputError(
                f"{self.path}: not a usable results store ({exc}); it was left untouched"
            ) from None
        except BaseException:  # refused (InputError): close now, leaving no -wal/-shm beside it
            self._db.close()
            raise

    def _open(self) -> None:
        db = self._db  # check_store_file has found the file empty, new or a sound store
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        db.execute("PRAGMA journal_mode=WAL")
        db.execute("PRAGMA synchronous=NORMAL")
        if not tables:
            with self._transaction():
                for stmt in filter(None, (s.strip() for s in _SCHEMA.split(";"))):
                    db.execute(stmt)
                db.execute(
                    "INSERT OR REPLACE INTO meta (key, value) VALUES ('format', ?)", (STORE_FORMAT,)
                )

    # -- plumbing -------------------------------------------------------------------------------

    class _Tx:
        def __init__(self, db: sqlite3.Connection) -> None:
            self.db = db

        def __enter__(self) -> sqlite3.Connection:
            self.db.execute("BEGIN IMMEDIATE")
            return self.db

        def __exit__(self, exc_type: Any, *_: Any) -> None:
            self.db.execute("ROLLBACK" if exc_type else "COMMIT")

    def _transaction(self) -> ResultStore._Tx:
        return ResultStore._Tx(self._db)

    def close(self) -> None:
        """Close the connection (the WAL is checkpointed into the main file)."""
        if self._db is not None:
            try:
                self._db.close()
            finally:
                self._db = None  # type: ignore[assignment]

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *_: Any) -> None:
        self.close()

    def __len__(self) -> int:
        return int(self._db.execute("SELECT COUNT(*) FROM runs").fetchone()[0])

    # -- reading and writing --------------------------------------------------------------------

    def get_many(self, keys: Iterable[str]) -> dict[str, dict[str, Any]]:
        """Results (as plain dicts) of the keys present in the store."""
        keys = list(keys)
        out: dict[str, dict[str, Any]] = {}
        chunk = 500
        for i in range(0, len(keys), chunk):
            part = keys[i : i + chunk]
            marks = ",".join("?" * len(part))
            for key, result in self._db.execute(
                f"SELECT key, result FROM runs WHERE key IN ({marks})", part
            ):
                out[key] = self._json(result, key)
        return out

    def _json(self, text: Any, key: str) -> Any:
        """A stored JSON column; anything else (bytes, a pickle, garbage) is a clear error."""
        try:
            if not isinstance(text, str):
                raise TypeError(f"a {type(text).__name__} value, not JSON text")
            return json.loads(text)
        except (TypeError, ValueError) as exc:
            raise InputError(
                f"{self.path}: run {str(key)[:16]} holds no valid JSON ({exc}); the store is "
                "damaged or was not written by occplan"
            ) from None

    def get(self, key: str) -> dict[str, Any] | None:
        return self.get_many([key]).get(key)

    def put(
        self, key: str, config: Mapping[str, Any], result: Mapping[str, Any], room_name: str = ""
    ) -> None:
        """Write one finished run and commit at once (the first result of a key is kept)."""
        with self._transaction() as db:
            db.execute(
                "INSERT OR IGNORE INTO runs (key, room_hash, room_name, model_version, cameras, "
                "prior, n_occluders, steps, particles, run, seed, rmse_tr, rmse_occ, seconds, "
                "created, config, result) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)",
                (
                    key,
                    config["room_hash"],
                    room_name,
                    config["model_version"],
                    ",".join(config["cameras"]),
                    config["prior"],
                    int(config["n_occluders"]),
                    int(config["steps"]),
                    int(config["particles"]),
                    int(config["run"]),
                    int(config["seed"]),
                    _finite_or_none(result.get("rmse_tr")),
                    _finite_or_none(result.get("rmse_occ")),
                    _finite_or_none(result.get("seconds")),
                    time.time(),
                    dumps(config),
                    dumps(result),
                ),
            )

    def rows(self) -> Iterator[dict[str, Any]]:
        """Every run as a dict of the export columns plus `config` and `result` (parsed JSON)."""
        cols = ", ".join(EXPORT_COLUMNS)
        for row in self._db.execute(
            f"SELECT {cols}, config, result FROM runs ORDER BY room_hash, cameras, prior, "
            "n_occluders, run"
        ):
            d = dict(zip(EXPORT_COLUMNS, row[: len(EXPORT_COLUMNS)], strict=True))
            d["config"] = self._json(row[-2], d["key"])
            d["result"] = self._json(row[-1], d["key"])
            yield d

    # -- maintenance ----------------------------------------------------------------------------

    def info(self) -> StoreInfo:
        db = self._db
        n, oldest, newest, secs = db.execute(
            "SELECT COUNT(*), MIN(created), MAX(created), COALESCE(SUM(seconds), 0) FROM runs"
        ).fetchone()
        rooms = tuple(
            (h, name, int(c))
            for h, name, c in db.execute(
                "SELECT room_hash, MAX(room_name), COUNT(*) FROM runs GROUP BY room_hash "
                "ORDER BY COUNT(*) DESC"
            )
        )
        versions = tuple(
            (v, int(c))
            for v, c in db.execute(
                "SELECT model_version, COUNT(*) FROM runs GROUP BY model_version ORDER BY 1"
            )
        )
        size = self.path.stat().st_size
        wal = self.path.with_name(self.path.name + "-wal")
        if wal.exists():
            size += wal.stat().st_size
        return StoreInfo(str(self.path), int(n), size, rooms, versions, oldest, newest, float(secs))

    def export_csv(self, out: IO[str]) -> int:
        """Write one CSV row per run (columns `EXPORT_COLUMNS` then the result's scalar fields)."""
        rows = list(self.rows())
        extra: list[str] = []
        for r in rows:
            for k, v in r["result"].items():
                if k not in EXPORT_COLUMNS and k not in extra and not isinstance(v, dict | list):
                    extra.append(k)
        writer = csv.writer(out)
        writer.writerow([*EXPORT_COLUMNS, *extra])
        for r in rows:
            writer.writerow(
                [r[c] for c in EXPORT_COLUMNS] + [r["result"].get(k, "") for k in extra]
            )
        return len(rows)

    def prune(
        self,
        *,
        model_version: str | None = None,
        not_model_version: str | None = None,
        older_than_s: float | None = None,
        room_hash: str | None = None,
        dry_run: bool = False,
    ) -> int:
        """Delete the runs matching every given filter; returns how many (at least one filter)."""
        where: list[str] = []
        args: list[Any] = []
        if model_version is not None:
            where.append("model_version = ?")
            args.append(model_version)
        if not_model_version is not None:
            where.append("model_version != ?")
            args.append(not_model_version)
        if older_than_s is not None:
            where.append("created < ?")
            args.append(time.time() - older_than_s)
        if room_hash is not None:
            where.append("room_hash LIKE ?")
            args.append(room_hash + "%")
        if not where:
            raise ParameterError(
                "filters",
                "give at least one (model_version, not_model_version, older_than_s, room_hash)",
            )
        cond = " AND ".join(where)
        if dry_run:
            return int(
                self._db.execute(f"SELECT COUNT(*) FROM runs WHERE {cond}", args).fetchone()[0]
            )
        with self._transaction() as db:
            n = db.execute(f"DELETE FROM runs WHERE {cond}", args).rowcount
        self._db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        return int(n)


def open_store(path: str | Path | None = None, *, create: bool = True) -> ResultStore:
    """The store at `path` (default `.occplan/results.sqlite` in the working directory)."""
    return ResultStore(DEFAULT_PATH if path is None else path, create=create)
