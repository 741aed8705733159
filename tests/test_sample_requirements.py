"""The facility sample rooms' [requirements] and [[zones]] can be met (issue 14).

Default suite: for every facility room, one option per mount (a deployment a building can have)
meets every geometric requirement on the static coverage map: the blind share, K-coverage, each
zone's min_cameras and each zone's share seen at its DORI pixel density of at least its
dori_probability (the ceiling of the simulated DORI probability: people can only lower it).
Slow: a small plan's recommendation, re-simulated on fresh seeds from its deployment.toml, meets
what the plan claims (benchmarks/verify_recommendations.py does it at the paper's length).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from occplan.model.coverage import check_coverage, coverage_grid, coverage_map, coverage_summary
from occplan.model.options import deployment_room, option_room, sites
from occplan.model.requirements import Zone
from occplan.model.room import Room, load_room

FACILITY_ROOMS = ("retail-store", "airport-lounge", "l-shaped")


def _room(rooms_dir: Path, name: str) -> Room:
    return load_room(rooms_dir / f"{name}.toml")


def witness(room: Room) -> tuple[str, ...]:
    """One option per mount, built greedily: every mount starts at its first option; for each zone
    in the file's order, while the zone misses its min_cameras or its share at its pixel density,
    the option of a mount not yet fixed that does most for the zone (least camera count, then
    share) replaces that mount's choice, and the mount is fixed."""
    opts = option_room(room)
    cov = coverage_map(opts, "all", coverage_grid(opts))
    column = {c: i for i, c in enumerate(cov.camera_ids)}
    site_of = {m.id: m.site_id for m in opts.mounts}
    chosen = {site: ids[0] for site, ids in sites(room).items()}
    fixed: set[str] = set()

    def score(z: Zone, picks: dict[str, str]) -> tuple[int, float]:
        cols = [column[c] for c in picks.values()]
        share = 1.0 if z.px_per_m is None else cov.zone_density_share(z, z.px_per_m, cols)
        return cov.zone_min_cameras(z, cols), share

    def met(z: Zone) -> bool:
        k, share = score(z, chosen)
        return k >= (z.min_cameras or 0) and (z.px_per_m is None or share >= z.dori_probability)

    for z in room.zones:
        while not met(z) and len(fixed) < len(chosen):
            best = max(
                (c for c in cov.camera_ids if site_of[c] not in fixed),
                key=lambda c: score(z, chosen | {site_of[c]: c}),
            )
            chosen[site_of[best]] = best
            fixed.add(site_of[best])
    return tuple(chosen.values())


@pytest.mark.parametrize("name", FACILITY_ROOMS)
def test_facility_room_requirements_are_geometrically_meetable(rooms_dir: Path, name: str) -> None:
    room = _room(rooms_dir, name)
    assert not room.requirements.is_empty, f"{name} sets no [requirements]"
    assert room.zones, f"{name} has no [[zones]]"
    deployment = deployment_room(room, witness(room))
    summary = coverage_summary(deployment, "all")
    missed = [c for c in check_coverage(deployment, summary) if not c.met]
    assert not missed, f"{name}: {missed}"
    for z in room.zones:
        if z.px_per_m is not None:
            share = summary.zones[z.name].density_share
            assert share >= z.dori_probability, (
                f"{name}: zone {z.name!r} is seen at {z.px_per_m:g} px/m on {share:.0%} of its"
                f" floor, below its dori_probability {z.dori_probability:.0%}"
            )


@pytest.mark.slow
def test_a_small_plans_recommendation_holds_on_fresh_seeds(tmp_path: Path, rooms_dir: Path) -> None:
    """The l-shaped room (the smallest) at quick fidelity: re-simulate the recommendation from
    DIR/deployment.toml on seeds the plan never used (4 runs x 1000 steps) and check each
    simulated requirement the plan claims by its one-sided 95% bound; regions confirms the
    geometric ones."""
    from typer.testing import CliRunner

    from occplan.cli import app
    from occplan.engine.stats import t_interval

    runner = CliRunner()
    report = tmp_path / "report"
    store = tmp_path / "store.sqlite"
    res = runner.invoke(
        app,
        ["plan", str(rooms_dir / "l-shaped.toml"), "--fidelity", "quick", "--report", str(report),
         "--store", str(store), "--json"],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    deployment = report / "deployment.toml"
    room = load_room(deployment)
    track = runner.invoke(
        app,
        ["track", str(deployment), "--cameras", "all", "--runs", "4", "--steps", "1000",
         "--seed", "7919", "--json"],
    )  # fmt: skip
    assert track.exit_code == 0, track.output
    runs = json.loads(track.stdout)
    runs = runs["runs"] if isinstance(runs, dict) else runs
    rmse = [r["rmse"] for r in runs]
    upper = t_interval(rmse, 0.95, two_sided=False).upper
    assert room.requirements.target_rmse is not None
    assert upper <= room.requirements.target_rmse, (rmse, upper)
    regions = runner.invoke(app, ["regions", str(deployment), "--json"])
    assert regions.exit_code == 0, regions.output
    doc = json.loads(regions.stdout)
    assert math.isfinite(doc["coverage"]["blind_fraction"])
    blind = room.requirements.max_blind_fraction
    assert blind is None or doc["coverage"]["blind_fraction"] <= blind
