"""The report's plan drawing (output/plan_drawing.py): what an installer reads off it."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
import shapely

from occplan.model.camera import Cameras
from occplan.model.requirements import METRES_PER_UNIT, Zone
from occplan.model.room import load_room
from occplan.model.visibility import VisibilityMap
from occplan.output.density_figure import density_bands
from occplan.output.plan_drawing import plan_drawing, printable_scale


def _cams(room, camera_set):
    return Cameras.from_mounts([room.mount(m) for m in room.camera_sets[camera_set]])


def _overlap(a, b) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


@pytest.mark.parametrize(
    ("name", "cset"), [("retail-store", "perimeter"), ("airport-lounge", "n10")]
)
def test_labels_do_not_collide_and_stay_on_the_figure(name, cset):
    room = load_room(f"rooms/{name}.toml")
    cams = _cams(room, cset)
    fig, lay = plan_drawing(room, cams)
    assert len(lay.labels) == len(cams)
    for a, b in itertools.combinations(lay.labels, 2):
        assert not _overlap(a, b), (a, b)
    for x0, y0, x1, y1 in lay.labels:
        assert x0 >= 0 and y0 >= 0 and x1 <= lay.width_in and y1 <= lay.height_in


def test_colour_scale_ends_at_the_largest_count_and_is_no_taller_than_the_plan():
    room = load_room("rooms/retail-store.toml")
    cams = _cams(room, "n4")
    vis = VisibilityMap(room, cams)
    drawn = max(len(r.cameras) for r in vis.regions if r.area > 0)
    fig, lay = plan_drawing(room, cams, vis)
    assert lay.max_count == drawn <= len(cams)
    plan_ax = fig.axes[0]
    cbar = plan_ax.child_axes  # the colour bar, an inset of the plan
    assert len(cbar) == 1
    lo, hi = cbar[0].get_ylim()
    assert hi == pytest.approx(drawn + 0.5)  # not 10
    fig.draw_without_rendering()
    assert cbar[0].get_window_extent().height <= plan_ax.get_window_extent().height
    assert not plan_ax.axison  # no frame around the floor (an L's notch is not the room)


def test_zones_named_and_north_arrow_drawn():
    room = load_room("rooms/l-shaped.toml")
    zone = Zone("entrance", shapely.box(1, 1, 4, 3))
    plain_fig, _ = plan_drawing(room, _cams(room, "n4"))
    texts = {t.get_text() for t in plain_fig.texts}
    assert "N" not in texts
    room = dataclasses.replace(room, zones=(zone,), north_deg=60.0)
    fig, _ = plan_drawing(room, _cams(room, "n4"))
    assert "N" in {t.get_text() for t in fig.texts}
    assert "entrance" in {t.get_text() for t in fig.axes[0].texts}
    legend = {t.get_text() for t in fig.legends[0].texts}
    assert "zone" in legend and any("blind floor" in s for s in legend)


def test_at_a_scale_the_bar_measures_true():
    room = load_room("rooms/retail-store.toml")
    s = printable_scale(room, 7.1, 10.0)
    assert s == 250  # 30 m wide + margins: 1:200 is 6.3 in, too wide with the colour bar
    fig, lay = plan_drawing(room, _cams(room, "n4"), scale=s)
    metres = lay.bar_length * METRES_PER_UNIT[room.units]
    assert lay.bar_mm == pytest.approx(metres * 1000 / s, rel=1e-9)
    assert tuple(fig.get_size_inches()) == pytest.approx((lay.width_in, lay.height_in))


def test_density_bands_follow_the_dori_edges():
    d = np.array([0, 24.9, 25, 62.4, 62.5, 124, 125, 249, 250, 1e4])
    assert density_bands(d).tolist() == [0, 0, 1, 1, 2, 2, 3, 3, 4, 4]


def test_labels_clear_the_colour_bar():
    """The retail recommendation's corner camera w3 sits beside the colour bar: its label must not
    cross the bar or its caption (it did in the standard-fidelity retail report)."""
    from occplan.model.options import option_room

    room = option_room(load_room("rooms/retail-store.toml"))
    ids = ["w1/bullet-4k/12", "w2/dome-1080p/90", "w3/dome-1080p", "w5/-141", "w8/dome-1080p",
           "w9", "w10/bullet-4k/-77", "w11", "a1/h3", "a3/h3"]  # fmt: skip
    cams = Cameras.from_mounts([room.mount(m) for m in ids])
    fig, lay = plan_drawing(room, cams)
    fig.draw_without_rendering()
    (cbar,) = fig.axes[0].child_axes
    box = cbar.get_tightbbox().extents / fig.dpi
    for label in lay.labels:
        assert not _overlap(label, tuple(box)), (label, box)
