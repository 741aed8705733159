"""The planner's candidates as (mount, option) pairs (issue 14): at most one camera per physical
mount in the relaxation, the rounding and the swaps; the geometric requirements (a zone's pixel
density, the blind floor) met by repair and filter before any simulation; a room without options
and requirements gives the candidates it gave before."""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest
from shapely.geometry import box

from occplan.model.requirements import Coverage, Requirements, Zone
from occplan.model.room import Mount, load_room
from occplan.planning import candidates, coverage_check, placement

ROOMS = Path(__file__).resolve().parent.parent / "rooms"
GOLDEN = Path(__file__).resolve().parent / "golden"
#: A 4K catalogue model: 60 degrees over 3840 px, f = 3325 px, twice the wide model's price.
TELE = dict(fov_deg=60.0, image_width_px=3840.0, cost=2.0, model_id="tele")
#: The door zone in front of c2 (at (50, 0)): 8-16.5 units away, inside the tele's FOV.
DOOR = box(46, 8, 54, 16)


def option_room(tele_at: str = "c2", **room_changes):
    """paper-sim with every mount split into two options of one site: "wide" (the room's fit) and
    "turned" (the same camera aimed 100 degrees off, away from the centre); mount `tele_at` has a
    third option, "tele" (TELE aimed at the door zone)."""
    room = load_room(ROOMS / "paper-sim.toml")
    mounts = []
    for m in room.mounts:
        mounts.append(dataclasses.replace(m, id=f"{m.id}/wide", site=m.id))
        turned = m.heading + math.radians(100)
        mounts.append(dataclasses.replace(m, id=f"{m.id}/turned", heading=turned, site=m.id))
        if m.id == tele_at:
            x, y = m.position
            aim = math.atan2(12 - y, 50 - x)
            tele = dataclasses.replace(m.model, **TELE)
            mounts.append(Mount(f"{m.id}/tele", m.position, aim, tele, site=m.id))
    return dataclasses.replace(room, mounts=tuple(mounts), camera_sets={}, **room_changes)


@pytest.fixture(scope="module")
def model():
    return placement.information_model(option_room(), 40, n_grid=60)


def _feasible_sets(model, n):
    """Every n-set with at most one camera per site."""
    for combo in itertools.combinations(range(len(model.mounts)), n):
        if model.fits(combo):
            yield combo


def test_sites_group_the_options_of_one_mount(model):
    assert model.n_sites == 8 and len(model.mounts) == 17 and model.has_options
    assert model.fits(model.index(["c1/wide", "c2/tele"]))
    assert not model.fits(model.index(["c2/wide", "c2/tele"]))


@pytest.mark.parametrize("n", [2, 3])
def test_selection_puts_one_camera_per_mount_and_its_bound_holds_for_every_deployment(model, n):
    sel = placement.select_cameras(model, n)
    assert model.fits(sel.indices) and len(sel.indices) == n
    best = max(model.objective(c) for c in _feasible_sets(model, n))
    assert sel.value <= best + 1e-9 <= sel.bound + 1e-6
    # the relaxed point obeys the site constraint too
    z = np.asarray(sel.z)
    assert np.all(np.bincount(model.site_of, z) <= 1 + 1e-6)
    assert sel.value >= best - 0.05  # rounding + swaps land near the best deployment


def test_a_swap_may_change_a_mounts_option(model):
    start = model.index(["c1/turned", "c3/turned", "c5/turned"])
    sel, swaps = placement.improve_by_swaps(model, start)
    assert swaps > 0 and model.fits(sel)
    assert model.objective(sel) > model.objective(start)
    chosen = [model.mounts[i].id for i in sel]
    assert any(c.endswith("/wide") for c in chosen)


