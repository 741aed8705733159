"""The planner's report files and the `occplan plan` command (simulations replaced by a fake)."""

from __future__ import annotations

import csv
import json
import math
import re

import pytest
from planner_fakes import FAST, EngineStandIn, FakeEvaluator

from occplan.cli import main
from occplan.model.room import load_room, room_from_dict
from occplan.output import report
from occplan.output.format import format_cost, format_interval
from occplan.output.serialise import plan_to_dict
from occplan.planning import evaluate
from occplan.planning.plan import plan

HOSTILE = "<script>alert('x')</script> & Co"
FILES = ("report.html", "report.md", "report.json", "report.pdf", "placement.csv")
FIGS = (
    "plan",
    "rmse_vs_cameras",
    "pareto",
    "required_rmse_occ",
    "error_map",
    "crowd_sensitivity",
    "pixel_density",
)


def hostile_room():
    d = load_room("rooms/paper-sim.toml").to_dict()
    d["name"] = HOSTILE
    d["costs"]["currency"] = "<b>€</b>"
    d["mounts"][0]["id"] = "<img src=x onerror=alert(1)>"
    ids = {"c1": d["mounts"][0]["id"]}
    d["camera_sets"] = [
        {"id": s["id"], "mounts": [ids.get(m, m) for m in s["mounts"]]} for s in d["camera_sets"]
    ]
    return room_from_dict(d, source="hostile.toml")


@pytest.fixture(scope="module")
def feasible(tmp_path_factory):
    room = hostile_room()
    p = plan(room, 4.5, "20:60", evaluator=FakeEvaluator(), **FAST)
    out = tmp_path_factory.mktemp("report")
    files = report.write_report(p, out)
    return p, out, files


def test_every_report_file_and_figure_is_written(feasible):
    p, out, files = feasible
    for name in FILES:
        assert (out / name).stat().st_size > 0
    for fig in FIGS:
        png, svg = out / "figures" / f"{fig}.png", out / "figures" / f"{fig}.svg"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert b"<svg" in svg.read_bytes()[:2000]
        assert files[f"figures/{fig}.png"] == png


def test_html_is_self_contained_and_escapes_user_strings(feasible):
    p, out, files = feasible
    page = (out / "report.html").read_text(encoding="utf-8")
    assert "<script" not in page.lower()
    assert "<img src=x" not in page and "<b>€</b>" not in page
    assert "&lt;script&gt;" in page and "&lt;b&gt;€&lt;/b&gt;" in page
    # every figure is embedded; nothing is loaded from elsewhere
    srcs = re.findall(r'src="([^"]*)"', page)
    written = [k for k in files if k.startswith("figures/") and k.endswith(".png")]
    assert len(srcs) == len(written) >= len(FIGS) and all(
        s.startswith("data:image/png;base64,") for s in srcs
    )
    assert "href=" not in page
    assert "@media print" in page


def test_markdown_and_json_tell_the_same_recommendation(feasible):
    p, out, _ = feasible
    rec = p.recommendation
    md = (out / "report.md").read_text(encoding="utf-8")
    assert f"Install {rec.n_cameras} cameras" in md
    # written through the Python API, the report names settings as the API takes them
    assert f"prior={str(rec.prior.spec)!r}" in md and "run_once(load_room(" in md
    assert "--prior" not in md and "occplan track" not in md
    for fig in FIGS:
        assert f"figures/{fig}.png" in md
    doc = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert doc["recommendation"]["mounts"] == list(rec.mounts)
    assert doc["recommendation"]["prior_mode"] == str(rec.prior.spec)
    assert doc["occluders"] == [20, 40, 60]
    assert doc["room"] == HOSTILE
    plan_doc = json.loads(json.dumps(plan_to_dict(p)).replace("NaN", "null"))
    assert {k: doc[k] for k in plan_doc} == plan_doc  # the plan's JSON, and the leading data
    assert {"bom", "schedule", "guarantees", "camera_loss"} <= set(doc)


