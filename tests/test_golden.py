"""Nothing moved a number: fixed runs, regions and the README's plan against a fixture made by code.

`tests/golden/*.json` was written by `python tests/test_golden.py --write` at commit f4e4232 (before the
restructuring of issue 11) and is only rewritten on purpose, when a change is meant to move numbers.
Every field the fixture stores is compared exactly (floats bit for bit through JSON's shortest repr),
except wall-clock timings and file paths; fields added later (issue 14's metrics) are not in it and
are left out of the comparison (`_stored`), so a new field never needs a rewrite.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

HERE = Path(__file__).resolve().parent
GOLDEN = HERE / "golden"
ROOMS = HERE.parent / "rooms"

#: Fields that are wall-clock measurements or machine paths, not simulated numbers.
UNSTABLE = {
    "seconds",
    "ms_per_step",
    "likelihood_ms_per_step",
    "room_file",
    "source",
    "runs_computed",
    "runs_cached",
}

RUN_ROOM = "paper-sim-open"
RUN_PRIORS = ("none", "perfect", "sigma-v=8", "visual-hull")
RUN_SIZE = {"cameras": 4, "occluders": 40, "steps": 150, "particles": 200, "runs": 2, "seed": 7}


def _strip(x):
    if isinstance(x, dict):
        return {k: _strip(v) for k, v in x.items() if k not in UNSTABLE}
    if isinstance(x, list):
        return [_strip(v) for v in x]
    return x


def _cli(args: list[str]) -> dict:
    from occplan.cli import app

    res = CliRunner().invoke(app, args)
    assert res.exit_code in (0, 3), f"occplan {' '.join(args)} exited {res.exit_code}: {res.output}"
    return json.loads(res.stdout)


def collect_runs() -> dict:
    """Every field of each RunResult: paper-sim-open, N = 4, M = 40, each prior mode, two runs."""
    from occplan.engine.run import run_once
    from occplan.model.room import load_room
    from occplan.seeding import run_seed
    from occplan.tracking.filter import TrackerSettings

    room = load_room(ROOMS / f"{RUN_ROOM}.toml")
    s = RUN_SIZE
    out = {}
    for prior in RUN_PRIORS:
        runs = []
        for r in range(s["runs"]):
            res = run_once(
                room,
                s["cameras"],
                s["occluders"],
                prior,
                s["steps"],
                run_seed(s["seed"], r),
                TrackerSettings(n_particles=s["particles"]),
            )
            runs.append(_strip(res.to_dict()))
        out[prior] = runs
    return out


def _digest_polygons(doc: dict) -> dict:
    """Each region's polygon as the SHA-256 of its JSON (the fixture stays small; any change of a
    vertex still shows)."""
    for region in doc["regions"]:
        region["polygon"] = hashlib.sha256(json.dumps(region["polygon"]).encode()).hexdigest()
    return doc


def collect_regions() -> dict:
    """`occplan regions ROOM --json` of every sample room (polygons as digests)."""
    return {
        p.stem: _digest_polygons(_strip(_cli(["regions", str(p), "--json"])))
        for p in sorted(ROOMS.glob("*.toml"))
    }


def collect_plan(store: Path) -> dict:
    """The README's plan at --fidelity quick, with a fresh store."""
    args = ["plan", str(ROOMS / "paper-sim.toml"), "--target-rmse", "3", "--occluders", "40"]
    args += ["--fidelity", "quick", "--json", "--store", str(store)]
    return _strip(_cli(args))


def _load(name: str) -> dict:
    return json.loads((GOLDEN / f"{name}.json").read_text())


def _stored(new, old):
    """`new` restricted to the keys the fixture `old` has, at every depth (a key the fixture has
    and `new` lacks stays missing, so the comparison still fails)."""
    if isinstance(new, dict) and isinstance(old, dict):
        return {k: _stored(new[k], old[k]) for k in old if k in new}
    if isinstance(new, list) and isinstance(old, list) and len(new) == len(old):
        return [_stored(a, b) for a, b in zip(new, old, strict=True)]
    return new


def test_runs_give_the_numbers_they_gave_before_the_restructuring():
    old = _load("runs")
    assert _stored(collect_runs(), old) == old


def test_regions_of_every_sample_room_are_unchanged():
    old = _load("regions")
    assert _stored(collect_regions(), old) == old


@pytest.mark.slow
def test_the_readme_plan_at_quick_fidelity_is_unchanged(tmp_path):
    old = _load("plan_quick")
    assert _stored(collect_plan(tmp_path / "r.sqlite"), old) == old


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python tests/test_golden.py --write   (rewrites tests/golden/*.json)")
    import tempfile

    GOLDEN.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        parts = {
            "runs": collect_runs(),
            "regions": collect_regions(),
            "plan_quick": collect_plan(Path(tmp) / "r.sqlite"),
        }
    for name, data in parts.items():
        (GOLDEN / f"{name}.json").write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
        print(f"wrote {GOLDEN / name}.json")
