"""report.html in a real browser (issue 15, "Must show"): rendered headless by Chromium, no console
error, the leading sections (recommendation, bill of materials, camera schedule, plan drawing,
guarantees) on the first screens and before the trade-offs, nothing wider than the page at 1280
and 800 px, every figure decoded. Skips when no Chromium is on PATH (.ci/run installs it)."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path

import pytest
from planner_fakes import FAST, FakeEvaluator

from occplan.model.room import load_room
from occplan.output import report
from occplan.planning.plan import plan

BROWSER = next(
    (b for b in ("chromium", "chromium-browser", "google-chrome") if shutil.which(b)), None
)
#: CI sets OCCPLAN_REQUIRE_BROWSER=1 (.ci/run): there a missing Chromium fails instead of skipping.
REQUIRED = os.environ.get("OCCPLAN_REQUIRE_BROWSER") == "1"
pytestmark = pytest.mark.skipif(
    BROWSER is None and not REQUIRED, reason="no chromium on PATH (.ci/run installs it)"
)

#: The leading sections' anchors, in reading order (output/report_sections.py).
LEADING = ("recommendation", "bill-of-materials", "camera-schedule", "plan-drawing", "guarantees")
#: How many screens the leading sections' headings may take before the last one starts.
SCREENS = 3

#: Collects errors from the first moment (head), then measures the page once it has loaded, with
#: and without the appendix opened, and writes the figures into the DOM for --dump-dom.
PROBE_HEAD = """<script>
window.__errors = [];
addEventListener('error', e => __errors.push(String(e.message || (e.target && e.target.src
  && 'failed to load ' + e.target.tagName) || e)), true);
const __ce = console.error; console.error = (...a) => { __errors.push(a.join(' ')); __ce(...a); };
addEventListener('load', () => {
  const doc = document.documentElement;
  const top = el => el ? el.getBoundingClientRect().top + scrollY : null;
  const m = {innerWidth, innerHeight, scrollWidth: doc.scrollWidth, tops: {}};
  for (const id of %s) m.tops[id] = top(document.getElementById(id));
  m.tradeoffs = top(document.getElementById('tradeoffs'));
  m.images = [...document.images].map(i => [i.alt.slice(0, 30), i.naturalWidth]);
  m.wide = [...document.querySelectorAll('body *')].filter(e => e.getBoundingClientRect().right
    > innerWidth + 0.5 && !e.closest('.table')).map(e => e.tagName + ' ' +
    e.textContent.slice(0, 40));
  m.scrolled = [...document.querySelectorAll('.table')].filter(t => t.scrollWidth >
    t.clientWidth + 1).map(t => top(t));
  document.querySelectorAll('details').forEach(d => d.open = true);
  m.scrollWidthOpen = doc.scrollWidth;
  m.errors = __errors;
  document.body.setAttribute('data-probe', JSON.stringify(m));
});
</script>"""


def chromium(page: Path, width: int, height: int, *extra: str) -> subprocess.CompletedProcess:
    assert BROWSER is not None, "OCCPLAN_REQUIRE_BROWSER=1 and no chromium on PATH"
    args = [BROWSER, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars"]
    args += ["--enable-logging=stderr", "--v=0", "--virtual-time-budget=10000"]
    args += [f"--window-size={width},{height}", *extra, page.resolve().as_uri()]
    return subprocess.run(args, capture_output=True, text=True, timeout=120, check=False)


def probe(html_file: Path, width: int, height: int = 800) -> tuple[dict, str]:
    """Render a probed copy of the page; the measurements and the browser's console lines."""
    text = html_file.read_text(encoding="utf-8")
    probed = html_file.with_name(f"probe-{width}.html")
    probed.write_text(text.replace("<head>", "<head>" + PROBE_HEAD % json.dumps(LEADING), 1))
    done = chromium(probed, width, height, "--dump-dom")
    found = re.search(r'data-probe="([^"]*)"', done.stdout)
    assert found, (done.returncode, done.stderr[-2000:])
    import html as html_lib

    console = "\n".join(line for line in done.stderr.splitlines() if ":CONSOLE" in line)
    return json.loads(html_lib.unescape(found[1])), console


def write_sample(out: Path, room_file: str = "rooms/paper-sim.toml") -> Path:
    """A report of a room (priced in EUR, north along +y) planned with the fake evaluator."""
    room = load_room(room_file)
    room = replace(room, costs=replace(room.costs, currency="EUR"), north_deg=90.0)
    p = plan(room, 4.5, "20:60", evaluator=FakeEvaluator(rmse_max=21.0), **FAST)
    report.write_report(p, out)
    return out / "report.html"


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> Path:
    return write_sample(tmp_path_factory.mktemp("browser"))


@pytest.mark.parametrize("width", [1280, 800])
def test_leading_sections_come_first_and_nothing_overflows(written, width):
    m, console = probe(written, width)
    assert not m["errors"], m["errors"]
    assert "Uncaught" not in console, console
    tops = m["tops"]
    assert all(tops[k] is not None for k in LEADING), tops
    order = [tops[k] for k in LEADING]
    assert order == sorted(order), tops  # in reading order
    assert order[-1] < SCREENS * m["innerHeight"], (tops, m["innerHeight"])
    assert m["tradeoffs"] is not None and m["tradeoffs"] > order[-1]
    assert m["scrollWidth"] <= m["innerWidth"], m["wide"]
    assert m["scrollWidthOpen"] <= m["innerWidth"]  # the appendix opened too
    assert not m["wide"], m["wide"]
    # a wide table scrolls in its own box, never one of the leading sections'
    assert not [t for t in m["scrolled"] if t < m["tradeoffs"]], (m["scrolled"], tops)
    assert m["images"] and all(w > 0 for _, w in m["images"]), m["images"]


def test_the_probe_sees_errors_and_overflow(tmp_path):
    """The probe is not blind: a page with a script error, a console error, a broken image and a
    table wider than the window fails each check."""
    bad = tmp_path / "report.html"
    bad.write_text(
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"></head><body>'
        '<h2 id="recommendation">R</h2><img alt="x" src="data:image/png;base64,AAAA">'
        '<table style="width:3000px"><tr><td>wide</td></tr></table>'
        "<script>console.error('bad'); missing();</script></body></html>",
        encoding="utf-8",
    )
    m, console = probe(bad, 800)
    assert any("bad" in e for e in m["errors"]) and "Uncaught" in console
    assert m["scrollWidth"] > m["innerWidth"] and m["wide"]
    assert [w for _, w in m["images"]] == [0]
    assert m["tops"]["guarantees"] is None


def screenshot(html_file: Path, png: Path, width: int = 1280, height: int = 1600) -> Path:
    """A picture of the page's first `height` pixels (docs/figures/report_first_page.png)."""
    done = chromium(html_file, width, height, f"--screenshot={png.resolve()}")
    assert png.exists(), done.stderr[-2000:]
    return png


def test_first_page_screenshot_shows_the_page(written, tmp_path):
    """The first screen renders to a PNG of the window's size that is not blank."""
    import matplotlib.image as mpimg

    png = screenshot(written, tmp_path / "first.png", 1280, 900)
    img = mpimg.imread(png)
    assert img.shape[1] == 1280
    assert img[..., :3].std() > 0.05  # text and tables, not a blank page


if __name__ == "__main__":  # python tests/test_report_browser.py: the picture in docs/planner.md
    import sys
    import tempfile

    sys.path.insert(0, str(Path(__file__).parent))
    page = write_sample(Path(tempfile.mkdtemp()), *sys.argv[1:])
    print(screenshot(page, Path("docs/figures/report_first_page.png")))
