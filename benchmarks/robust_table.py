"""Visual-hull priors with and without robust priors, against none (issue 16's "Must show"): reads a
results store and prints, per (room, N, M), none, VH plain and VH robust (RMSE_tr means over runs),
the paired differences VH - none per world seed with 95% intervals (`t_interval(signed=True)`), and
whether each upper bound is at most +5% of none. Perfect-prior runs in the store are listed too
(RMSE_tr and recoveries per run by particle count L and robust setting).

    S="--store /tmp/j1/store.sqlite -m 10,40,60 -r 5 -t 2000 -w 2"
    occplan sweep rooms/paper-sim-open.toml -c "n2;n4;n8" -p none,visual-hull $S
    occplan sweep rooms/paper-sim-open.toml -c "n2;n4;n8" -p visual-hull --robust-priors $S
    (the same for rooms/paper-sim.toml)
    python benchmarks/robust_table.py /tmp/j1/store.sqlite [--steps 2000] [--old OLD_STORE]

`--old OLD_STORE`: another store's robust runs (an earlier robust model) beside, as "old robust"
(its mean and its paired difference to this store's none).

Runs are paired by world seed; where a seed was run under several model versions the newest run is
used, and the versions are printed.
"""

from __future__ import annotations

import argparse
import math
from collections import defaultdict

from occplan.engine.stats import t_interval
from occplan.engine.store import ResultStore

OPTION_FIELDS = ("robust_priors", "occlusion_region", "erf", "shadow_share")


def _variant(options: dict) -> str:
    """'' for the default tracker, else the options off their default as text."""
    return ",".join(f"{k}={options[k]}" for k in sorted(options))


def _load(path: str, steps: int) -> dict:
    """(room, N, M, prior, particles, variant) -> {seed: (created, rmse_tr, recoveries, version)}."""
    table: dict = defaultdict(dict)
    with ResultStore(path) as st:
        for row in st.rows():
            if row["steps"] != steps:
                continue
            cfg, res = row["config"], row["result"]
            key = (
                row["room_name"],
                len(cfg["cameras"]),
                row["n_occluders"],
                row["prior"],
                row["particles"],
                _variant(cfg.get("tracker_options") or {}),
            )
            new = (row["created"], res["rmse_tr"], res.get("recoveries", 0), row["model_version"])
            old = table[key].get(row["seed"])
            if old is None or new[0] > old[0]:
                table[key][row["seed"]] = new
    return table


def _fmt(iv) -> str:
    return f"{iv.mean:+.3f} [{iv.lower:+.3f}, {iv.upper:+.3f}]"


def _mean(runs: dict) -> float:
    return sum(v[1] for v in runs.values()) / len(runs) if runs else math.nan


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("store")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--particles", type=int, default=1000)
    ap.add_argument("--old", help="a store whose robust runs are shown beside as 'old robust'")
    args = ap.parse_args()
    table = _load(args.store, args.steps)
    old = _load(args.old, args.steps) if args.old else {}
    versions = sorted({v[3] for runs in table.values() for v in runs.values()})
    print(f"store {args.store}: steps {args.steps}, model versions {', '.join(versions)}")
    rows = sorted({k[:3] for k in table if k[3] == "none" and k[4] == args.particles})
    header = "| N | M | runs | none | VH | VH robust | VH - none | <= +5%? | VH robust - none | <= +5%? |"
    if args.old:
        header += " old robust - none | <= +5%? |"
    last = None
    for room, n, m in rows:
        if room != last:
            print(f"\n{room}:\n\n{header}\n" + "|---" * (header.count("|") - 1) + "|")
            last = room
        none = table[(room, n, m, "none", args.particles, "")]
        plain = table.get((room, n, m, "visual-hull", args.particles, ""), {})
        robust = table.get((room, n, m, "visual-hull", args.particles, "robust_priors=True"), {})
        variants = [plain, robust]
        if args.old:
            variants.append(
                old.get((room, n, m, "visual-hull", args.particles, "robust_priors=True"), {})
            )
        cells = [str(n), str(m)]
        base = _mean(none)
        counts = []
        diffs = []
        for vh in variants:
            seeds = sorted(set(none) & set(vh))
            counts.append(len(seeds))
            if not seeds:
                diffs += ["-", "-"]
                continue
            iv = t_interval([vh[s][1] - none[s][1] for s in seeds], signed=True)
            ok = iv.upper <= 0.05 * _mean({s: none[s] for s in seeds})
            diffs += [_fmt(iv), "yes" if ok else "no"]
        cells += [
            "/".join(map(str, counts[:2])),
            f"{base:.3f}",
            f"{_mean(plain):.3f}" if plain else "-",
            f"{_mean(robust):.3f}" if robust else "-",
            *diffs,
        ]
        print("| " + " | ".join(cells) + " |")
    perfect = sorted(k for k in table if k[3] == "perfect")
    if perfect:
        print("\nperfect priors: RMSE_tr mean [95%], recoveries per run")
        for key in perfect:
            runs = table[key]
            iv = t_interval([v[1] for v in runs.values()])
            rec = [v[2] for v in runs.values()]
            print(
                f"{key[0]} N={key[1]} M={key[2]} L={key[4]} {key[5] or 'plain'}: "
                f"{iv.mean:.3f} [{iv.lower:.3f}, {iv.upper:.3f}] over {len(runs)} runs; "
                f"recoveries {rec}"
            )


if __name__ == "__main__":
    main()
