"""report.pdf (issue 15): the report's leading sections (recommendation, bill of materials, camera
schedule, plan drawing, guarantees, pixel density) paginated for A4 (default) or Letter, with the
plan drawing at a printable scale.

The pages are laid out with fpdf2 (pure Python, on PyPI: no browser and no system libraries on an
engineer's machine, unlike a headless browser's print or weasyprint), the figures drawn by
matplotlib as PNG. The blocks are the HTML report's own (`output.report_sections.LEADING`), so the
PDF says what the HTML says. The plan is drawn at the largest standard scale 1:S
(`plan_drawing.STANDARD_SCALES`) at which it fits the page, placed at its own size: printed at
100% its scale bar measures true; the caption names the scale.

    path = write_pdf(plan, "report")                 # report/report.pdf, A4
    pdf, layout = build_pdf(plan, paper="Letter")    # the document and where the plan sits
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass
from pathlib import Path

import matplotlib
from fpdf import FPDF
from matplotlib.figure import Figure

from occplan.errors import ParameterError
from occplan.model.camera import Cameras
from occplan.output.plan_drawing import MM_PER_IN, PlanLayout, plan_drawing, printable_scale
from occplan.output.words import API_WORDING, Wording
from occplan.planning.plan import Plan

__all__ = ["PAPERS", "PdfLayout", "build_pdf", "write_pdf"]

#: Paper sizes (width, height) in millimetres, portrait.
PAPERS = {"A4": (210.0, 297.0), "Letter": (215.9, 279.4)}
MARGIN_MM = 15.0
FIGURE_DPI = 200
_FONTS = os.path.join(matplotlib.get_data_path(), "fonts", "ttf")


@dataclass(frozen=True)
class PdfLayout:
    """Where the PDF put things: page size (mm), pages, the page holding the plan drawing (1-based)
    and its box (x, y, w, h in mm from the page's top-left corner), the plan's own layout (scale,
    scale bar in figure inches), and the page of the camera schedule's heading."""

    paper: str
    page_mm: tuple[float, float]
    pages: int
    plan_page: int
    plan_box: tuple[float, float, float, float]
    plan: PlanLayout | None
    schedule_page: int

    def bar_on_page_mm(self) -> tuple[float, float, float]:
        """The scale bar's ends (x0, x1) and height y on its page, mm from the top-left corner."""
        assert self.plan is not None
        x, y, _, h = self.plan_box
        bx0, bx1, by = self.plan.bar
        return x + bx0 * MM_PER_IN, x + bx1 * MM_PER_IN, y + h - by * MM_PER_IN


class _Doc(FPDF):
    def __init__(self, paper: str, footer_text: str) -> None:
        super().__init__(orientation="P", unit="mm", format=paper)
        self.footer_text = footer_text
        self.add_font("DejaVu", "", os.path.join(_FONTS, "DejaVuSans.ttf"))
        self.add_font("DejaVu", "B", os.path.join(_FONTS, "DejaVuSans-Bold.ttf"))
        self.add_font("DejaVuMono", "", os.path.join(_FONTS, "DejaVuSansMono.ttf"))
        self.set_margins(MARGIN_MM, MARGIN_MM, MARGIN_MM)
        self.set_auto_page_break(True, MARGIN_MM)

    def footer(self) -> None:
        self.set_y(-10)
        self.set_font("DejaVu", size=7)
        self.set_text_color(110)
        self.cell(0, 4, f"{self.footer_text}  ·  page {self.page_no()}/{{nb}}", align="C")
        self.set_text_color(0)


def _png(fig: Figure) -> io.BytesIO:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=FIGURE_DPI)
    buf.seek(0)
    return buf


def build_pdf(
    plan: Plan, paper: str = "A4", wording: Wording = API_WORDING
) -> tuple[FPDF, PdfLayout]:
    """The PDF document of the report's leading sections and its layout record."""
    if paper not in PAPERS:
        raise ParameterError("paper", f"must be one of {', '.join(PAPERS)}, not {paper!r}")
    from occplan.output.report_sections import LEADING  # the HTML report's own sections

    pdf = _Doc(paper, f"Camera plan for {plan.room.name}")
    pdf.alias_nb_pages()
    pdf.add_page()
    state: dict = {"plan_page": 0, "plan_box": (0.0, 0.0, 0.0, 0.0), "plan": None, "schedule": 0}
    for section in LEADING:
        items = section(plan, wording)
        for i, block in enumerate(items):
            nxt = items[i + 1] if i + 1 < len(items) else None
            if type(block).__name__ == "Heading" and type(nxt).__name__ == "Figure":
                state["heading"] = block  # written by the figure, on the figure's page
                continue
            _block(pdf, plan, block, state)
    layout = PdfLayout(
        paper=paper,
        page_mm=PAPERS[paper],
        pages=pdf.pages_count,
        plan_page=state["plan_page"],
        plan_box=state["plan_box"],
        plan=state["plan"],
        schedule_page=state["schedule"],
    )
    return pdf, layout


