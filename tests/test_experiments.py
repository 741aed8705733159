"""The sweep engine: configs and their keys, common random numbers, caching, aggregation."""

from __future__ import annotations

import math
from dataclasses import asdict, replace

import numpy as np
import pytest
from engine_fakes import FakeResult, comparable, fake_run, small_sweep

from occplan.cli.parsing import parse_camera_sets, parse_int_list, parse_priors
from occplan.engine.config import MODEL_VERSION, RunConfig
from occplan.engine.store import ResultStore
from occplan.engine.sweep import Sweep, run_sweep, summarize
from occplan.errors import InputError, ParameterError
from occplan.prior_spec import PriorMode, PriorSpec
from occplan.seeding import run_seed

CALLS: list[str] = []


def counting_fake_run(room, mounts, n_occluders, prior, steps, seed, settings, **world):
    CALLS.append(f"{[m.id for m in mounts]}|{prior}|{n_occluders}|{seed}")
    return fake_run(room, mounts, n_occluders, prior, steps, seed, settings, **world)


@pytest.fixture(scope="module")
def room(paper_sim_open):
    return paper_sim_open


# ---------------------------------------------------------------------------------------------


def test_config_key_covers_every_field_and_the_room(room, paper_sim):
    cfg = small_sweep(room).configs()[0]
    assert cfg.model_version == MODEL_VERSION
    assert RunConfig.from_dict(cfg.to_dict()) == cfg
    assert cfg.key() == RunConfig.from_dict(cfg.to_dict()).key()
    assert hash(cfg) == hash(RunConfig.from_dict(cfg.to_dict()))
    changes = dict(
        room_hash="0" * 64,
        cameras=("c1", "c5"),
        prior=PriorSpec(PriorMode.PERFECT if cfg.prior.mode != "perfect" else PriorMode.NONE),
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
    assert (
        Sweep(room=paper_sim, camera_sets=(("c1",),), priors=("none",), crowd_sizes=(1,))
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


def test_priors_are_typed_specs_and_every_spelling_keys_the_same_runs(room):
    """A sweep's priors are PriorSpecs however they were spelled; the store key holds the one
    canonical spelling, so `sigma-v=8.0`, `Sigma_V=8` and the spec itself share their runs."""
    spellings = ("sigma-v=8", " Sigma_V=8.0 ", PriorSpec.sensors(8))
    keys = set()
    for p in spellings:
        sw = small_sweep(room, priors=(p,), camera_sets=(("c1",),), crowd_sizes=(4,), runs=1)
        (cfg,) = sw.configs()
        assert cfg.prior == PriorSpec(PriorMode.SIGMA_V, 8.0)
        assert cfg.to_dict()["prior"] == "sigma-v=8"
        assert RunConfig.from_dict(cfg.to_dict()).prior == cfg.prior
        keys.add(cfg.key())
    assert len(keys) == 1
    for bad in ("sigma-v=0", "sigma-v=-1", "sigma-v=x", "sigma-v=inf", "great", ""):
        with pytest.raises(ParameterError) as exc:
            small_sweep(room, priors=(bad,))
        assert exc.value.parameter == "prior"
    assert parse_priors(["none,sigma-v=8", "perfect,sigma-v=8.0"]) == [
        PriorSpec(PriorMode.NONE),
        PriorSpec.sensors(8),
        PriorSpec(PriorMode.PERFECT),
    ]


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
    with pytest.raises(ParameterError, match="c99") as exc:
        parse_camera_sets(room, "c1,c99")
    assert exc.value.parameter == "cameras"
    with pytest.raises(ParameterError) as exc:
        parse_camera_sets(room, "2..9")  # 9 cameras, 8 mounts
    assert exc.value.parameter == "cameras"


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
    # Student t on the log of the mean, 2 degrees of freedom: t_0.975 = 4.302653 (table value)
    half = 4.302653 * np.std(runs, ddof=1) / math.sqrt(3) / np.mean(runs)
    assert s.rmse_tr_ci95 == pytest.approx(
        (np.mean(runs) * math.exp(-half), np.mean(runs) * math.exp(half)), rel=1e-6
    )
    assert set(s.visibility) == set(s.cameras)
    assert 0 <= s.visibility[s.cameras[0]]["seen"] <= 1
    # the result's other numeric fields are averaged too, by name
    draws = [r.result.draws for r in res.records if r.config.group() == s.config]
    assert s.extra == {"draws": pytest.approx(np.mean(draws))}
    assert s.to_dict()["draws"] == s.extra["draws"]
    assert isinstance(s.prior, PriorSpec)
    assert summarize(res.records)[3].to_dict()["prior"] == str(summaries[3].prior)


def test_summaries_read_back_from_the_store_equal_fresh_ones(room, tmp_path):
    """Results go to the store as JSON (non-finite numbers as null) and come back typed: the
    summaries of a repeated sweep are those of the first, and a run without an RMSE_occ (NaN) is
    left out of the mean instead of poisoning it."""

    def with_a_nan(*args, **kw):
        r = fake_run(*args, **kw)
        return replace(r, rmse_occ=math.nan) if args[5] == run_seed(7, 0) else r

    sw = small_sweep(room, runs=2)
    with ResultStore(tmp_path / "s.sqlite") as store:
        kw = dict(store=store, workers=1, run_fn=with_a_nan, result_type=FakeResult)
        fresh = run_sweep(room, sw, **kw)
        again = run_sweep(room, sw, **kw)
    assert again.cached == len(again.records) and fresh.computed == len(fresh.records)
    assert all(isinstance(r.result, FakeResult) for r in again.records)
    assert [asdict(s) for s in again.summaries()] == [asdict(s) for s in fresh.summaries()]
    s = fresh.summaries()[0]
    second = [r.result.rmse_occ for r in fresh.records if r.config.group() == s.config][1]
    assert s.rmse_occ == second  # run 0 has none


def test_a_run_result_without_a_number_reads_back_from_the_store_as_nan(room, tmp_path):
    """The default typed result, `RunResult`: a non-finite number is null in the store's JSON and
    NaN again when read back, so a repeated sweep summarises what the first one did."""
    from occplan.engine.run import RunResult

    def run(*args, **kw):
        f = fake_run(*args, **kw)
        vis = {c: {"seen": v["seen"]} for c, v in f.visibility.items()}
        occ = math.inf if args[5] == run_seed(7, 1) else f.rmse_occ
        return RunResult(f.rmse_tr, occ, f.rmse_max, f.recoveries, vis, 0.01, 1.0)

    sw = small_sweep(room, runs=2, camera_sets=(("c1", "c3"),), crowd_sizes=(10,))
    with ResultStore(tmp_path / "s.sqlite") as store:
        fresh = run_sweep(room, sw, store=store, workers=1, run_fn=run)
        again = run_sweep(room, sw, store=store, workers=1, run_fn=run)
    assert again.cached == 6 and all(type(r.result) is RunResult for r in again.records)
    stored = [r.result.rmse_occ for r in again.records]
    assert [math.isnan(x) for x in stored] == [False] * 3 + [True] * 3
    first, second = fresh.summaries(), again.summaries()
    assert [s.rmse_occ for s in second] == [s.rmse_occ for s in first]
    assert all(math.isfinite(s.rmse_occ) for s in second)


@pytest.mark.parametrize(
    "change, parameter",
    [
        ({"runs": 0}, "runs"),
        ({"steps": 2.5}, "steps"),
        ({"particles": 0}, "particles"),
        ({"crowd_sizes": (10, -1)}, "crowd_sizes"),
        ({"camera_sets": (("c1", "c42"),)}, "camera_sets"),
    ],
)
def test_sweep_rejects_bad_settings_naming_the_parameter(room, change, parameter):
    with pytest.raises(ParameterError) as exc:
        small_sweep(room, **change)
    assert exc.value.parameter == parameter
    assert "--" not in str(exc.value)  # the API speaks of parameters, the CLI of its options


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
def test_sweep_command_rejects_bad_options_in_one_line(args, message, rooms_dir, tmp_path, capsys):
    from occplan.cli import main

    store = tmp_path / "r.sqlite"
    with pytest.raises(SystemExit) as exc:
        main(["sweep", str(rooms_dir / "paper-sim-open.toml"), "--store", str(store), *args])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_sweep_command_end_to_end(rooms_dir, tmp_path, capsys):
    import json

    from occplan.cli import main

    store, out = tmp_path / "r.sqlite", tmp_path / "out"
    args = [
        "sweep",
        str(rooms_dir / "paper-sim-open.toml"),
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
    assert {c["prior"] for c in doc["configurations"]} == {"none", "perfect"}
    assert all(r["result"]["rmse_tr"] > 0 for r in doc["runs"])
    main(args)
    assert "0 runs computed, 16 from" in " ".join(capsys.readouterr().out.split())


def test_model_version_follows_the_code_not_its_comments(tmp_path):
    from occplan.engine.config import code_fingerprint

    src = tmp_path / "world.py"
    src.write_text('"""Doc."""\n\ndef step(x):\n    """Move."""\n    return x + 1  # one\n')
    base = code_fingerprint([src])
    src.write_text('"""Other doc."""\n\n\ndef step(x):\n    # a comment\n    return x + 1\n')
    assert code_fingerprint([src]) == base
    src.write_text('"""Doc."""\n\ndef step(x):\n    return x + 2\n')
    assert code_fingerprint([src]) != base
    assert MODEL_VERSION.endswith(code_fingerprint())


def test_the_fingerprint_covers_every_simulation_source_and_sees_any_edit(tmp_path):
    """Found by walking the imports of the module that executes a run: every file it reaches is in
    the fingerprint, the CLI, the output layer and the sweep's orchestration are not, and an edit to
    any covered file changes it."""
    import shutil

    from occplan.engine.config import (
        PACKAGE_ROOT,
        SIMULATION_ENTRY,
        code_fingerprint,
        simulation_sources,
    )

    assert (PACKAGE_ROOT / "__init__.py").is_file() and PACKAGE_ROOT.name == "occplan"
    assert (
        (PACKAGE_ROOT / SIMULATION_ENTRY.split(".", 1)[1].replace(".", "/"))
        .with_suffix(".py")
        .is_file()
    )
    pkg = tmp_path / "occplan"
    shutil.copytree(PACKAGE_ROOT, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    sources = simulation_sources(root=pkg)
    names = {p.relative_to(pkg).as_posix() for p in sources}
    for must in (
        "seeding.py",
        "errors.py",
        "prior_spec.py",
        "engine/execute.py",
        "engine/config.py",
        "engine/run.py",
        "tracking/filter.py",
        "model/world.py",
    ):
        assert must in names, must
    assert not any(n.startswith(("cli/", "output/", "planning/")) for n in names)
    assert "engine/sweep.py" not in names and "engine/store.py" in names  # key's JSON form
    base = code_fingerprint(root=pkg)
    assert base == code_fingerprint(sources, root=pkg)
    # every covered file's edit changes its part of the hash (the whole hashes the parts in turn)
    for path in sources:
        text, part = path.read_text(), code_fingerprint([path], root=pkg)
        path.write_text(text + "\n_EDITED = 1\n")
        assert code_fingerprint([path], root=pkg) != part, f"an edit to {path.name} went unseen"
        path.write_text(text)
    # end to end (the import walk included) for the entry, a leaf and a file in between
    for path in (sources[0], sources[len(sources) // 2], pkg / "seeding.py"):
        text = path.read_text()
        path.write_text(text + "\n_EDITED = 1\n")
        assert code_fingerprint(root=pkg) != base, f"an edit to {path.name} went unseen"
        path.write_text(text)
    assert code_fingerprint(root=pkg) == base
    # a new module the run code imports is covered at once, without any list to update
    (pkg / "model" / "novel.py").write_text("def shift(x):\n    return x + 1\n")
    run = pkg / "engine" / "run.py"
    run.write_text(run.read_text() + "\nfrom occplan.model.novel import shift  # noqa\n")
    assert pkg / "model" / "novel.py" in simulation_sources(root=pkg)


# ---------------------------------------------------------------------------------------------
# track_runs: the runs of one configuration in detail (what `occplan track` prints)
# ---------------------------------------------------------------------------------------------


class _Recorder:
    def __init__(self) -> None:
        self.events: list[tuple] = []

    def run_started(self, run: int, steps: int) -> None:
        self.events.append(("start", run, steps))

    def advanced(self, steps: int) -> None:
        self.events.append(("steps", steps))

    def run_finished(self, run: int) -> None:
        self.events.append(("end", run))


def test_track_runs_are_the_runs_of_a_sweep_with_their_interval(room):
    """Run r of `track_runs` is run r of a sweep of the same configuration (same seeds, same
    numbers), and its summary is the sweep's: mean and Student-t interval over runs."""
    from occplan.engine.stats import t_interval
    from occplan.engine.track import track_runs
    from occplan.tracking.filter import TrackerSettings

    settings = TrackerSettings(n_particles=50)
    progress = _Recorder()
    summary = track_runs(
        room, "n4", 6, "sigma-v=8", 15, runs=2, seed=3, settings=settings, progress=progress
    )
    cams = (room.camera_sets["n4"],)
    sweep = Sweep(room, cams, ("sigma-v=8",), (6,), runs=2, steps=15, particles=50, base_seed=3)
    (ref,) = run_sweep(room, sweep, workers=1).summaries()
    assert summary.rmse_tr_runs == list(ref.rmse_tr_runs)
    assert summary.rmse_tr == t_interval(ref.rmse_tr_runs)
    assert summary.rmse_occ == float(np.mean([r.rmse_occ for r in summary.results]))
    assert summary.seeds == (run_seed(3, 0), run_seed(3, 1))
    assert summary.prior == PriorSpec.sensors(8) and summary.cameras == room.camera_sets["n4"]
    assert summary.first.result is summary.results[0]
    assert len(summary.first.track.estimates) == 15
    for r in (0, 1):
        i, j = progress.events.index(("start", r, 15)), progress.events.index(("end", r))
        assert sum(e[1] for e in progress.events[i + 1 : j]) == 15


@pytest.mark.parametrize(
    "change, parameter",
    [({"n_occluders": -1}, "n_occluders"), ({"steps": 0}, "steps"), ({"runs": 0}, "runs")],
)
def test_track_runs_rejects_bad_settings_naming_the_parameter(room, change, parameter):
    from occplan.engine.track import track_runs

    args = {"cameras": "n4", "n_occluders": 4, "prior": "none", "steps": 5, "runs": 1}
    with pytest.raises(ParameterError) as exc:
        track_runs(room, **{**args, **change})
    assert exc.value.parameter == parameter


def test_the_fingerprint_cache_is_exact_and_optional(tmp_path):
    """Each source's tree digest is cached by its bytes (FACTS_CACHE beside the bytecode): the
    fingerprint from the cache equals the one parsed from scratch, an edit is seen with the cache
    warm, and a damaged cache file is ignored, never trusted."""
    import shutil

    from occplan.engine.config import FACTS_CACHE, PACKAGE_ROOT, code_fingerprint

    pkg = tmp_path / "occplan"
    shutil.copytree(PACKAGE_ROOT, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    cold = code_fingerprint(root=pkg)
    assert (pkg / FACTS_CACHE).is_file()
    assert code_fingerprint(root=pkg) == cold
    world = pkg / "model" / "world.py"
    text = world.read_text()
    world.write_text(text.replace("return", "return  ", 1))  # layout only: the same tree
    assert code_fingerprint(root=pkg) == cold
    world.write_text(text + "\n_EDITED = 1\n")
    assert code_fingerprint(root=pkg) != cold
    world.write_text(text)
    for junk in ("{not json", "[1, 2]", '{"x": [1]}'):
        (pkg / FACTS_CACHE).write_text(junk)
        assert code_fingerprint(root=pkg) == cold
    shutil.rmtree(pkg / "__pycache__")
    (pkg / "__pycache__").write_text("a file where the cache folder would be")
    assert code_fingerprint(root=pkg) == cold