def test_placement_csv_lists_the_chosen_mounts(feasible):
    p, out, _ = feasible
    rows = read_placement(out / "placement.csv")
    assert [r["mount"] for r in rows] == list(p.recommendation.mounts)
    for r in rows:
        m = p.room.mount(r["mount"])
        assert (float(r["x"]), float(r["y"])) == m.position
        heading = math.degrees(m.heading) % 360
        assert float(r["heading_deg"]) == pytest.approx(heading, abs=1e-5)
        assert float(r["fov_deg"]) == m.model.fov_deg


def read_placement(path):
    """placement.csv as a program reads it: a first row of units and conventions ('#'), then the
    column names and one row per camera."""
    with path.open(encoding="utf-8") as fh:
        first = fh.readline()
        assert first.startswith("# occplan placement: units ")
        return list(csv.DictReader(fh))


def run_cli(args: list[str]) -> int:
    """Run `occplan ARGS` in this process; the exit code."""
    try:
        main(args)
    except SystemExit as exc:
        return 0 if exc.code is None else int(exc.code)
    return 0


@pytest.fixture
def fake_engine(monkeypatch):
    """Make the CLI's engine evaluator the fake one."""
    monkeypatch.setattr(evaluate, "EngineEvaluator", EngineStandIn)


def test_cli_json_and_exit_code_zero(fake_engine, capsys, tmp_path):
    code = run_cli(
        [
            "plan",
            "paper-sim",  # a bundled room by name
            "--target-rmse",
            "4.5",
            "--occluders",
            "40",
            "--max-cameras",
            "5",
            "--store",
            str(tmp_path / "s.sqlite"),
            "--json",
        ]
    )
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["room_file"].endswith("paper-sim.toml")
    rec = doc["recommendation"]
    assert rec["cameras"] == len(rec["mounts"]) and rec["occluders"] == 40
    assert doc["fidelity"] == "standard" and doc["target_rmse"] == 4.5
    assert doc["pareto"] and doc["configurations"]


def test_cli_infeasible_exits_3_and_still_writes_the_report(fake_engine, capsys, tmp_path):
    out = tmp_path / "rep"
    code = run_cli(
        [
            "plan",
            "rooms/paper-sim.toml",
            "--target-rmse",
            "0.5",
            "--max-cameras",
            "4",
            "--fidelity",
            "quick",
            "--store",
            str(tmp_path / "s.sqlite"),
            "--report",
            str(out),
        ]
    )
    assert code == 3
    text = capsys.readouterr().out
    assert "No configuration is shown to meet the target" in text and "Best achievable" in text
    for name in FILES:
        assert (out / name).exists()
    md = (out / "report.md").read_text(encoding="utf-8")
    assert "No configuration is shown to meet the target" in md and "What would be needed" in md
    assert "more than 4 cameras (--max-cameras; the room has 8 mounts)" in md  # the advice, worded
    assert "would need: more than 4 cameras" in text
    doc = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert doc["feasible"] is False and doc["best_achievable"]["mounts"]


def test_cli_bad_input_is_one_line_exit_2(capsys):
    code = run_cli(["plan", "rooms/paper-sim.toml", "--target-rmse", "3", "--occluders", "9:2"])
    assert code == 2
    err = capsys.readouterr().err
    assert "--occluders" in err and "Traceback" not in err
    code = run_cli(["plan", "rooms/paper-sim.toml", "--target-rmse", "3", "--fidelity", "best"])
    assert code == 2


def test_costs_read_as_an_engineer_writes_them(capsys) -> None:
    """Real prices (4,350 EUR a camera) print as 17,400, not 1.74e+04, in the terminal, the
    Markdown and the HTML; small costs keep their decimals."""
    assert format_cost(65250) == "65,250"
    assert format_cost(1234.5) == "1,234.5"
    assert format_cost(4.2) == "4.2" and format_cost(0.05) == "0.05"
    assert format_cost(350, signed=True) == "+350"
    assert format_cost(-4350, signed=True) == "-4,350"

    d = load_room("rooms/paper-sim.toml").to_dict()
    d["camera_model"]["cost"] = 4350.0
    d["costs"]["currency"] = "EUR"
    room = room_from_dict(d, source="priced.toml")
    p = plan(room, 4.5, 40, evaluator=FakeEvaluator(), **FAST)
    assert p.recommendation is not None
    md = report.render_markdown(report.blocks(p))
    page = report.render_html(report.blocks(p), {}, "t")
    from occplan.cli.plan_commands import _summary

    _summary(p)
    terminal = capsys.readouterr().out
    for text in (md, page, terminal):
        assert not re.search(r"\d\.?\d*e\+0\d", text), re.search(r".{40}\de\+0\d.{20}", text)
        assert f"{format_cost(p.recommendation.cost)} EUR" in text
    assert "," in format_cost(p.recommendation.cost)  # thousands, grouped


