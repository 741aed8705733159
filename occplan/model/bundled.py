"""The sample rooms that ship with occplan, found by name (`occplan plan paper-sim ...`).

In a wheel they are package data (`occplan/rooms/`, hatch force-include of the top-level `rooms/`);
in a source checkout they are the top-level `rooms/` itself.
"""

from __future__ import annotations

import difflib
from pathlib import Path

from occplan.errors import InputError

__all__ = ["bundled_rooms", "resolve_room_path", "rooms_dir"]

_PACKAGE = Path(__file__).resolve().parent.parent


def rooms_dir() -> Path:
    """The folder of the bundled rooms: inside the installed package, else the checkout's."""
    inside = _PACKAGE / "rooms"
    return inside if inside.is_dir() else _PACKAGE.parent / "rooms"


def bundled_rooms() -> dict[str, Path]:
    """Name (the file's stem, e.g. `paper-sim`) -> room file, sorted by name."""
    d = rooms_dir()
    files = [*d.glob("*.toml"), *d.glob("*.json")] if d.is_dir() else []
    rooms: dict[str, Path] = {}
    for p in sorted(files, key=lambda p: (p.stem, p.suffix != ".toml")):
        rooms.setdefault(p.stem, p)  # a TOML file wins over a JSON file of the same name
    return rooms


def resolve_room_path(room: str | Path) -> Path:
    """`room` itself when it is an existing file, else the bundled room of that name; anything else
    is an InputError naming it and what was probably meant: the file with a room suffix
    (`rooms/paper-sim` -> `rooms/paper-sim.toml`), the bundled room of that name or a close one."""
    path = Path(room)
    if path.exists():
        return path
    rooms = bundled_rooms()
    bare = not path.suffix and len(path.parts) == 1  # a room name, not a file name
    if bare and str(room) in rooms:
        return rooms[str(room)]
    hints = (
        [str(path.with_suffix(s)) for s in (".toml", ".json") if not path.suffix]
        if path.name
        else []
    )
    hints = [h for h in hints if Path(h).is_file()]
    if path.stem in rooms and not bare:
        hints.append(f"the bundled room {path.stem}")
    elif not hints:
        close = difflib.get_close_matches(path.stem, list(rooms), n=1)
        hints += [f"the bundled room {c}" for c in close]
    hint = f" (did you mean {' or '.join(hints)}?)" if hints else ""
    if bare:
        names = ", ".join(rooms) or "none"
        raise InputError(f"{room}: file not found, nor a bundled room ({names}){hint}")
    raise InputError(f"{room}: file not found{hint}")
