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
import subprocess
from pathlib import Path

import pytest

from occplan.engine.stats import t_interval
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


def _occplan(*args: str) -> dict:
    res = subprocess.run(["occplan", *args], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-500:]
    return json.loads(res.stdout)


#: guarantee kind -> (one run's value in `track --json`, judged by its lower bound)
SIMULATED = {
    "rmse_tr": (lambda run, zone: run["rmse_tr"], False),
    "p95_error": (lambda run, zone: run["p95_error"], False),
    "track_loss": (lambda run, zone: run["track_loss"], False),
    "zone_rmse": (lambda run, zone: run["zones"][zone]["rmse"], False),
    "zone_p95": (lambda run, zone: run["zones"][zone]["p95"], False),
    "zone_dori": (lambda run, zone: run["zones"][zone]["dori_probability"], True),
}


@pytest.mark.slow
def test_a_small_plans_recommendation_holds_on_fresh_seeds(tmp_path: Path, rooms_dir: Path) -> None:
    """The l-shaped room (the smallest) at quick fidelity: re-simulate the recommendation from
    DIR/deployment.toml on seeds the plan never used (4 runs x 1000 steps, one `track` per seed)
    and check each simulated requirement the plan claims met by its one-sided 95% bound; `regions`
    on the deployment confirms the geometric ones."""
    report = tmp_path / "report"
    plan = _occplan(
        "plan", str(rooms_dir / "l-shaped.toml"), "--fidelity", "quick", "--report", str(report),
        "--store", str(tmp_path / "store.sqlite"), "--json",
    )  # fmt: skip
    assert plan["feasible"]
    deployment = str(report / "deployment.toml")
    crowd = str(max(plan["occluders"]))
    sims = [
        _occplan("track", deployment, "--cameras", "all", "--runs", "1", "--steps", "1000",
                 "--seed", str(7919 + r), "-m", crowd, "--json")
        for r in range(4)
    ]  # fmt: skip
    claimed = [g for g in plan["guarantees"] if g["required"] is not None and g["met"]]
    assert any(g["kind"] == "rmse_tr" for g in claimed)
    for g in claimed:
        if g["kind"] not in SIMULATED:
            continue
        value, probability = SIMULATED[g["kind"]]
        iv = t_interval([value(s, g["zone"]) for s in sims], 0.95, two_sided=False)
        if probability:
            assert iv.lower >= g["required"], (g, iv)
        else:
            assert iv.upper <= g["required"], (g, iv)
    checks = _occplan("regions", deployment, "--json")["coverage"]["checks"]
    assert checks and all(c["met"] for c in checks), checks