def test_the_cli_report_names_its_options_and_the_track_command(feasible, tmp_path):
    """`occplan plan --report` words the same plan with the command line's options."""
    from occplan.cli.words import CLI_WORDING

    p, _, _ = feasible
    report.write_report(p, tmp_path, CLI_WORDING)
    md = (tmp_path / "report.md").read_text(encoding="utf-8")
    rec = p.recommendation
    assert f"--prior {rec.prior.spec}" in md
    assert f"occplan track hostile.toml --cameras {','.join(rec.mounts)}" in md
    assert "run_once(" not in md


#: An interval as every face writes it: two numbers and an en dash (never `..`, ` - ` or ±).
DASHED = "\u2013"
OLD_INTERVALS = re.compile(r"\d \.\. -?\d|\d - -?\d|±|\(-?\d[\d.]*-\d")


def _dashed(lo: float, hi: float) -> str:
    from occplan.output.format import format_number

    return f"{format_number(lo)}{DASHED}{format_number(hi)}"


def test_every_face_writes_an_interval_one_way_with_an_en_dash(feasible, capsys):
    """report.md, report.html and the plan's terminal summary print the recommendation's 95% CI
    as `lo–hi`; the track command's terminal line too; none prints `..`, ` - ` or ±."""
    from occplan.cli.plan_commands import _summary

    p, out, _ = feasible
    _, s, _ = p.recommendation.worst(p.confidence)
    lo, hi = s.ci95()
    assert 0 <= lo < s.mean < hi
    md = (out / "report.md").read_text(encoding="utf-8")
    page = (out / "report.html").read_text(encoding="utf-8")
    _summary(p)
    terminal = capsys.readouterr().out
    for text in (md, page, terminal):
        assert f"95% CI {_dashed(lo, hi)}" in text
        assert not OLD_INTERVALS.search(text), OLD_INTERVALS.search(text)
    # every refined configuration's interval in the report's table of all configurations
    for c in p.configurations:
        if c.refined:
            assert f"| {_dashed(*c.worst(p.confidence)[1].ci95())} |" in md

    code = run_cli(
        [
            "track", "rooms/paper-sim-open.toml", "--cameras", "n4", "--occluders", "10",
            "--prior", "perfect", "--particles", "100", "--steps", "40", "--runs", "2",
        ]
    )  # fmt: skip
    assert code == 0
    line = capsys.readouterr().out
    found = re.search(rf"95% CI (\d+\.\d{{3}}){DASHED}(\d+\.\d{{3}}) over 2 runs", line)
    assert found, line
    assert 0 <= float(found[1]) < float(found[2]) and not OLD_INTERVALS.search(line)


def test_placement_says_each_mounts_height_and_tilt_only_with_heights(feasible, tmp_path):
    """Issue 13: placement.csv and the placement section give height and tilt in a room with
    mounting heights; a 2-D room's placement.csv keeps its columns."""
    _, out2d, _ = feasible
    rows2d = read_placement(out2d / "placement.csv")
    assert list(rows2d[0])[:5] == ["mount", "x", "y", "heading_deg", "fov_deg"]
    assert {r["height"] for r in rows2d} == {""}  # no heights in a 2-D room
    room = load_room("rooms/retail-store.toml")
    p = plan(room, 4.5, "20:60", evaluator=FakeEvaluator(rmse_max=2.0), **FAST)
    report.write_report(p, tmp_path)
    rows = read_placement(tmp_path / "placement.csv")
    assert rows and [r["mount"] for r in rows] == list(p.chosen.mounts)
    for r in rows:
        m = p.room.mount(r["mount"]).model
        assert (float(r["height"]), float(r["tilt_deg"])) == (m.height, m.tilt_deg)
    md = (tmp_path / "report.md").read_text(encoding="utf-8")
    section = md.split("Placement by convex optimisation")[1]
    assert "height (m)" in section and "tilt" in section
    for mid in p.chosen.mounts:
        assert f"| {mid} | 3 | 15 |" in section


