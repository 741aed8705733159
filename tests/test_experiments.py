"""The sweep engine: configs and their keys, common random numbers, caching, aggregation."""

from __future__ import annotations

import math
import os
import time
import zlib
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import pytest

from occplan.engine.store import ResultStore
from occplan.engine.sweep import (
    MODEL_VERSION,
    RunConfig,
    Sweep,
    canonical_prior,
    parse_camera_sets,
    parse_int_list,
    parse_priors,
    run_sweep,
    summarize,
)
from occplan.errors import InputError
from occplan.model.room import load_room
from occplan.seeding import run_seed

ROOMS = Path(__file__).resolve().parent.parent / "rooms"


# ---------------------------------------------------------------------------------------------
# A small deterministic stand-in for occplan.engine.run.run_once (same signature), used by the engine
# tests of this file, test_executors.py and test_store.py.
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FakeResult:
    rmse_tr: float
    rmse_occ: float
    rmse_max: float
    recoveries: int
    visibility: dict
    seconds: float
    ms_per_step: float

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> FakeResult:
        return cls(**d)


def fake_run(room, mounts, n_occluders, prior, steps, seed, settings, **world):
    """Numbers that depend only on the arguments (as a real run's do), plus optional slowness
    (environment variable OCCPLAN_FAKE_DELAY, seconds) for the interruption tests."""
    delay = float(os.environ.get("OCCPLAN_FAKE_DELAY", "0"))
    if delay:
        time.sleep(delay)
    ids = [m.id for m in mounts]
    rng = np.random.default_rng(
        [seed, n_occluders, steps, zlib.crc32(prior.encode()), zlib.crc32(",".join(ids).encode())]
    )
    base = 10.0 / len(ids) + 0.05 * n_occluders + (0.0 if prior == "perfect" else 1.0)
    return FakeResult(
        rmse_tr=float(base + rng.normal(0, 0.3)),
        rmse_occ=0.0 if prior == "perfect" else float(rng.uniform(2, 20)),
        rmse_max=21.3 + float(rng.normal(0, 0.1)),
        recoveries=int(rng.integers(0, 3)),
        visibility={i: {"seen": float(rng.uniform()), "people": float(rng.uniform())} for i in ids},
        seconds=0.01,
        ms_per_step=float(rng.uniform(0.5, 1.0)),
    )


CALLS: list[str] = []


def counting_fake_run(room, mounts, n_occluders, prior, steps, seed, settings, **world):
    CALLS.append(f"{[m.id for m in mounts]}|{prior}|{n_occluders}|{seed}")
    return fake_run(room, mounts, n_occluders, prior, steps, seed, settings, **world)


def comparable(result) -> list:
    """Everything of a sweep's results except timings (which differ run to run)."""
    out = []
    for rec in result.records:
        v = {k: x for k, x in rec.values.items() if k != "seconds" and "ms_per_step" not in k}
        out.append((rec.config.key(), v))
    return out


@pytest.fixture(scope="module")
def room():
    return load_room(ROOMS / "paper-sim-open.toml")


def small_sweep(room, **kw) -> Sweep:
    args = dict(
        room=room,
        camera_sets=(("c1", "c3"), ("c1", "c3", "c5", "c7")),
        priors=("none", "sigma-v=8", "perfect"),
        crowd_sizes=(10, 40),
        runs=3,
        steps=50,
        particles=100,
        base_seed=7,
    )
    args.update(kw)
    return Sweep(**args)


# ---------------------------------------------------------------------------------------------


def test_config_key_covers_every_field_and_the_room(room):
    cfg = small_sweep(room).configs()[0]
    assert cfg.model_version == MODEL_VERSION
    assert cfg.key() == RunConfig.from_dict(cfg.to_dict()).key()
    assert hash(cfg) == hash(RunConfig.from_dict(cfg.to_dict()))
    changes = dict(
        room_hash="0" * 64,
        cameras=("c1", "c5"),
        prior="perfect" if cfg.prior != "perfect" else "none",
        n_occluders=cfg.n_occluders + 1,
        steps=cfg.steps + 1,
        particles=cfg.particles + 1,
        resampler="stratified",
        seed=cfg.seed + 1,
        run=cfg.run + 1,
        tracker_options=(("p_detect", 0.9),),
        world_options=(("object_path", "loop"),),
        model_version="0-test",
    )
    keys = {cfg.key()}
    for name, value in changes.items():
        keys.add(replace(cfg, **{name: value}).key())
    assert len(keys) == len(changes) + 1
    # the key is tied to the room's geometry, not to its name
    other = load_room(ROOMS / "paper-sim.toml")
    assert (
        Sweep(room=other, camera_sets=(("c1",),), priors=("none",), crowd_sizes=(1,))
        .configs()[0]
        .room_hash
        != cfg.room_hash
    )


