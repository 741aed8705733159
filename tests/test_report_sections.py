"""The report's leading sections (issue 15): what to buy, where to mount it, what it guarantees,
before the trade-offs; the research material in an appendix collapsed in HTML."""

from __future__ import annotations

import csv
import json
import math
import re
from dataclasses import replace

import pytest
from planner_fakes import FAST, FakeEvaluator

from occplan.model.room import load_room
from occplan.model.room_schema import CameraModel
from occplan.output import report
from occplan.output.format import format_cost
from occplan.output.schedule import bill_of_materials, camera_schedule
from occplan.planning.guarantees import CameraLoss, Guarantee, Sense
from occplan.planning.plan import plan

DOME = CameraModel(fov_deg=100.0, cost=350.0, model_id="axis-m3086", name="AXIS M3086-V")


def catalogue_room():
    """The paper room, priced in EUR, north along +y, mounts c1..c4 fitted with a catalogue model."""
    room = load_room("rooms/paper-sim.toml")
    mounts = tuple(
        replace(m, model=DOME) if m.id in ("c1", "c2", "c3", "c4") else m for m in room.mounts
    )
    costs = replace(room.costs, currency="EUR")
    return replace(room, mounts=mounts, costs=costs, north_deg=90.0, camera_models=(DOME,))


@pytest.fixture(scope="module")
def planned():
    return plan(catalogue_room(), 4.5, "20:60", evaluator=FakeEvaluator(), **FAST)


def test_bill_of_materials_counts_each_model_and_adds_up(planned):
    """Each camera model once with its count and catalogue name (the default model described),
    the priors' line with its fixed and per-camera cost, and a total equal to the plan's cost."""
    p = planned
    bom = bill_of_materials(p)
    mounts = p.chosen.mounts
    cams = [x for x in bom.lines if x.kind == "camera"]
    n_dome = sum(p.room.mount(m).model is DOME for m in mounts)
    assert sum(x.count for x in cams) == len(mounts)
    dome = [x for x in cams if x.model_id == "axis-m3086"]
    assert (dome[0].count if dome else 0) == n_dome
    for x in cams:
        assert x.total == x.count * x.unit_price
        assert "AXIS M3086-V" in x.item if x.model_id else "default model" in x.item
    priors = [x for x in bom.lines if x.kind == "priors"]
    assert len(priors) == 1 and priors[0].total == p.chosen.prior.cost(len(mounts))
    assert bom.total == pytest.approx(p.chosen.cost)
    md = report.render_markdown(report.blocks(p))
    bom_md = md.split("## Bill of materials")[1].split("## ")[0]
    assert f"| total |  |  | {format_cost(p.chosen.cost)} |" in bom_md
    assert "unit price (EUR)" in bom_md


def test_schedule_states_positions_headings_bearings_and_conventions(planned, tmp_path):
    """One row per camera; heading CCW from +x and, with north given, the compass bearing; the
    caption says so; placement.csv is the same table under a row of units and conventions."""
    p = planned
    rows = camera_schedule(p)
    assert [r.camera for r in rows] == list(p.chosen.mounts)
    for r in rows:
        m = p.room.mount(r.mount)
        assert (r.x, r.y) == m.position and r.fov_deg == m.model.fov_deg
        assert r.heading_deg == pytest.approx(math.degrees(m.heading) % 360)
        # north is +y: a camera looking along +x looks east (90), along +y north (0)
        east = (math.cos(m.heading), math.sin(m.heading))
        compass = math.degrees(math.atan2(east[0], east[1])) % 360
        assert r.bearing_deg == pytest.approx(compass)
    md = report.render_markdown(report.blocks(p))
    sched = md.split("## Camera schedule")[1].split("## ")[0]
    assert "bearing (°)" in sched and "counter-clockwise from the +x axis" in sched
    assert "clockwise from north" in sched
    report.write_report(p, tmp_path)
    with (tmp_path / "placement.csv").open(encoding="utf-8") as fh:
        conventions = fh.readline()
        got = list(csv.DictReader(fh))
    assert "counter-clockwise from +x" in conventions and f"units {p.room.units};" in conventions
    assert [r["mount"] for r in got] == list(p.chosen.mounts)
    assert [float(r["bearing_deg"]) for r in got] == [r.bearing_deg for r in rows]
    doc = json.loads((tmp_path / "report.json").read_text(encoding="utf-8"))
    assert [c["camera"] for c in doc["schedule"]["cameras"]] == list(p.chosen.mounts)
    assert doc["bom"]["total"] == pytest.approx(p.chosen.cost)


def test_leading_sections_come_before_the_tradeoffs_and_the_appendix_is_collapsed(planned):
    p = planned
    md = report.render_markdown(report.blocks(p))
    heads = [h for h in re.findall(r"^## (.+)$", md, re.M)]
    lead = ["Recommendation", "Bill of materials", "Camera schedule", "Plan drawing"]
    lead += ["What it guarantees", "Trade-offs"]
    assert heads[: len(lead)] == lead
    assert heads.index("All configurations") > heads.index("Trade-offs")
    page = report.render_html(report.blocks(p), {}, "t")
    for part in ("All configurations", "Placement by convex optimisation", "Predicted error map"):
        assert "<details id=" in page and f"<summary>{part}</summary>" in page
    assert page.index("<details") > page.index('id="tradeoffs"')
    assert "<details" not in md
    rec = md.split("## Recommendation")[1].split("## ")[0]
    assert "binding requirement is RMSE_tr" in rec and f"{format_cost(p.chosen.cost)} EUR" in rec


