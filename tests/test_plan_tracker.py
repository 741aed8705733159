"""`occplan plan` with issue 16's tracker settings (--occlusion-region, --robust-priors, --erf,
--perfect-softness): every run the plan simulates uses them, they are part of each run's store key
(a plan with them never reuses runs made without them, and a repeat reuses its own), and the JSON
and the report say which tracker the plan simulated."""

from __future__ import annotations

import math

import pytest
from typer.testing import CliRunner

from occplan.cli import main
from occplan.cli.app import app
from occplan.engine.run import RunResult
from occplan.engine.store import open_store
from occplan.model.room import load_room
from occplan.output.report_sections import tracker_sentence
from occplan.output.serialise import plan_to_dict
from occplan.planning import evaluate
from occplan.planning.evaluate import EngineEvaluator
from occplan.planning.plan import plan
from tests.planner_fakes import FAST, ROOM

SEEN: list[tuple[bool, float, str]] = []


def fake_run(room, mounts, n_occluders, prior, steps, seed, settings, **_world):
    """A run's RMSE_tr as a function of the camera count, the crowd and the seed (no tracker)."""
    SEEN.append((settings.robust_priors, settings.perfect_softness, settings.occlusion_region))
    n = len(mounts)
    rmse = (1.5 + 16.0 / n**2) * (1.0 + n_occluders / 80.0) * (1.0 + 0.02 * (seed % 5))
    return RunResult(
        rmse_tr=rmse,
        rmse_occ=math.nan,
        rmse_max=21.0,
        recoveries=0,
        visibility={},
        seconds=0.0,
        ms_per_step=0.0,
    )


def _plan(store, **options):
    SEEN.clear()
    ev = EngineEvaluator(store=store, workers=1, run_fn=fake_run, tracker_options=options)
    return plan(load_room(ROOM), 3.0, 40, fidelity="quick", evaluator=ev, **FAST)


def test_every_run_of_a_plan_uses_its_tracker_options_and_they_key_the_store(tmp_path):
    with open_store(tmp_path / "s.sqlite") as st:
        robust = _plan(st, robust_priors=True, perfect_softness=0.1)
        seen_robust = list(SEEN)
        assert robust.runs_computed > 0
        assert seen_robust and set(seen_robust) == {(True, 0.1, "rectangle")}
        assert robust.tracker == {
            "occlusion_region": "rectangle",
            "robust_priors": True,
            "erf": "fast",
            "perfect_softness": 0.1,
        }
        assert plan_to_dict(robust)["tracker"]["robust_priors"] is True

        paper = _plan(st)  # the paper's model: none of the robust runs may be reused
        assert set(SEEN) == {(False, 0.0, "rectangle")}
        # the same race (the fake ignores the settings): every run simulated again, and read back
        # only within the plan itself, as the robust plan did
        assert (paper.runs_computed, paper.runs_cached) == (
            robust.runs_computed,
            robust.runs_cached,
        )
        assert plan_to_dict(paper)["tracker"] == {
            "occlusion_region": "rectangle",
            "robust_priors": False,
            "erf": "fast",
            "perfect_softness": 0.0,
        }

        again = _plan(st, perfect_softness=0.1, robust_priors=True)  # any order: one key
        assert again.runs_computed == 0
        assert again.runs_cached == robust.runs_computed + robust.runs_cached
        assert SEEN == []


def test_the_report_says_which_tracker_the_plan_simulated():
    paper = {"occlusion_region": "rectangle", "robust_priors": False, "erf": "fast"}
    assert "the paper's model (eqs. 3-6" in tracker_sentence({**paper, "perfect_softness": 0.0})
    s = tracker_sentence(
        {
            "occlusion_region": "capsule",
            "robust_priors": True,
            "erf": "tail",
            "perfect_softness": 0.1,
        }
    )
    for part in ("capsule", "robust priors", "the tail erf", "soft edges (0.1)"):
        assert part in s


class _Stop(Exception):
    pass


def test_the_plan_command_hands_its_tracker_options_to_the_evaluator(monkeypatch, tmp_path):
    got = {}

    def record(**kwargs):
        got.update(kwargs)
        raise _Stop

    monkeypatch.setattr(evaluate, "EngineEvaluator", record)
    args = ["plan", "paper-sim", "--target-rmse", "3", "--store", str(tmp_path / "s.sqlite")]
    res = CliRunner().invoke(app, [*args, "--robust-priors", "--occlusion-region", "capsule"])
    assert isinstance(res.exception, _Stop)
    assert got["tracker_options"] == {"robust_priors": True, "occlusion_region": "capsule"}
    res = CliRunner().invoke(app, args)
    assert got["tracker_options"] == {}  # the defaults: a plain plan keeps its store keys


@pytest.mark.parametrize(
    "option, line",
    [
        (["--erf", "bogus"], "--erf: must be 'fast', 'exact' or 'tail', got 'bogus'"),
        (["--occlusion-region", "disc"], "--occlusion-region: must be 'rectangle' or 'capsule'"),
        (["--perfect-softness", "-1"], "--perfect-softness: must not be negative"),
    ],
)
def test_a_bad_tracker_option_of_plan_is_one_line_before_any_work(tmp_path, capsys, option, line):
    store = tmp_path / "s.sqlite"
    with pytest.raises(SystemExit) as exc:
        main(["plan", "paper-sim", "--target-rmse", "3", "--store", str(store), *option])
    assert exc.value.code == 2
    cap = capsys.readouterr()
    err = cap.err.strip()
    assert line in err and len(err.splitlines()) == 1 and cap.out == ""
    assert not store.exists()


def test_the_plan_command_says_which_tracker_it_simulated(monkeypatch, tmp_path, capsys):
    real = evaluate.EngineEvaluator

    def in_process(**kwargs):  # the command's evaluator, on the fake runs, in this process
        return real(**{**kwargs, "executor": None, "workers": 1, "run_fn": fake_run})

    monkeypatch.setattr(evaluate, "EngineEvaluator", in_process)
    args = ["plan", "paper-sim", "--target-rmse", "3", "--occluders", "40", "--max-cameras", "5"]
    args += ["--fidelity", "quick", "--workers", "1", "--store", str(tmp_path / "s.sqlite")]
    for extra, line in (
        (["--robust-priors"], "Tracker: the paper's model with robust priors"),
        ([], None),
    ):
        SEEN.clear()
        with pytest.raises(SystemExit) as exc:
            main([*args, *extra])
        assert exc.value.code in (0, 3)
        out = " ".join(capsys.readouterr().out.split())
        assert SEEN and set(SEEN) == {(bool(extra), 0.0, "rectangle")}
        if line is None:
            assert "Tracker:" not in out  # the paper's model: the summary says nothing more
        else:
            assert line in out


def test_the_reports_resimulate_command_carries_the_plans_tracker(tmp_path):
    from occplan.cli.words import CLI_WORDING

    with open_store(tmp_path / "s.sqlite") as st:
        p = _plan(st, robust_priors=True, perfect_softness=0.1, occlusion_region="capsule")
    c = p.chosen
    cmd = CLI_WORDING.rerun(p, c)
    assert cmd.endswith("--occlusion-region capsule --perfect-softness 0.1 --robust-priors"), (
        cmd
    )  # the options in name order, each as `occplan track` takes it
    with open_store(tmp_path / "t.sqlite") as st:
        plain = _plan(st)
    assert CLI_WORDING.rerun(plain, plain.chosen).endswith(f"--occluders {plain.design_occluders}")
