"""A plan of a room whose mounts have options (issue 14): the candidates are (mount, option) pairs,
the recommendation takes at most one option per mount, the plan JSON names each camera's chosen
model, heading and height, and deployment.toml installs exactly those."""

from __future__ import annotations

import math

from planner_fakes import FakeEvaluator

from occplan.model.options import deployment_toml
from occplan.model.room import load_room, room_from_dict
from occplan.output.report import deployment_of
from occplan.output.serialise import plan_to_dict
from occplan.planning.plan import plan


def options_room():
    doc = {
        "format": "occplan-room/1",
        "name": "options",
        "units": "m",
        "floor": {"outline": [[0, 0], [12, 0], [12, 9], [0, 9]]},
        "crowd": {"count": 4},
        "camera_model": {"image_width_px": 1920, "cost": 300},
        "camera_models": [
            {"id": "wide", "name": "Dome 1080p"},
            {"id": "tele", "name": "Bullet 4K", "fov_deg": 40, "image_width_px": 3840, "cost": 700},
        ],
        "mounts": [
            {"id": "m1", "position": [0, 0], "aim_at": [6, 4.5], "models": ["wide", "tele"]},
            {"id": "m2", "position": [12, 9], "aim_at": [6, 4.5], "models": ["wide", "tele"]},
            {"id": "m3", "position": [12, 0], "models": ["wide"], "headings_deg": [135, 90]},
            {"id": "m4", "position": [0, 9], "aim_at": [6, 4.5]},
        ],
    }
    return room_from_dict(doc, source="options.toml")


def test_a_plan_of_mount_options_takes_one_option_per_mount_and_deploys_it(tmp_path):
    room = options_room()
    p = plan(room, 50.0, 4, evaluator=FakeEvaluator(), n_grid=40, max_cameras=3)
    assert len(room.mounts) == 4 and len(p.room.mounts) == 7  # one candidate per option
    assert p.goal.max_cameras == 3 and p.site_room is room
    for c in p.configurations:
        sites = [p.room.mount(i).site_id for i in c.mounts]
        assert len(sites) == len(set(sites))  # at most one option per mount
    rec = p.chosen
    assert rec is not None
    doc = plan_to_dict(p)
    dep = {d["camera"]: d for d in doc["deployment"]}
    assert list(dep) == list(rec.mounts)
    for cid in rec.mounts:
        m = p.room.mount(cid)
        assert dep[cid]["mount"] == m.site_id and dep[cid]["model_id"] == m.model.model_id
        assert math.isclose(dep[cid]["heading_deg"], math.degrees(m.heading), abs_tol=1e-6)
    path = tmp_path / "deployment.toml"
    path.write_text(deployment_toml(deployment_of(p)), encoding="utf-8")
    built = load_room(path)
    assert built.mount_ids == tuple(d["mount"] for d in doc["deployment"])
    for m in built.mounts:
        chosen = p.room.mount(next(c for c in rec.mounts if p.room.mount(c).site_id == m.id))
        assert m.model.model_id == chosen.model.model_id and m.model.cost == chosen.model.cost
        assert not m.options
