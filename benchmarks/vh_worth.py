"""Is the visual hull a prior worth having? Reads a sweep's JSON and places the visual-hull runs on
the Gaussian σ_v curve (docs/reproduction.md, "Visual-hull priors").

For each (camera set, M): the curve RMSE_tr(RMSE_occ) through perfect (RMSE_occ = 0), the sigma-v=S
modes and none (RMSE_occ = RMSE_max), fitted non-decreasing (isotonic least squares, so run noise
cannot make a worse prior look better); the visual hull's RMSE_tr read off it is the equivalent
RMSE_occ, the accuracy Gaussian priors would need to track as well. Runs r of every prior share
the world seed (common random numbers), so the paired difference VH - none per run is printed too.

    occplan sweep rooms/paper-sim-open.toml -c "n2;n4;n8" -m 10,40,60 -r 2 -t 500 \\
        -p none,perfect,sigma-v=2,sigma-v=4,sigma-v=8,sigma-v=16,sigma-v=32,visual-hull -o OUT
    python benchmarks/vh_worth.py OUT/sweep.json
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict

import numpy as np
from scipy.optimize import isotonic_regression


def equivalent_rmse_occ(occ: np.ndarray, tr: np.ndarray, target: float) -> str:
    """RMSE_occ at which the isotonic curve through (occ, tr) reaches `target`, as text."""
    order = np.argsort(occ)
    occ, fit = occ[order], isotonic_regression(tr[order]).x  # non-decreasing least squares
    if target <= fit[0]:
        return "0 (as perfect)"
    if target >= fit[-1]:
        return "RMSE_max (as none)"
    # first crossing on the piecewise-linear fitted curve
    k = int(np.argmax(fit >= target))
    x0, x1, y0, y1 = occ[k - 1], occ[k], fit[k - 1], fit[k]
    return f"{x0 + (target - y0) * (x1 - x0) / max(y1 - y0, 1e-12):.1f}"


def main(path: str) -> None:
    doc = json.load(open(path))
    groups: dict[tuple, dict[str, dict]] = defaultdict(dict)
    for c in doc["configurations"]:
        groups[(c["n_cameras"], c["label"], c["occluders"])][c["prior"]] = c
    print(f"{doc['room']}, {doc['steps']} steps, L = {doc['particles']}")
    print(
        "| N | M | none | sigma-v=8 | perfect | visual hull | VH - none, per run "
        "| equivalent RMSE_occ | VH RMSE_occ (nearest) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for (n, _label, m), by in sorted(groups.items()):
        if "visual-hull" not in by:
            continue
        curve = [c for p, c in by.items() if p != "visual-hull"]
        occ = np.array([c["rmse_occ"] for c in curve])
        tr = np.array([c["rmse_tr"] for c in curve])
        vh = by["visual-hull"]
        paired = ""
        if "none" in by:
            d = np.subtract(vh["rmse_tr_runs"], by["none"]["rmse_tr_runs"])
            paired = " ".join(f"{x:+.2f}" for x in d)

        def cell(p: str, by=by) -> str:
            return f"{by[p]['rmse_tr']:.2f}" if p in by else "-"

        print(
            f"| {n} | {m} | {cell('none')} | {cell('sigma-v=8')} | {cell('perfect')} "
            f"| {vh['rmse_tr']:.2f} | {paired} "
            f"| {equivalent_rmse_occ(occ, tr, vh['rmse_tr'])} | {vh['rmse_occ']:.1f} |"
        )


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "sweep.json")