def write_pdf(
    plan: Plan,
    out_dir: str | Path,
    paper: str = "A4",
    wording: Wording = API_WORDING,
    name: str = "report.pdf",
) -> Path:
    """Write `out_dir`/report.pdf (A4 or Letter); returns its path."""
    pdf, _ = build_pdf(plan, paper, wording)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / name
    pdf.output(str(path))
    return path


def _block(pdf: _Doc, plan: Plan, block, state: dict) -> None:
    kind = type(block).__name__
    if kind == "Heading":
        size = {1: 15, 2: 12}.get(block.level, 10.5)
        if pdf.get_y() > pdf.h - MARGIN_MM - 30:  # no heading alone at a page's foot
            pdf.add_page()
        pdf.ln(2 if block.level > 1 else 0)
        pdf.set_font("DejaVu", "B", size)
        pdf.multi_cell(0, size * 0.5, block.text, align="L", new_x="LMARGIN", new_y="NEXT")
        pdf.ln(1)
        if "schedule" in block.text.lower() and not state["schedule"]:
            state["schedule"] = pdf.page_no()
    elif kind == "Para":
        pdf.set_font("DejaVu", "", 9)
        pdf.multi_cell(0, 4.6, block.text, align="L", new_x="LMARGIN", new_y="NEXT")
        pdf.ln(1.5)
    elif kind == "Code":
        pdf.set_font("DejaVuMono", "", 7.5)
        pdf.set_fill_color(244)
        pdf.multi_cell(0, 3.8, block.text, fill=True, new_x="LMARGIN", new_y="NEXT")
        pdf.ln(1.5)
    elif kind == "Table":
        _table(pdf, block.header, block.rows, block.caption)
    elif kind == "Figure":
        _figure(pdf, plan, block.name, block.caption, state)
    elif kind == "Details":
        for item in block.items:
            _block(pdf, plan, item, state)


def _table(pdf: _Doc, header, rows, caption: str) -> None:
    size = 7.5 if len(header) <= 6 else 6.5
    pdf.set_font("DejaVu", "", size)
    with pdf.table(
        line_height=size * 0.5,
        text_align="LEFT",
        first_row_as_headings=True,
        headings_style=_headings_style(size),
        borders_layout="HORIZONTAL_LINES",
        padding=0.8,
    ) as table:
        for r in (header, *rows):
            row = table.row()
            for cell in r:
                row.cell(str(cell))
    if caption:
        pdf.set_font("DejaVu", "", 7.5)
        pdf.set_text_color(80)
        pdf.multi_cell(0, 3.6, caption, new_x="LMARGIN", new_y="NEXT")
        pdf.set_text_color(0)
    pdf.ln(2)


def _headings_style(size: float):
    from fpdf.fonts import FontFace

    return FontFace(emphasis="BOLD", fill_color=235, size_pt=size)


def _figure(pdf: _Doc, plan: Plan, name: str, caption: str, state: dict) -> None:
    avail_w = pdf.w - 2 * MARGIN_MM
    avail_h = pdf.h - 2 * MARGIN_MM - 14  # caption below
    if name == "plan":
        fig, lay = _plan_at_scale(plan, avail_w, avail_h)
        w_mm, h_mm = lay.width_in * MM_PER_IN, lay.height_in * MM_PER_IN
        if lay.scale is not None:
            caption += (
                f" Drawn at 1:{lay.scale}: printed at 100% (no fit to page) the scale bar "
                "measures true."
            )
    else:
        from occplan.output.figures import FIGURES

        if name not in FIGURES:
            return
        fig = FIGURES[name](plan)
        w_in, h_in = fig.get_size_inches()
        k = min(avail_w / (w_in * MM_PER_IN), avail_h / (h_in * MM_PER_IN), 1.0)
        w_mm, h_mm = w_in * MM_PER_IN * k, h_in * MM_PER_IN * k
        lay = None
    heading = state.pop("heading", None)
    if pdf.get_y() + h_mm + (12 if heading else 0) > pdf.h - MARGIN_MM - 10:
        pdf.add_page()
    if heading is not None:
        _block(pdf, plan, heading, state)
    x, y = MARGIN_MM, pdf.get_y()
    pdf.image(_png(fig), x=x, y=y, w=w_mm, h=h_mm)
    pdf.set_y(y + h_mm + 1)
    if lay is not None:
        state.update(plan_page=pdf.page_no(), plan_box=(x, y, w_mm, h_mm), plan=lay)
    pdf.set_font("DejaVu", "", 7.5)
    pdf.set_text_color(80)
    pdf.multi_cell(0, 3.6, caption, new_x="LMARGIN", new_y="NEXT")
    pdf.set_text_color(0)
    pdf.ln(2)


def _plan_at_scale(plan: Plan, avail_w_mm: float, avail_h_mm: float) -> tuple[Figure, PlanLayout]:
    room = plan.room
    ch = plan.chosen
    cams = Cameras.from_mounts([room.mount(m) for m in ch.mounts]) if ch and ch.mounts else None
    scale = printable_scale(room, avail_w_mm / MM_PER_IN, avail_h_mm / MM_PER_IN)
    title = "Recommended cameras" if plan.feasible else "Best achievable cameras (target not met)"
    return plan_drawing(room, cams, scale=scale, title=f"{title}: {len(cams or ())}", dpi=100)
