"""report.pdf: the leading sections paginated, the plan at a printable scale (rendered with
poppler's pdftoppm / pdftotext; skipped with a reason where they are not installed)."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
from PIL import Image
from planner_fakes import FAST, FakeEvaluator

from occplan.errors import ParameterError
from occplan.model.requirements import METRES_PER_UNIT
from occplan.model.room import load_room
from occplan.output.pdf_report import build_pdf, write_pdf
from occplan.planning.plan import plan

needs_poppler = pytest.mark.skipif(
    shutil.which("pdftoppm") is None or shutil.which("pdftotext") is None,
    reason="pdftoppm/pdftotext (poppler-utils) not installed: apt-get install -y poppler-utils",
)
DPI = 150


@pytest.fixture(scope="module")
def paper_plan():
    room = load_room("rooms/paper-sim.toml")  # 100 x 100 units, read as metres: 1:1000
    return plan(room, 4.5, "20:60", evaluator=FakeEvaluator(), **FAST)


@pytest.fixture(scope="module")
def pdf_a4(paper_plan, tmp_path_factory):
    out = tmp_path_factory.mktemp("pdf")
    path = write_pdf(paper_plan, out)
    _, layout = build_pdf(paper_plan)
    subprocess.run(["pdftoppm", "-r", str(DPI), "-png", str(path), str(out / "page")], check=True)
    return path, layout, sorted(out.glob("page-*.png"))


def _text(path, first: int, last: int) -> str:
    cmd = ["pdftotext", "-f", str(first), "-l", str(last), "-layout", str(path), "-"]
    return subprocess.run(cmd, check=True, capture_output=True, text=True).stdout


@needs_poppler
def test_pages_and_the_schedule_early(pdf_a4, paper_plan):
    path, layout, pngs = pdf_a4
    assert paper_plan.chosen is not None and paper_plan.chosen.mounts
    assert len(pngs) == layout.pages and 2 <= layout.pages <= 6
    w, h = Image.open(pngs[0]).size  # A4 at 150 dpi
    assert abs(w - 210 / 25.4 * DPI) <= 1 and abs(h - 297 / 25.4 * DPI) <= 1
    early = _text(path, 1, 2)
    assert "Camera schedule" in early and "Bill of materials" in early
    for cam in paper_plan.chosen.mounts:
        assert cam in early
    assert layout.schedule_page in (1, 2)
    assert f"1:{layout.plan.scale}" in _text(path, layout.plan_page, layout.plan_page)


@needs_poppler
def test_scale_bar_measures_true_on_paper(pdf_a4, paper_plan):
    """The bar's dark extent in the rendered page, in mm, is its length at the printed scale."""
    _, layout, pngs = pdf_a4
    lay = layout.plan
    assert lay.scale == 1000
    true_mm = lay.bar_length * METRES_PER_UNIT[lay.units] * 1000.0 / lay.scale
    x0, x1, y = layout.bar_on_page_mm()
    page = np.asarray(Image.open(pngs[layout.plan_page - 1]).convert("L"))
    px = DPI / 25.4
    row = page[round(y * px)]
    lo, hi = round((x0 - 4) * px), round((x1 + 4) * px)
    dark = np.flatnonzero(row[lo:hi] < 100)
    measured_mm = (dark.max() - dark.min() + 1) / px
    assert measured_mm == pytest.approx(true_mm, abs=0.4)
    assert true_mm >= 10  # a bar a person can measure


@needs_poppler
def test_letter_paper(paper_plan, tmp_path):
    path = write_pdf(paper_plan, tmp_path, paper="Letter")
    info = subprocess.run(["pdfinfo", str(path)], capture_output=True, text=True).stdout
    assert "612 x 792 pts" in info


def test_unknown_paper_names_the_parameter(paper_plan):
    with pytest.raises(ParameterError, match="paper"):
        build_pdf(paper_plan, paper="A3")


@pytest.mark.parametrize("child", ["stuck", "fails"])
def test_report_pdf_is_written_when_the_forked_writer_hangs_or_fails(
    child, paper_plan, tmp_path, monkeypatch
):
    """write_report writes report.pdf in a forked child beside the other files; a child that
    never finishes (a lock held at the fork) is stopped after PDF_CHILD_TIMEOUT_S and one that
    fails is replaced: either way the parent writes a whole PDF and returns."""
    import os
    import time

    from occplan.output import report

    def stuck(*_):
        time.sleep(3600)

    def fails(*_):
        os._exit(1)

    monkeypatch.setattr(report, "_write_pdf_quietly", stuck if child == "stuck" else fails)
    monkeypatch.setattr(report, "PDF_CHILD_TIMEOUT_S", 1.0)
    t0 = time.monotonic()
    files = report.write_report(paper_plan, tmp_path)
    assert time.monotonic() - t0 < 60
    assert files["report.pdf"].read_bytes()[:5] == b"%PDF-"
    assert files["report.pdf"].read_bytes().rstrip().endswith(b"%%EOF")
