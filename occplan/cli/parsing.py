"""The command line's list values: `--occluders 0..80:20`, `--cameras "2..8;n4-mid"`,
`--prior none,sigma-v=8,perfect` (the commands' parsers; the engine takes the parsed values)."""

from __future__ import annotations

import re
from collections.abc import Sequence

from occplan.errors import InputError
from occplan.model.room import Room, select_mounts
from occplan.prior_spec import PriorSpec

__all__ = ["parse_camera_sets", "parse_int_list", "parse_priors"]

_RANGE_RE = re.compile(r"^(\d+)\s*\.\.\s*(\d+)(?::(\d+))?$")


def parse_int_list(spec: str, option: str) -> list[int]:
    """`40`, `0,20,40` or `0..80:20` (inclusive range, optional step) -> integers; errors name
    `option`."""
    out: list[int] = []
    for part in (p.strip() for p in str(spec).split(",")):
        if not part:
            continue
        m = _RANGE_RE.match(part)
        if m:
            a, b, s = int(m.group(1)), int(m.group(2)), int(m.group(3) or 1)
            if b < a or s < 1:
                raise InputError(f"{option}: empty range {part!r}")
            out.extend(range(a, b + 1, s))
        elif part.isdigit():
            out.append(int(part))
        else:
            raise InputError(f"{option}: {part!r} is not an integer or a range A..B[:STEP]")
    if not out:
        raise InputError(f"{option}: no value given")
    return list(dict.fromkeys(out))


def parse_camera_sets(room: Room, specs: str | Sequence[str]) -> list[tuple[str, ...]]:
    """Resolve `--cameras` values to mount-id tuples.

    Each value is a ';'-separated list of items; the option may be repeated. An item is a range
    `A..B[:STEP]` (one set per count N, each by `select_mounts`), a count `N`, a camera-set id of
    the room, or a comma list of mount ids (one set). Duplicates are dropped, order kept.
    """
    if isinstance(specs, str):
        specs = [specs]
    sets: list[tuple[str, ...]] = []
    for spec in specs:
        for item in (s.strip() for s in str(spec).split(";")):
            if not item:
                continue
            if _RANGE_RE.match(item):
                for n in parse_int_list(item, "--cameras"):
                    sets.append(tuple(x.id for x in select_mounts(room, n)))
            else:
                sets.append(tuple(x.id for x in select_mounts(room, item)))
    if not sets:
        raise InputError("--cameras: no camera set given")
    return list(dict.fromkeys(sets))


def parse_priors(spec: str | Sequence[str]) -> list[PriorSpec]:
    """`none,sigma-v=8,perfect` (comma list; the option may be repeated) -> prior specs, in
    order, duplicates (`sigma-v=8` and `sigma-v=8.0`) dropped."""
    specs = [spec] if isinstance(spec, str) else list(spec)
    out = [PriorSpec.of(p) for s in specs for p in str(s).split(",") if p.strip()]
    if not out:
        raise InputError("--prior: no prior mode given")
    return list(dict.fromkeys(out))
