"""What the catalogue and aim options save (issue 14): each facility room planned twice with the same
[requirements] and zones, at the same fidelity and seed:

- with options: the room file as it is (each mount a set of model x aim x height options);
- one model, one aim: each mount's first option only (the room with the options dropped: today's
  planning of one fixed fit per mount).

Prints per room the recommendation's cost of each, the saving, what the recommendation with
options chose (mount/option ids), whether each met the requirements, the options per mount and
each plan's wall time. Each plan is `occplan plan ROOM --fidelity F --json` on a fresh results
store, so no run is reused; with --reports DIR a plan whose DIR/<room>-<options|flat>/plan.json
exists is read back (its time: the plan's own `seconds`).

    python benchmarks/options_savings.py                        # the three facility rooms, quick
    python benchmarks/options_savings.py --rooms l-shaped --fidelity quick --reports /tmp/plans
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from occplan.model.options import sites
from occplan.model.room import Room, load_room
from occplan.model.room_document import room_toml

ROOMS = Path(__file__).resolve().parent.parent / "rooms"
FACILITY_ROOMS = ("retail-store", "airport-lounge", "l-shaped")


def flat_room(room: Room) -> Room:
    """The room with every mount fixed at its first option (model, heading, height), no options."""
    mounts = tuple(
        replace(m, heading=m.options[0].heading, model=m.options[0].model, options=())
        if m.options
        else m
        for m in room.mounts
    )
    return replace(room, mounts=mounts)


def run_plan(path: Path, fidelity: str, workdir: Path, report: Path | None) -> tuple[dict, float]:
    """`occplan plan PATH --fidelity F --json` on a fresh store; (plan JSON, wall seconds)."""
    if report is not None and (report / "plan.json").exists():  # --reports of an earlier run
        doc = json.loads((report / "plan.json").read_text())
        return doc, doc["seconds"]
    cmd = ["occplan", "plan", str(path), "--fidelity", fidelity, "--json"]
    cmd += ["--store", str(workdir / f"{path.stem}.sqlite")]
    if report is not None:
        cmd += ["--report", str(report)]
    t0 = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    if res.returncode not in (0, 3):  # 3: nothing meets the target (the JSON says so)
        sys.exit(f"{' '.join(cmd)} failed ({res.returncode}): {res.stderr.strip()[-400:]}")
    doc = json.loads(res.stdout)
    if report is not None:  # verify_recommendations.py --reports reuses it
        (report / "plan.json").write_text(res.stdout)
    return doc, seconds


def _cost(doc: dict) -> float | None:
    rec = doc.get("recommendation")
    return None if not rec else rec.get("cost")


def _chosen(doc: dict) -> str:
    rec = doc.get("recommendation") or doc.get("best_achievable") or {}
    mounts = rec.get("mounts") or rec.get("camera_sources") or []
    return f"{rec.get('prior_mode', '?')}: " + " ".join(mounts)


def _report(reports: Path | None, name: str, tag: str) -> Path | None:
    return None if reports is None else reports / f"{name}-{tag}"


def _money(cost: float | None, currency: str) -> str:
    return "not met" if cost is None else f"{cost:,.0f} {currency}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rooms", nargs="*", default=list(FACILITY_ROOMS))
    ap.add_argument("--fidelity", default="quick")
    ap.add_argument("--reports", type=Path, help="write each plan's --report DIR under this folder")
    args = ap.parse_args()
    if args.reports is not None:
        args.reports.mkdir(parents=True, exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for name in args.rooms:
            room = load_room(ROOMS / f"{name}.toml")
            flat_path = work / f"{name}-flat.toml"
            flat_path.write_text(room_toml(flat_room(room).to_dict()))
            n_opts = [len(ids) for ids in sites(room).values() if len(ids) > 1]
            with_opts, t_opts = run_plan(
                ROOMS / f"{name}.toml", args.fidelity, work, _report(args.reports, name, "options")
            )
            flat, t_flat = run_plan(
                flat_path, args.fidelity, work, _report(args.reports, name, "flat")
            )
            rows.append((name, room, n_opts, with_opts, t_opts, flat, t_flat))
            print(
                f"{name}: planned in {t_opts:.0f} s with options, {t_flat:.0f} s without",
                flush=True,
            )
    print(f"\nfidelity {args.fidelity}; cost of the recommendation (installed, with priors)")
    print("| room | options per mount | cost with options | cost one model, one aim | saving |"
          " plan time with options | plan time without | recommendation with options |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    for name, room, n_opts, a, ta, b, tb in rows:
        ca, cb = _cost(a), _cost(b)
        cur = room.costs.currency
        saving = (
            f"{cb - ca:,.0f} {cur} ({(cb - ca) / cb:.0%})"
            if ca is not None and cb is not None
            else "n/a (a plan met nothing)"
        )
        per = f"{sum(n_opts) / len(n_opts):.1f} on {len(n_opts)} of {len(room.mounts)} mounts"
        print(f"| {name} | {per} | {_money(ca, cur)} | {_money(cb, cur)} | {saving} | {ta:.0f} s | {tb:.0f} s |"
              f" {_chosen(a)} |")  # fmt: skip


if __name__ == "__main__":
    main()