def _long_id_room():
    """The paper room with mount ids as an installer names them (`north-wall-c1`)."""
    d = load_room("rooms/paper-sim.toml").to_dict()
    new = {m["id"]: f"north-wall-{m['id']}" for m in d["mounts"]}
    for m in d["mounts"]:
        m["id"] = new[m["id"]]
    d["camera_sets"] = [
        {"id": s["id"], "mounts": [new[m] for m in s["mounts"]]} for s in d["camera_sets"]
    ]
    return room_from_dict(d, source="long-ids.toml")


@pytest.fixture(scope="module")
def long_ids():
    return plan(_long_id_room(), 4.5, "20:60", evaluator=FakeEvaluator(), **FAST)


@pytest.mark.parametrize("width", [120, 80])
def test_terminal_table_never_splits_an_id_or_a_word(long_ids, width, capsys, monkeypatch):
    """At 120 and 80 columns every mount id, prior mode and status word of the refined table is
    printed whole (a cell wraps only after a comma or between words), and no interval is cut."""
    from occplan.cli.app import console
    from occplan.cli.plan_commands import _summary

    monkeypatch.setattr(console, "width", width)
    _summary(long_ids)
    out = capsys.readouterr().out
    tokens = re.findall(r"[\w=.-]+", out.replace(",", " "))
    shown = [c for c in long_ids.configurations if c.refined]
    whole = {m for c in shown for m in c.mounts} | {str(c.prior.spec) for c in shown}
    whole |= {w for c in shown for w in c.status.value.split()}
    for token in set(tokens):
        broken = [w for w in whole if w != token and (w.startswith(token) or w.endswith(token))]
        assert not [w for w in broken if len(token) > 2 and token not in whole], (token, broken)
    for w in whole:
        assert w in tokens, (w, out)
    for c in shown:
        assert format_interval(*c.worst(long_ids.confidence)[1].ci95()) in out
    assert "…" not in out and max(len(line) for line in out.splitlines()) <= width


def test_status_words_are_explained_once_where_they_are_shown(feasible, capsys):
    """The terminal's table and the report's table of all configurations each carry one legend
    line that says what every status word they show means."""
    from occplan.cli.plan_commands import _summary
    from occplan.output.words import STATUS_MEANING

    p, out, _ = feasible
    _summary(p)
    terminal = re.sub(r"\s+", " ", capsys.readouterr().out)
    md = re.sub(r"\s+", " ", (out / "report.md").read_text(encoding="utf-8"))
    refined = {c.status for c in p.configurations if c.refined}
    every = {c.status for c in p.configurations}
    for text, statuses in ((terminal, refined), (md, every)):
        for s in statuses:
            assert text.count(f"{s.value}: {STATUS_MEANING[s]}") == 1, s


def test_counts_and_unitless_costs_read_as_a_person_writes_them(capsys) -> None:
    """`1 configuration`, not `1 configurations`; a room with no currency prints `6 (no currency
    given)`, not `6 unit`; report.md writes `≤`, never the entity `&lt;=`."""
    from occplan.cli.plan_commands import _summary
    from occplan.output.format import plural

    assert plural(1, "configuration") == "1 configuration" and plural(2, "run") == "2 runs"
    room = load_room("rooms/paper-sim.toml")
    assert room.costs.currency == "unit"
    p = plan(room, 4.5, 40, evaluator=FakeEvaluator(), **FAST)
    md = report.render_markdown(report.blocks(p))
    _summary(p)
    terminal = capsys.readouterr().out
    for text in (md, terminal):
        assert f"{format_cost(p.recommendation.cost)} (no currency given)" in text
        assert not re.search(r"cost[ (+-]*[\d,.]+\)? unit\b", text) and "cost (unit)" not in text
    assert "&lt;" not in md and "≤" in md
    assert not re.search(r"\b1 (configurations|cameras|runs)\b", md + terminal)
