"""Security: room files, CAD files, traces and stores may come from someone else.

Nothing read from them is evaluated or unpickled (the package has no eval/exec/pickle, every
np.load has allow_pickle=False, and hostile pickles planted in a trace, a store or an "import" file
never run); every user string reaching the HTML report is escaped (the page parses to no script,
no event handler, no outside resource, and the names read back as text); the report is written only
where the user asked; a `tls://` Dask scheduler is used with TLS and verified certificates.
"""

from __future__ import annotations

import ast
import html.parser
import json
import os
import pickle
import sqlite3
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from engine_fakes import store_config

import occplan
from occplan.cli import main
from occplan.errors import InputError, OccplanError
from occplan.model.room import load_room, room_from_dict

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = Path(occplan.__file__).resolve().parent
ROOMS = ROOT / "rooms"


def _cli(args: list, capsys) -> tuple[int, str, str]:
    try:
        main([str(a) for a in args])
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


class _Planted:
    """A pickle that creates a file when (and only when) something unpickles it."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


# ---------------------------------------------------------------------------------------------
# Nothing is evaluated or unpickled
# ---------------------------------------------------------------------------------------------

_FORBIDDEN_CALLS = {"eval", "exec", "compile", "__import__", "input"}
_FORBIDDEN_MODULES = {
    "pickle",
    "cPickle",
    "dill",
    "cloudpickle",
    "marshal",
    "shelve",
    "yaml",
    "jsonpickle",
}


def _package_trees():
    for path in sorted(PACKAGE.rglob("*.py")):
        yield path, ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


def test_the_package_never_evaluates_or_unpickles() -> None:
    """An AST scan of occplan/: no eval/exec/compile/__import__, no pickle-family module, no
    shell=True, and every np.load / numpy.load passes allow_pickle=False."""
    problems = []
    n_load = 0
    for path, tree in _package_trees():
        rel = path.relative_to(PACKAGE.parent)
        for node in ast.walk(tree):
            if isinstance(node, ast.Import | ast.ImportFrom):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
                names.append(getattr(node, "module", None) or "")
                for n in names:
                    if n.split(".")[0] in _FORBIDDEN_MODULES:
                        problems.append(f"{rel}:{node.lineno}: imports {n}")
            if not isinstance(node, ast.Call):
                continue
            f = node.func
            name = (
                f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
            )
            if isinstance(f, ast.Name) and name in _FORBIDDEN_CALLS:
                problems.append(f"{rel}:{node.lineno}: calls {name}()")
            kw = {k.arg: k.value for k in node.keywords}
            if "shell" in kw and not (
                isinstance(kw["shell"], ast.Constant) and not kw["shell"].value
            ):
                problems.append(f"{rel}:{node.lineno}: shell=True")
            if (
                isinstance(f, ast.Attribute)
                and name == "load"
                and isinstance(f.value, ast.Name)
                and f.value.id in ("np", "numpy")
            ):
                n_load += 1
                ap = kw.get("allow_pickle")
                if not (isinstance(ap, ast.Constant) and ap.value is False):
                    problems.append(f"{rel}:{node.lineno}: np.load without allow_pickle=False")
            if name == "import_module":  # only the fixed plug-in table, never a user string
                arg = node.args[0] if node.args else None
                if not (isinstance(arg, ast.Subscript) and isinstance(arg.value, ast.Name)):
                    problems.append(f"{rel}:{node.lineno}: import_module of a computed name")
    assert problems == []
    assert n_load >= 1  # the scan sees the trace loader


def test_a_trace_with_a_pickled_array_is_refused_unopened(tmp_path: Path) -> None:
    """A .npz whose arrays hold a pickle (an object array) is an InputError; the pickle never runs."""
    from occplan.model.world import TRACE_FORMAT, WorldTrace

    marker = tmp_path / "PWNED"
    evil = tmp_path / "trace.npz"
    payload = np.empty(1, dtype=object)
    payload[0] = _Planted(marker)
    np.savez(
        evil,
        format=np.array(TRACE_FORMAT),
        object_positions=payload,
        occluder_positions=np.zeros((1, 0, 2)),
        measurements=np.zeros((1, 0)),
        causes=np.zeros((1, 0), np.int8),
        camera_ids=np.array([], dtype=str),
        diameter=np.array(1.0),
        seed=np.array(0),
        steps=np.array(1),
        room_hash=np.array(""),
    )
    with pytest.raises(InputError, match="cannot read trace"):
        WorldTrace.load_npz(evil)
    assert not marker.exists()


def test_a_store_row_holding_a_pickle_is_an_error_never_unpickled(tmp_path, capsys) -> None:
    from occplan.engine.store import ResultStore

    path = tmp_path / "r.sqlite"
    marker = tmp_path / "PWNED"
    cfg = store_config()
    with ResultStore(path) as s:
        s.put("k1", cfg, {"rmse_tr": 1.0})
    db = sqlite3.connect(path)
    db.execute("UPDATE runs SET result = ?", (pickle.dumps(_Planted(marker)),))
    db.commit()
    db.close()
    with ResultStore(path) as s, pytest.raises(InputError, match="no valid JSON"):
        s.get("k1")
    code, _, err = _cli(["store", "export", "--store", path, "-o", tmp_path / "x.csv"], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "no valid JSON" in err
    assert not marker.exists()


@pytest.mark.parametrize("suffix", [".pkl", ".pickle", ".npy", ".npz", ".joblib", ".py"])
def test_import_refuses_pickles_and_code(tmp_path, capsys, suffix: str) -> None:
    marker = tmp_path / "PWNED"
    evil = tmp_path / f"plan{suffix}"
    evil.write_bytes(pickle.dumps(_Planted(marker)))
    code, _, err = _cli(["import", evil, "-o", tmp_path / "room.toml"], capsys)
    assert code == 2 and "unsupported file type" in err
    assert not marker.exists() and not (tmp_path / "room.toml").exists()


def test_room_strings_are_data_not_code(tmp_path: Path) -> None:
    """A room whose strings look like code loads them as plain text."""
    code = "__import__('os').system('touch PWNED')"
    d = load_room(ROOMS / "paper-sim.toml").to_dict()
    d["name"] = code
    d["static_occluders"][0]["name"] = "{{7*7}} ${7*7} " + code
    room = room_from_dict(d)
    assert room.name == code and room.static_occluders[0].name.startswith("{{7*7}}")
    assert not (tmp_path / "PWNED").exists() and not Path("PWNED").exists()


# ---------------------------------------------------------------------------------------------
# The HTML report: user strings render as text; written only where asked
# ---------------------------------------------------------------------------------------------

HOSTILE = {
    "name": "<script>alert(1)</script> Lounge",
    "currency": '<img src=x onerror="alert(2)">€',
    "mount": "<svg/onload=alert(3)>",
    "occluder": "</td><iframe src=//evil.example>",
    "set": 'x" onmouseover="alert(4)',
}
_ALLOWED_TAGS = {
    "html", "head", "meta", "title", "style", "body", "h1", "h2", "h3", "h4", "p", "pre", "code",
    "table", "thead", "tbody", "tr", "th", "td", "figure", "img", "figcaption", "br", "em",
    "strong", "ul", "ol", "li", "span", "div", "details", "summary", "caption",
}  # fmt: skip


def hostile_room_file(path: Path) -> Path:
    d = load_room(ROOMS / "paper-sim.toml").to_dict()
    d["name"] = HOSTILE["name"]
    d["costs"]["currency"] = HOSTILE["currency"]
    d["static_occluders"][0]["name"] = HOSTILE["occluder"]
    old = d["mounts"][0]["id"]
    d["mounts"][0]["id"] = HOSTILE["mount"]
    for s in d["camera_sets"]:
        s["mounts"] = [HOSTILE["mount"] if m == old else m for m in s["mounts"]]
    d["camera_sets"].append({"id": HOSTILE["set"], "mounts": ["c3", "c5"]})
    path.write_text(json.dumps(d))
    load_room(path)  # valid
    return path


class _Page(html.parser.HTMLParser):
    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.tags: list[str] = []
        self.attrs: list[tuple[str, str, str | None]] = []
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        self.attrs += [(tag, k, v) for k, v in attrs]

    def handle_data(self, data):
        self.text.append(data)


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """`occplan plan` of the hostile room (the engine replaced by the planner tests' fake) with
    --report, run in an empty working directory: (cwd, report dir, files before, files after)."""
    from planner_fakes import EngineStandIn

    from occplan.planning import evaluate

    cwd = tmp_path_factory.mktemp("cwd")
    room_file = hostile_room_file(cwd / "room.json")
    before = {p.relative_to(cwd) for p in cwd.rglob("*")}
    saved, old_dir = evaluate.EngineEvaluator, os.getcwd()
    evaluate.EngineEvaluator = EngineStandIn
    os.chdir(cwd)
    try:
        main(
            [
                "plan",
                "room.json",
                "--target-rmse",
                "4.5",
                "--occluders",
                "40",
                "--max-cameras",
                "3",
                "--fidelity",
                "quick",
                "--store",
                "runs.sqlite",
                "--report",
                "out/rep",
            ]
        )
    except SystemExit as exc:
        assert exc.code in (0, 3), exc.code  # 3: infeasible target, the report is still written
    finally:
        os.chdir(old_dir)
        evaluate.EngineEvaluator = saved
    after = {p.relative_to(cwd) for p in cwd.rglob("*")}
    assert room_file.exists()
    return cwd, cwd / "out" / "rep", before, after


def assert_renders_as_text(text: str) -> None:
    """The page parses to allowed tags only, no event handler, no outside resource, and the
    hostile strings read back exactly, as text."""
    page = _Page()
    page.feed(text)
    assert set(page.tags) <= _ALLOWED_TAGS, set(page.tags) - _ALLOWED_TAGS
    assert "script" not in page.tags and "iframe" not in page.tags and "svg" not in page.tags
    handlers = [(t, k) for t, k, _ in page.attrs if k.startswith("on")]
    assert handlers == []
    for tag, k, v in page.attrs:
        if k in ("src", "href", "action", "formaction", "srcset"):
            assert tag == "img" and k == "src" and v.startswith("data:image/png;base64,"), (tag, k)
    shown = "".join(page.text)
    for key in ("name", "currency", "mount"):
        assert HOSTILE[key] in shown, key  # the exact string, as text


def test_report_html_renders_user_strings_as_text(tmp_path) -> None:
    """The report's HTML of a plan of the hostile room (fake evaluator, figures left out: they
    are PNG bytes; the full `occplan plan --report` run is the slow test below)."""
    from planner_fakes import FakeEvaluator

    from occplan.output import report
    from occplan.planning.plan import plan

    room = load_room(hostile_room_file(tmp_path / "room.json"))
    p = plan(room, 4.5, 40, evaluator=FakeEvaluator(), max_cameras=3, n_grid=30)
    assert_renders_as_text(report.render_html(report.blocks(p), {}, f"Camera plan for {room.name}"))


def markdown_as_a_viewer_shows_it(text: str) -> str:
    """report.md rendered as a permissive viewer does: CommonMark with raw HTML on, tables,
    strikethrough and bare-link detection (markdown-it-py, which rich brings)."""
    from markdown_it import MarkdownIt

    return (
        MarkdownIt("commonmark", {"html": True, "linkify": False})
        .enable(["table", "strikethrough"])
        .render(text)
    )


def test_report_markdown_renders_user_strings_as_text(tmp_path) -> None:
    """report.md of the hostile room: rendered with raw HTML allowed, it holds no tag the room
    put there, no link, and the hostile strings read back exactly, as text; a code block cannot
    be closed early by backticks in it."""
    from planner_fakes import FakeEvaluator

    from occplan.output import report
    from occplan.planning.plan import plan

    room = load_room(hostile_room_file(tmp_path / "room.json"))
    p = plan(room, 4.5, 40, evaluator=FakeEvaluator(), max_cameras=3, n_grid=30)
    shown = markdown_as_a_viewer_shows_it(report.render_markdown(report.blocks(p)))
    assert_renders_as_text(shown)
    assert "<a " not in shown
    tricky = [
        report.Heading("[x](javascript:alert(5)) *bold* _em_ `tick`"),
        report.Para("![i](//evil.example/p.png) <b>x</b> & RMSE_tr"),
        report.Code("```\n<script>alert(6)</script>\n````"),
        report.Table(("a|b", "<i>c</i>"), (("**d**", "e\\|f"),)),
    ]
    page = _Page()
    page.feed(markdown_as_a_viewer_shows_it(report.render_markdown(tricky)))
    assert set(page.tags) <= {"h2", "p", "pre", "code", "table", "thead", "tbody", "tr", "th", "td"}
    text = "".join(page.text)
    for expected in (
        "[x](javascript:alert(5)) *bold* _em_ `tick`",
        "![i](//evil.example/p.png) <b>x</b> & RMSE_tr",
        "```\n<script>alert(6)</script>\n````",
        "a|b", "<i>c</i>", "**d**", "e\\|f",
    ):  # fmt: skip
        assert expected in text, expected


@pytest.mark.slow  # the planner and every figure through the CLI (~20 s)
def test_report_files_render_user_strings_as_text(planned) -> None:
    _, rep, _, _ = planned
    assert_renders_as_text((rep / "report.html").read_text(encoding="utf-8"))
    shown = markdown_as_a_viewer_shows_it((rep / "report.md").read_text(encoding="utf-8"))
    page = _Page()
    page.feed(shown)
    assert "script" not in page.tags and "iframe" not in page.tags and "svg" not in page.tags
    assert [k for _, k, _ in page.attrs if k.startswith("on")] == []
    srcs = [v for t, k, v in page.attrs if k in ("src", "href")]
    assert srcs and all(v.startswith("figures/") and v.endswith(".png") for v in srcs), srcs
    for key in ("name", "currency", "mount"):
        assert HOSTILE[key] in "".join(page.text), key


@pytest.mark.slow
def test_report_svg_figures_hold_user_strings_as_text(planned) -> None:
    _, rep, _, _ = planned
    svgs = sorted((rep / "figures").glob("*.svg"))
    assert svgs
    for svg in svgs:
        root = ET.parse(svg).getroot()  # well-formed XML: nothing broke out of a text node
        tags = {el.tag.rsplit("}", 1)[-1] for el in root.iter()}
        assert not tags & {"script", "foreignObject", "iframe"}, svg
        for el in root.iter():
            assert not [k for k in el.attrib if k.lower().startswith("on")], svg


@pytest.mark.slow
def test_report_is_written_only_where_asked(planned) -> None:
    """New files: the report folder's, the store the user named (and its WAL), nothing else."""
    cwd, rep, before, after = planned
    new = sorted(str(p) for p in after - before)
    rel = rep.relative_to(cwd)
    allowed = {"out", str(rel)}
    stray = [
        p
        for p in new
        if p not in allowed and not p.startswith(str(rel) + "/") and not p.startswith("runs.sqlite")
    ]
    assert stray == []
    assert {"report.html", "report.md", "report.json", "placement.csv"} <= {
        p.name for p in rep.iterdir()
    }