class WithGuarantees:
    """The plan as the planner states what it guarantees (whatever this planner computes)."""

    def __init__(self, plan, guarantees, camera_loss):
        self._plan, self.guarantees, self.camera_loss = plan, guarantees, camera_loss
        self.binding = next(g for g in guarantees if g.binding)

    def __getattr__(self, name):
        return getattr(self._plan, name)


def test_guarantees_and_the_n_minus_1_table_are_stated(planned):
    """Every guarantee with required value, value, interval, margin and met; the binding one
    named in the recommendation; each camera lost in its row; coverage always in words."""
    p = planned
    g = (
        Guarantee("RMSE_tr", "rmse_tr", Sense.AT_MOST, 4.5, 3.9, 3.7, 4.2, "m", binding=True),
        Guarantee("blind floor", "blind_fraction", Sense.AT_MOST, None, 0.109, 0.109, 0.109,
                  simulated=False),
        Guarantee("2-coverage", "k_coverage", Sense.AT_LEAST, 0.8, 0.75, 0.75, 0.75,
                  simulated=False),
    )  # fmt: skip
    loss = tuple(CameraLoss(c, 5.0, 4.8, 5.2, 9.0, 8.5, 9.5, False) for c in p.chosen.mounts)
    faked = WithGuarantees(p, g, loss)
    md = report.render_markdown(report.blocks(faked))
    sec = md.split("## What it guarantees")[1].split("## Trade-offs")[0]
    assert "| RMSE\\_tr (binding) | ≤ 4.5 m | 3.9 m | 3.7–4.2 | 0.3 m | yes |" in sec.replace(
        "RMSE_tr", "RMSE\\_tr"
    )
    assert "| blind floor | not required | 10.9% | exact (floor grid) |  |  |" in sec
    assert "| 2-coverage | ≥ 80.0% | 75.0% | exact (floor grid) | -5.0 points | NO |" in sec
    assert "10.9% of the free floor is seen by no camera" in sec
    for c in p.chosen.mounts:
        assert f"| {c} | 5 | 4.8–5.2 | 9 | 8.5–9.5 | no |" in sec
    assert "binding requirement is RMSE_tr ≤ 4.5 m (its upper bound 4.2 m, margin 0.3 m)" in md
    doc = report.report_dict(faked)
    assert doc["guarantees"][2]["met"] is False and doc["binding"] == "RMSE_tr"
    assert [x["camera"] for x in doc["camera_loss"]] == list(p.chosen.mounts)


def test_crowd_sensitivity_caption_names_what_the_figure_draws(planned):
    """The caption names exactly the prior modes drawn; it promises no extremes it lacks."""
    p = planned
    md = report.render_markdown(report.blocks(p), {"crowd_sensitivity": "x.png"})
    cap = re.search(r"\*(RMSE_tr against the number of people[^*]*)\*", md)[1]
    drawn = [str(c.prior.spec) for c in p.sensitivity if c.refined]
    assert drawn and all(d in cap for d in drawn)
    modes = {str(c.prior.spec) for c in p.sensitivity if c.refined}
    if "perfect" not in modes:
        assert "perfect" not in cap and "two extremes" not in md


def test_the_default_model_named_as_a_catalogue_entry_is_one_line_to_buy():
    """A room whose [camera_model] is named as its catalogue's first entry (the facility rooms):
    cameras of either form are the same product, one bill-of-materials line, the catalogue's."""
    room = catalogue_room()
    default = replace(room.camera_model, name=DOME.name, cost=DOME.cost)
    mounts = tuple(m if m.model is DOME else replace(m, model=default) for m in room.mounts)
    p = plan(replace(room, mounts=mounts, camera_model=default), 4.5, 40,
             evaluator=FakeEvaluator(), **FAST)  # fmt: skip
    kinds = {p.room.mount(m).model.model_id for m in p.chosen.mounts}
    assert kinds == {"axis-m3086", ""}  # both forms chosen: the case this test is about
    cams = [x for x in bill_of_materials(p).lines if x.kind == "camera"]
    assert len(cams) == 1 and cams[0].model_id == "axis-m3086"
    assert cams[0].count == p.chosen.n_cameras


def test_a_neighbour_that_misses_a_requirement_other_than_rmse_reads_as_missing(planned):
    """'One camera less' may meet RMSE_tr and miss a zone's DORI: the trade-off table says what it
    misses, as the race judged it (it read 'meets' from RMSE_tr alone on the l-shaped room)."""
    import copy

    from occplan.output.report_tradeoffs import _verdict
    from occplan.planning.status import Status

    nb = copy.copy(planned.neighbours.one_less or planned.neighbours.one_more)
    assert nb is not None
    nb.status, nb.note = Status.MISSES_TARGET, "refined; misses zone 'entrance' DORI identify"
    assert _verdict(nb, planned, "0.5") == "misses zone 'entrance' DORI identify"
    nb.status = Status.MEETS_TARGET
    assert _verdict(nb, planned, "0.5") == "meets all"
