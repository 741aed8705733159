"""Is the visual hull a prior worth having? Reads a sweep's CSV and places visual-hull runs on the
Gaussian σ_v curve (docs/reproduction.md, "Visual-hull priors").

For each (camera set, M): the curve RMSE_tr(RMSE_occ) through perfect (RMSE_occ = 0), the sigma-v=S
modes and none (RMSE_occ = RMSE_max), made non-decreasing (running maximum from the left, so run
noise cannot make a worse prior look better); the visual hull's RMSE_tr is read off it as the
equivalent RMSE_occ: the accuracy Gaussian priors would need to track as well.

    occplan sweep rooms/paper-sim-open.toml -c "n2;n4;n8" -m 10,40,60 -r 2 -t 500 \\
        -p none,perfect,sigma-v=2,sigma-v=4,sigma-v=8,sigma-v=16,sigma-v=32,visual-hull -o OUT
    python benchmarks/vh_worth.py OUT/sweep.csv
"""

from __future__ import annotations

import csv
import sys
from collections import defaultdict

import numpy as np


def equivalent_rmse_occ(occ: np.ndarray, tr: np.ndarray, target: float) -> str:
    """RMSE_occ at which the monotone curve (occ, tr) reaches `target`, as text."""
    order = np.argsort(occ)
    occ, tr = occ[order], np.maximum.accumulate(tr[order])
    if target <= tr[0]:
        return "<= 0 (as perfect)"
    if target > tr[-1]:
        return "> RMSE_max (worse than none)"
    return f"{np.interp(target, tr, occ):.1f}"


def main(path: str) -> None:
    rows = list(csv.DictReader(open(path, newline="")))
    groups: dict[tuple, dict[str, dict]] = defaultdict(dict)
    for r in rows:
        groups[(int(r["n_cameras"]), r["cameras"], int(r["occluders"]))][r["prior"]] = r
    print(
        "| N | M | none | sigma-v=8 | perfect | visual hull | VH RMSE_occ (nearest) "
        "| equivalent RMSE_occ | VH ms/step |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for (n, _cams, m), by in sorted(groups.items()):
        if "visual-hull" not in by:
            continue
        curve = [r for p, r in by.items() if p != "visual-hull"]
        occ = np.array([float(r["rmse_occ"]) for r in curve])
        tr = np.array([float(r["rmse_tr"]) for r in curve])
        vh = by["visual-hull"]

        def cell(p: str, by=by) -> str:
            return f"{float(by[p]['rmse_tr']):.2f}" if p in by else "-"

        print(
            f"| {n} | {m} | {cell('none')} | {cell('sigma-v=8')} | {cell('perfect')} "
            f"| {float(vh['rmse_tr']):.2f} | {float(vh['rmse_occ']):.1f} "
            f"| {equivalent_rmse_occ(occ, tr, float(vh['rmse_tr']))} "
            f"| {float(vh['ms_per_step']):.1f} |"
        )


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "sweep.csv")