def test_the_site_projection_is_the_euclidean_projection():
    rng = np.random.default_rng(3)
    site_of = np.array([0, 0, 0, 1, 1, 2, 3, 3])
    for _ in range(5):
        z0 = rng.normal(0.4, 0.5, size=8)
        got = placement._project_sites(z0, 3, site_of)
        z = cp.Variable(8)
        groups = (site_of[None, :] == np.arange(4)[:, None]).astype(float)
        cons = [cp.sum(z) == 3, z >= 0, z <= 1, groups @ z <= 1]
        cp.Problem(cp.Minimize(cp.sum_squares(z - z0)), cons).solve()
        np.testing.assert_allclose(got, z.value, atol=1e-5)


def test_loss_ranking_and_best_addition(model):
    ids = ["c1/wide", "c3/wide", "c5/wide", "c7/wide"]
    ranking = placement.loss_ranking(model, ids)
    assert sorted(c for c, _ in ranking) == sorted(ids)
    values = [v for _, v in ranking]
    assert values == sorted(values, reverse=True)
    for cam, v in ranking:
        assert v == pytest.approx(model.predicted_rmse(model.index([i for i in ids if i != cam])))
    add, rmse = placement.best_addition(model, ids)
    assert model.mounts[int(model.index([add])[0])].site_id not in {"c1", "c3", "c5", "c7"}
    free = [m.id for m in model.mounts if m.site_id in {"c2", "c4", "c6", "c8"}]
    best = max(free, key=lambda f: model.objective(model.index([*ids, f])))
    assert add == best and rmse < model.predicted_rmse(model.index(ids))


# ---------------------------------------------------------------------------------------------
# The geometric requirements
# ---------------------------------------------------------------------------------------------


def door_room():
    """Only c2/tele sees the door zone at 100 px/m (the wide model gives f / d <= 320 / 8)."""
    zone = Zone("door", DOOR, min_px_per_m=100.0, dori_probability=0.9)
    return option_room(zones=(zone,))


def test_only_the_tele_option_meets_the_doors_pixel_density():
    room = door_room()
    model = placement.information_model(room, 40, n_grid=60)
    cov = coverage_check.candidate_coverage(model)
    meets = [
        m.id
        for i, m in enumerate(model.mounts)
        if not coverage_check.shortfalls(cov, room.requirements, room.zones, [i])
    ]
    assert meets == ["c2/tele"]


@pytest.mark.parametrize("n", [2, 3, 4])
def test_the_optimised_candidate_meets_the_zone_requirement_when_a_deployment_can(n):
    room = door_room()
    geometry = candidates.placements(room, 40, [n], n_grid=60)
    sel = geometry.selections[n]
    assert "c2/tele" in sel.mount_ids and geometry.model.fits(sel.indices)
    # without the requirement the optimiser does not choose it: the repair did
    plain = candidates.placements(option_room(), 40, [n], n_grid=60)
    assert "c2/tele" not in plain.selections[n].mount_ids
    # every candidate kept meets it; the ones dropped say why
    assert geometry.candidates and all("c2/tele" in c.mounts for c in geometry.candidates)
    assert geometry.rejected and all(
        set(r.shortfalls) == {"zone door: dori"} for r in geometry.rejected
    )


def test_the_repairs_tables_give_the_coverage_maps_shortfalls():
    zones = (
        Zone("door", DOOR, min_px_per_m=100.0, min_cameras=2),
        Zone("corner", box(0, 0, 30, 30), min_cameras=1, dori="detect", dori_probability=0.5),
    )
    need = Requirements(max_blind_fraction=0.01, min_coverage=Coverage(cameras=3, fraction=0.5))
    room = option_room(zones=zones, requirements=need)
    model = placement.information_model(room, 40, n_grid=60)
    cov = coverage_check.candidate_coverage(model)
    tables = coverage_check.ShortfallTables(cov, need, zones)
    rng = np.random.default_rng(0)
    for n in (1, 2, 4, 6):
        for _ in range(4):
            sel = np.sort(rng.choice(len(model.mounts), n, replace=False))
            want = coverage_check.total_shortfall(model, cov, sel)
            assert tables.total(sel) == pytest.approx(want, abs=1e-9)