def test_room_names_never_become_paths(tmp_path, capsys) -> None:
    """A room named like a path (`../../x`) changes no output location: import writes -o only."""
    from shapely.geometry import box

    gj = tmp_path / "plan.geojson"
    gj.write_text(
        json.dumps(
            {
                "type": "FeatureCollection",
                "features": [
                    {
                        "type": "Feature",
                        "properties": {"role": "floor"},
                        "geometry": box(0, 0, 10, 8).__geo_interface__,
                    }
                ],
            }
        )
    )
    sub = tmp_path / "a" / "b"
    sub.mkdir(parents=True)
    out = sub / "room.toml"
    before = {p for p in tmp_path.rglob("*")}
    code, _, err = _cli(["import", gj, "-o", out, "--name", "../../escaped"], capsys)
    assert code == 0, err
    assert {p for p in tmp_path.rglob("*")} - before == {out}
    assert load_room(out).name == "../../escaped"


# ---------------------------------------------------------------------------------------------
# Dask over TLS
# ---------------------------------------------------------------------------------------------


def test_tls_scheduler_without_a_ca_file_is_refused(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.delenv("DASK_DISTRIBUTED__COMM__TLS__CA_FILE", raising=False)
    code, _, err = _cli(
        ["sweep", ROOMS / "paper-sim-open.toml", "-c", "n2", "-m", "2", "-r", "1", "-t", "5"]
        + ["-l", "10", "--executor", "dask", "--scheduler", "tls://127.0.0.1:9"]
        + ["--store", tmp_path / "s.sqlite"],
        capsys,
    )
    assert code == 2 and "needs a CA file" in err and len(err.strip().splitlines()) == 1
    code, _, err = _cli(
        ["sweep", ROOMS / "paper-sim-open.toml", "--executor", "dask"]
        + ["--scheduler", "tcp://127.0.0.1:9", "--tls-ca-file", tmp_path / "ca.pem"]
        + ["--store", tmp_path / "s.sqlite"],
        capsys,
    )
    assert code == 2 and "only with a tls://" in err


def _pem_files(sec, folder: Path) -> tuple[str, str, str]:
    folder.mkdir(exist_ok=True)
    out = []
    for name, pem in (
        ("ca.pem", sec.tls_ca_file),
        ("client.pem", sec.tls_client_cert),
        ("client.key", sec.tls_client_key),
    ):
        (folder / name).write_text(pem)
        out.append(str(folder / name))
    return tuple(out)  # type: ignore[return-value]


@pytest.fixture(scope="module")
def tls_cluster():
    pytest.importorskip("cryptography")
    from distributed import LocalCluster, Security

    sec = Security.temporary()
    cluster = LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,
        protocol="tls://",
        host="127.0.0.1",
        security=sec,
        dashboard_address=None,
    )
    yield cluster, sec
    cluster.close()