def test_sweep_is_a_product_with_common_random_numbers(room):
    sw = small_sweep(room)
    cfgs = sw.configs()
    assert len(cfgs) == 2 * 3 * 2 * 3
    assert len({c.key() for c in cfgs}) == len(cfgs)
    for r in range(3):
        seeds = {c.seed for c in cfgs if c.run == r}
        assert seeds == {run_seed(7, r)}
    assert len({c.seed for c in cfgs}) == 3
    # another base seed moves every run
    assert {c.seed for c in small_sweep(room, base_seed=8).configs()}.isdisjoint(
        {c.seed for c in cfgs}
    )


def test_prior_spellings_are_canonical():
    assert canonical_prior("sigma-v=8.0") == "sigma-v=8"
    assert canonical_prior(" Sigma_V=0.5 ") == "sigma-v=0.5"
    assert canonical_prior("NONE") == "none"
    for bad in ("sigma-v=0", "sigma-v=-1", "sigma-v=x", "sigma-v=inf", "great", ""):
        with pytest.raises(InputError, match="--prior"):
            canonical_prior(bad)
    assert parse_priors("none,sigma-v=8,perfect,sigma-v=8.0") == ["none", "sigma-v=8", "perfect"]


def test_cli_lists(room):
    assert parse_int_list("0..40:20,55", "--occluders") == [0, 20, 40, 55]
    assert parse_int_list("40", "--occluders") == [40]
    with pytest.raises(InputError, match="--occluders"):
        parse_int_list("forty", "--occluders")
    with pytest.raises(InputError, match="--occluders"):
        parse_int_list("9..3", "--occluders")
    sets = parse_camera_sets(room, "2..4")
    assert [len(s) for s in sets] == [2, 3, 4]
    assert sets[2] == room.camera_sets["n4"]
    assert parse_camera_sets(room, ["n4;n4-mid", "c1,c2"]) == [
        room.camera_sets["n4"],
        room.camera_sets["n4-mid"],
        ("c1", "c2"),
    ]
    with pytest.raises(InputError, match="c99"):
        parse_camera_sets(room, "c1,c99")
    with pytest.raises(InputError, match="--cameras"):
        parse_camera_sets(room, "2..9")


def test_store_makes_a_repeated_sweep_free_and_a_partial_one_compute_the_rest(room, tmp_path):
    sw = small_sweep(room)
    with ResultStore(tmp_path / "s.sqlite") as store:
        CALLS.clear()
        part = run_sweep(
            room,
            sw.configs()[:10],
            store=store,
            workers=1,
            run_fn=counting_fake_run,
            result_type=FakeResult,
        )
        assert part.computed == 10 and len(CALLS) == 10
        CALLS.clear()
        full = run_sweep(
            room, sw, store=store, workers=1, run_fn=counting_fake_run, result_type=FakeResult
        )
        assert (full.computed, full.cached) == (26, 10) and len(CALLS) == 26
        CALLS.clear()
        again = run_sweep(
            room, sw, store=store, workers=1, run_fn=counting_fake_run, result_type=FakeResult
        )
        assert (again.computed, again.cached) == (0, 36) and CALLS == []
    fresh = run_sweep(room, sw, workers=1, run_fn=fake_run, result_type=FakeResult)
    assert comparable(again) == comparable(fresh)
    assert all(isinstance(r.result, FakeResult) for r in again.records)


def test_summaries_mean_and_t_interval(room):
    sw = small_sweep(room)
    res = run_sweep(room, sw, workers=1, run_fn=fake_run, result_type=FakeResult)
    summaries = res.summaries()
    assert len(summaries) == 12
    s = summaries[0]
    runs = [
        r.result.rmse_tr
        for r in res.records
        if r.config.group() == s.config and r.config.cameras == s.cameras
    ]
    assert len(runs) == 3 and s.runs == 3
    assert s.rmse_tr == pytest.approx(np.mean(runs))
    # Student t, 2 degrees of freedom: t_0.975 = 4.302653 (table value)
    half = 4.302653 * np.std(runs, ddof=1) / math.sqrt(3)
    assert s.rmse_tr_ci95 == pytest.approx((np.mean(runs) - half, np.mean(runs) + half), rel=1e-6)
    assert set(s.visibility) == set(s.cameras)
    assert 0 <= s.visibility[s.cameras[0]]["seen"] <= 1
    assert summarize(res.records)[3].to_dict()["prior"] == summaries[3].prior