def test_when_no_deployment_meets_the_requirement_the_candidates_stay():
    """Without the tele option nothing reaches the door's density: the candidates are kept for the
    race to judge (and the plan to show the best achievable), none is dropped."""
    zone = Zone("door", DOOR, min_px_per_m=100.0, dori_probability=0.9)
    room = option_room(tele_at="none", zones=(zone,))
    geometry = candidates.placements(room, 40, [2, 3], n_grid=60)
    assert geometry.rejected == () and {c.n_cameras for c in geometry.candidates} == {2, 3}
    assert all(
        coverage_check.shortfalls(
            geometry.coverage, room.requirements, room.zones, geometry.model.index(c.mounts)
        )
        for c in geometry.candidates
    )


def test_the_k_coverage_requirement_is_met_by_repair():
    """Two cameras must see as much floor twice as the best pair does (brute force over every
    deployment): the best-information pair misses it, the repaired optimised pair meets it."""
    room = option_room()
    model = placement.information_model(room, 40, n_grid=60)
    cov = coverage_check.candidate_coverage(model)
    most = max(cov.k_fraction(2, list(c)) for c in _feasible_sets(model, 2))
    plain = placement.select_cameras(model, 2)
    assert cov.k_fraction(2, list(plain.indices)) < most - 0.01  # the requirement binds
    need = Requirements(min_coverage=Coverage(cameras=2, fraction=most - 1e-9))
    geometry = candidates.placements(dataclasses.replace(room, requirements=need), 40, [2], 60)
    sel = geometry.selections[2]
    assert geometry.model.fits(sel.indices)
    assert geometry.coverage.k_fraction(2, list(sel.indices)) >= most - 1e-9


def test_each_n_has_a_candidate_of_the_cheapest_options():
    """Every mount can take a dearer 1920-px model of the same aim (3x the focal length, cost 3):
    the information objective takes it everywhere, the cheapest-options candidate costs N."""
    room = load_room(ROOMS / "paper-sim.toml")
    hd = dataclasses.replace(room.mounts[0].model, image_width_px=1920.0, cost=3.0, model_id="hd")
    mounts = []
    for m in room.mounts:
        mounts.append(dataclasses.replace(m, id=f"{m.id}/base", site=m.id))
        mounts.append(dataclasses.replace(m, id=f"{m.id}/hd", model=hd, site=m.id))
    room = dataclasses.replace(room, mounts=tuple(mounts), camera_sets={})
    geometry = candidates.placements(room, 40, [2, 4], n_grid=60)
    for n in (2, 4):
        assert all(i.endswith("/hd") for i in geometry.selections[n].mount_ids)
        cheap = [c for c in geometry.candidates if candidates.CHEAPEST in c.sources]
        (c,) = [c for c in cheap if c.n_cameras == n]
        assert c.camera_cost == n and all(i.endswith("/base") for i in c.mounts)
        dear = min(c.camera_cost for c in geometry.candidates if "optimised" in c.sources)
        assert dear == 3 * 2  # the plain optimised set of N = 2 costs three times as much


# ---------------------------------------------------------------------------------------------
# A room without options and requirements: the candidates of before
# ---------------------------------------------------------------------------------------------


def test_a_room_without_options_gives_the_readme_plans_candidates():
    """The README plan's camera sets (tests/golden/plan_quick.json): the same mounts, sources and
    predicted RMSE for every N, and no site constraint in the relaxation."""
    golden = json.loads((GOLDEN / "plan_quick.json").read_text())
    want = {
        (tuple(c["mounts"]), tuple(c["camera_sources"]), round(c["predicted_rmse"], 9))
        for c in golden["configurations"]
    }
    room = load_room(ROOMS / "paper-sim.toml")
    ns = sorted({len(m) for m, _, _ in want})
    geometry = candidates.placements(room, golden["occluders"][0], ns)
    got = {(c.mounts, c.sources, round(c.predicted_rmse, 9)) for c in geometry.candidates}
    assert got == want
    assert not geometry.model.has_options and geometry.coverage is None
    assert geometry.rejected == ()
    assert len(placement._shared_sites(geometry.model)) == 0