def test_a_tls_scheduler_address_is_used_with_tls_and_the_given_files(tls_cluster, tmp_path):
    """`--scheduler tls://...` with --tls-ca-file/--tls-cert/--tls-key: the engine connects with
    encryption required and the results equal an in-process sweep."""
    from engine_fakes import FakeResult, comparable, fake_run, small_sweep

    from occplan.engine.executors import DaskExecutor, tls_security
    from occplan.engine.sweep import run_sweep

    cluster, sec = tls_cluster
    assert cluster.scheduler_address.startswith("tls://")
    security = tls_security(*_pem_files(sec, tmp_path))
    assert security.require_encryption
    room = load_room(ROOMS / "paper-sim-open.toml")
    sweep = small_sweep(room, runs=1)
    with DaskExecutor(cluster.scheduler_address, security=security) as ex:
        assert ex.client.scheduler.address.startswith("tls://")
        res = run_sweep(room, sweep, executor=ex, run_fn=fake_run, result_type=FakeResult)
    ref = run_sweep(room, sweep, workers=1, run_fn=fake_run, result_type=FakeResult)
    assert comparable(res) == comparable(ref)


def test_a_tls_scheduler_with_a_certificate_of_another_ca_is_not_trusted(tls_cluster, tmp_path):
    """The client verifies the scheduler: with another CA the connection fails (a clear error)."""
    from distributed import Security

    from occplan.engine.executors import DaskExecutor, tls_security

    cluster, _ = tls_cluster
    other = tls_security(*_pem_files(Security.temporary(), tmp_path))
    with pytest.raises(OccplanError, match="scheduler"):
        with DaskExecutor(cluster.scheduler_address, security=other):
            pass


def test_the_docs_say_how_to_set_up_tls() -> None:
    doc = (ROOT / "docs" / "experiments.md").read_text(encoding="utf-8")
    for words in ("tls://", "--tls-ca-file", "--tls-cert", "--tls-key", "distributed.comm.tls"):
        assert words in doc, words


def test_the_reliability_doc_names_real_tests() -> None:
    """Every `file::test` (or `::test`, same file as the row's first) in docs/reliability.md is a
    test function of that file, so the list of guarantees cannot drift from the tests."""
    import re

    doc = (ROOT / "docs" / "reliability.md").read_text(encoding="utf-8")
    names: dict[str, set[str]] = {}
    checked = 0
    current = None  # a row's `::test` belongs to the first file the row names (or the row above's)
    for line in doc.splitlines():
        refs = re.findall(r"`((?:test_[a-z_]+\.py)?)::(test_[a-z0-9_]+)", line)
        current = next((f for f, _ in refs if f), current)
        for file, test in refs:
            file = file or current
            assert file, test
            if file not in names:
                tree = ast.parse((ROOT / "tests" / file).read_text(encoding="utf-8"))
                names[file] = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
            assert test in names[file], f"{file}::{test}"
            checked += 1
    assert checked >= 40
