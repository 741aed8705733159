"""The tracker settings of issue 16 on the command line: `--occlusion-region`, `--robust-priors`,
`--erf` on `occplan track` and `occplan sweep` reach the tracker, key the store, and a bad value is
one line naming its option (exit 2)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from occplan.cli import main
from occplan.engine.store import ResultStore

ROOM = Path(__file__).resolve().parents[1] / "rooms" / "paper-sim-open.toml"
SHORT = ["-c", "n4", "-m", "20", "-p", "sigma-v=8", "-t", "60", "-l", "200", "--seed", "3"]


def _cli(args: list, capsys) -> tuple[int, str, str]:
    try:
        main([str(a) for a in args])
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _track(extra: list[str], capsys) -> dict:
    code, out, err = _cli(["track", ROOM, *SHORT, *extra, "--json"], capsys)
    assert code == 0, err
    return json.loads(out)


@pytest.mark.parametrize(
    ("option", "field", "value"),
    [
        (["--robust-priors"], "robust_priors", True),
        (["--occlusion-region", "capsule"], "occlusion_region", "capsule"),
    ],
)
def test_track_option_changes_the_run(option, field, value, capsys) -> None:
    default = _track([], capsys)
    changed = _track(option, capsys)
    assert changed[field] == value and default[field] != value
    assert changed["derived_seeds"] == default["derived_seeds"]  # the same worlds
    assert changed["rmse_tr_runs"] != default["rmse_tr_runs"], "the option did not reach the filter"


def test_track_defaults_spelled_out_are_the_defaults(capsys) -> None:
    default = _track([], capsys)
    spelled = _track(
        ["--no-robust-priors", "--occlusion-region", "rectangle", "--erf", "fast"], capsys
    )
    assert spelled["rmse_tr_runs"] == default["rmse_tr_runs"]


@pytest.mark.parametrize(
    ("args", "flag"),
    [
        (["--erf", "slow"], "--erf"),
        (["--occlusion-region", "disc"], "--occlusion-region"),
    ],
)
@pytest.mark.parametrize("command", ["track", "sweep"])
def test_a_bad_value_is_one_line_naming_the_option(command, args, flag, capsys, tmp_path) -> None:
    store = ["--store", tmp_path / "s.sqlite"] if command == "sweep" else []
    code, _, err = _cli([command, ROOM, *args, *store], capsys)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2
    assert len(lines) == 1 and lines[0].startswith(f"error: {flag}: must be"), err
    assert not (tmp_path / "s.sqlite").exists(), "no work before the options are checked"


def test_sweep_keys_the_store_by_the_options(tmp_path, capsys) -> None:
    path = tmp_path / "s.sqlite"
    base = ["sweep", ROOM, *SHORT[:6], "-r", "1", "-t", "20", "-l", "50", "-w", "1"]
    base += ["--store", path, "--json"]

    def runs() -> int:
        with ResultStore(path) as st:
            return len(st)

    def sweep(*extra: str) -> list[dict]:
        code, out, err = _cli([*base, *extra], capsys)
        assert code == 0, err
        return json.loads(out)

    plain = sweep()
    assert runs() == 1
    robust = sweep("--robust-priors")
    assert runs() == 2, "a sweep with --robust-priors reused the plain run"
    assert robust[0]["rmse_tr"] != plain[0]["rmse_tr"]
    sweep("--occlusion-region", "capsule", "--erf", "tail")
    assert runs() == 3
    again = sweep("--no-robust-priors", "--occlusion-region", "rectangle", "--erf", "fast")
    assert runs() == 3, "the defaults spelled out are the default run, reused from the store"
    assert again[0]["rmse_tr"] == plain[0]["rmse_tr"]
    sweep("--robust-priors")
    assert runs() == 3


def test_perfect_softness_reaches_perfect_priors_only(capsys) -> None:
    """--perfect-softness (perfect priors with soft edges, docs/reproduction.md) changes a run
    with perfect priors on the same worlds, and leaves other prior modes' runs as they were."""
    perfect = [*SHORT[:4], "-p", "perfect", *SHORT[6:]]
    hard = _track_args(perfect, capsys)
    soft = _track_args([*perfect, "--perfect-softness", "0.1"], capsys)
    assert soft["perfect_softness"] == 0.1 and hard["perfect_softness"] == 0.0
    assert soft["derived_seeds"] == hard["derived_seeds"]
    assert soft["rmse_tr_runs"] != hard["rmse_tr_runs"], "the option did not reach the filter"
    gaussian = _track([], capsys)
    assert _track(["--perfect-softness", "0.1"], capsys)["rmse_tr_runs"] == gaussian["rmse_tr_runs"]


def _track_args(args: list[str], capsys) -> dict:
    code, out, err = _cli(["track", ROOM, *args, "--json"], capsys)
    assert code == 0, err
    return json.loads(out)


@pytest.mark.parametrize("command", ["track", "sweep"])
def test_a_negative_softness_is_one_line_naming_the_option(command, capsys, tmp_path) -> None:
    store = ["--store", tmp_path / "s.sqlite"] if command == "sweep" else []
    code, _, err = _cli([command, ROOM, "--perfect-softness", "-0.5", *store], capsys)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1, err
    assert lines[0].startswith("error: --perfect-softness: must not be negative"), err
    assert not (tmp_path / "s.sqlite").exists(), "no work before the options are checked"
