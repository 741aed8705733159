"""The planner's placements kept beside the runs in the results store (an additive table).

`PlacementTable(store)` reads and writes the `placements` table of a `ResultStore`'s SQLite file:
one JSON object per key, a hash of everything the placement depends on (the planner's
`candidates.placement_key`). The table is created on first write; a store without it (written
before it existed) reads as empty, and older occplan versions, which look only at `runs` and
`meta`, still open a store that has it. It lives outside `engine/store.py` because that module is
part of the simulation code's fingerprint (`engine/config.py` imports it): changing it would make
every stored run stale.
"""

from __future__ import annotations

import json
import sqlite3
import time
from collections.abc import Mapping
from typing import Any

from occplan.engine.store import ResultStore, dumps

_TABLE = (
    "CREATE TABLE IF NOT EXISTS placements "
    "(key TEXT PRIMARY KEY, value TEXT NOT NULL, created REAL NOT NULL)"
)


class PlacementTable:
    """`get_placement(key)` / `put_placement(key, value)` on a results store's file."""

    def __init__(self, store: ResultStore) -> None:
        self.store = store

    def get_placement(self, key: str) -> dict[str, Any] | None:
        """The stored placement, or None: also without the table, and for a row that is not a
        JSON object (a cache: the caller computes it again)."""
        try:
            row = self.store._db.execute(
                "SELECT value FROM placements WHERE key = ?", (key,)
            ).fetchone()
        except sqlite3.OperationalError:  # no such table: a store older than the placements
            return None
        try:
            value = json.loads(row[0]) if row is not None and isinstance(row[0], str) else None
        except ValueError:
            return None
        return value if isinstance(value, dict) else None

    def put_placement(self, key: str, value: Mapping[str, Any]) -> None:
        """Keep one placement (canonical JSON) under `key`, replacing any older row."""
        with self.store._transaction() as db:
            db.execute(_TABLE)
            db.execute(
                "INSERT OR REPLACE INTO placements (key, value, created) VALUES (?, ?, ?)",
                (key, dumps(value), time.time()),
            )

    def holds_room(self, room_hash: str, model_version: str) -> bool:
        """True when the store holds some run of this room at this model version (a plan of it
        is then probably a repeat: most of its runs are stored)."""
        row = self.store._db.execute(
            "SELECT 1 FROM runs WHERE room_hash = ? AND model_version = ? LIMIT 1",
            (room_hash, model_version),
        ).fetchone()
        return row is not None


def placement_table(store: Any) -> PlacementTable | None:
    """The placements table of a `ResultStore` (None for anything else, e.g. no store)."""
    return PlacementTable(store) if isinstance(store, ResultStore) else None