def test_sweep_rejects_bad_settings(room):
    with pytest.raises(InputError, match="--runs"):
        small_sweep(room, runs=0)
    with pytest.raises(InputError, match="--occluders"):
        small_sweep(room, crowd_sizes=(-1,))
    with pytest.raises(InputError, match="c42"):
        small_sweep(room, camera_sets=(("c42",),))


@pytest.mark.parametrize(
    "args, message",
    [
        (["--prior", "bogus"], "--prior"),
        (["--cameras", "2..9"], "--cameras"),
        (["--cameras", "c1,c99"], "c99"),
        (["--occluders", "lots"], "--occluders"),
        (["--runs", "0"], "--runs"),
        (["--scheduler", "tcp://127.0.0.1:9"], "--scheduler"),
        (["--executor", "slurm"], "--executor"),
        (["--workers", "0"], "--workers"),
    ],
)
def test_sweep_command_rejects_bad_options_in_one_line(args, message, tmp_path, capsys):
    from occplan.cli import main

    store = tmp_path / "r.sqlite"
    with pytest.raises(SystemExit) as exc:
        main(["sweep", str(ROOMS / "paper-sim-open.toml"), "--store", str(store), *args])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_sweep_command_end_to_end(tmp_path, capsys):
    import json

    from occplan.cli import main

    store, out = tmp_path / "r.sqlite", tmp_path / "out"
    args = [
        "sweep",
        str(ROOMS / "paper-sim-open.toml"),
        "--cameras",
        "2;n4-mid",
        "--prior",
        "none,perfect",
        "--occluders",
        "0,10",
        "--runs",
        "2",
        "--steps",
        "20",
        "--particles",
        "50",
        "--workers",
        "1",
        "--store",
        str(store),
        "--out",
        str(out),
    ]
    main(args)  # success returns normally
    text = " ".join(capsys.readouterr().out.split())
    assert "16 runs computed" in text and "n4-mid 4 perfect 10 2" in text
    rows = (out / "sweep.csv").read_text().splitlines()
    assert len(rows) == 1 + 8 and rows[0].startswith("cameras,n_cameras,prior,occluders")
    doc = json.loads((out / "sweep.json").read_text())
    assert len(doc["configurations"]) == 8 and len(doc["runs"]) == 16
    assert all(len(c["rmse_tr_runs"]) == 2 for c in doc["configurations"])
    main(args)
    assert "0 runs computed, 16 from" in " ".join(capsys.readouterr().out.split())


def test_model_version_follows_the_code_not_its_comments(tmp_path):
    from occplan.engine.sweep import code_fingerprint

    src = tmp_path / "world.py"
    src.write_text('"""Doc."""\n\ndef step(x):\n    """Move."""\n    return x + 1  # one\n')
    base = code_fingerprint([src])
    src.write_text('"""Other doc."""\n\n\ndef step(x):\n    # a comment\n    return x + 1\n')
    assert code_fingerprint([src]) == base
    src.write_text('"""Doc."""\n\ndef step(x):\n    return x + 2\n')
    assert code_fingerprint([src]) != base
    assert MODEL_VERSION.endswith(code_fingerprint())


def test_the_fingerprint_covers_every_simulation_source_and_sees_any_edit(tmp_path):
    """Found by walking the imports of the run function's module: every file it reaches is in the
    fingerprint, a file nobody imports is not, and an edit to any covered file changes it."""
    import shutil

    from occplan.engine.sweep import PACKAGE_ROOT, code_fingerprint, simulation_sources

    pkg = tmp_path / "occplan"
    shutil.copytree(PACKAGE_ROOT, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    sources = simulation_sources(root=pkg)
    names = {p.relative_to(pkg).as_posix() for p in sources}
    for must in ("seeding.py", "errors.py"):
        assert must in names
    assert not any(n.startswith("cli/") for n in names), "the CLI cannot change a simulated number"
    base = code_fingerprint(root=pkg)
    assert base == code_fingerprint(sources, root=pkg)
    for path in sources:
        text = path.read_text()
        path.write_text(text + "\n_EDITED = 1\n")
        assert code_fingerprint(root=pkg) != base, f"an edit to {path.name} went unseen"
        path.write_text(text)
    assert code_fingerprint(root=pkg) == base
