"""The likelihood with mounting heights against the 2-D likelihood, side by side (issue 13's 1.1x).

    python benchmarks/bench_likelihood_heights.py

One likelihood evaluation (eqs. 3-6) of L = 1000 particles, N = 4 cameras, M = 40 Gaussian priors
(general and isotropic covariances) on paper-sim-open, in one process: the paper's 2-D sight line
(span None) against shortened ones (people block from t0 on: the 2.5-D rectangle A_s(x) of eq. 4).
Prints the best of 15 x 30 evaluations in ms (process time) and the ratio to 2-D.
"""

from __future__ import annotations

import time

import numpy as np

from occplan.model.bundled import bundled_rooms
from occplan.model.camera import Cameras, project
from occplan.model.room import load_room, select_mounts
from occplan.model.visibility import build_visibility
from occplan.tracking.likelihood import GaussianOccluders, Likelihood


def main() -> None:
    room = load_room(bundled_rooms()["paper-sim-open"])
    cams = Cameras.from_mounts(select_mounts(room, "n4"))
    vis = build_visibility(room, cams)
    rng = np.random.default_rng(3)
    pts = np.array([50.0, 40.0]) + rng.normal(0, 4.7, (1000, 2))
    mu = rng.uniform(0, 100, (40, 2))
    a = rng.normal(size=(40, 2, 2)) * rng.uniform(1, 5, (40, 1, 1))
    covs = {
        "general": a @ np.swapaxes(a, 1, 2),
        "isotropic": np.eye(2)[None] * rng.uniform(2, 30, (40, 1, 1)),
    }
    z = project(cams, np.array([[50.0, 40.0]]))[0]
    z[[1, 3]] = np.nan  # two cameras report the object hidden
    spans = {
        "2-D": None,
        "t0 = 1e-9": (np.full(4, 1e-9), np.ones(4)),
        "t0 = 0.68": (np.full(4, 0.68), np.ones(4)),
    }
    best: dict[tuple[str, str], float] = {}
    for _round in range(3):  # interleave the cases, so drift of the machine hits each alike
        for sname, span in spans.items():
            like = Likelihood(cams, 3.33, visibility=vis, span=span)
            visible = like.visible(pts)
            for cname, c in covs.items():
                occ = like.occlusion(GaussianOccluders, mu, c)
                like.log_likelihood(pts, z, occ, visible)
                for _ in range(5):
                    t0 = time.process_time()
                    for _ in range(30):
                        like.log_likelihood(pts, z, occ, visible)
                    dt = (time.process_time() - t0) / 30
                    key = (sname, cname)
                    best[key] = min(best.get(key, np.inf), dt)
    print("| sight line | priors | ms per evaluation | ratio to 2-D |")
    print("|---|---|---|---|")
    for (sname, cname), dt in best.items():
        print(f"| {sname} | {cname} | {dt * 1e3:.3f} | {dt / best[('2-D', cname)]:.2f} |")


if __name__ == "__main__":
    main()
