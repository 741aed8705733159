"""Tracker speed: ms per ASIR step and ns per likelihood term, against the plain NumPy reference.

For L = 1000 particles, M = 40 people and N = 2, 4, 8 cameras (camera sets n2, n4, n8) on
rooms/paper-sim-open.toml, with priors none, perfect and sigma-v=8:

- ms/step: one full filter step (two likelihood evaluations, resampling, propagation), CPU time
  of this process (time.process_time: the machine is shared, wall time would count others' work);
- lik ms: one likelihood evaluation (of the two per step) on clouds recorded from the run;
- ns/term: lik time / (L N M), a term being one (particle, camera, occluder) triple;
- ref x: the plain NumPy reference (tests/reference_likelihood.py) on the same clouds, same run,
  time ratio reference / fast;
- f4e4232: ms/step of the same filter on the kernel of f4e4232 (benchmarks/reference_kernel_f4e4232.py),
  stepped alternately with today's in the same process; ratio = f4e4232 / today; same = every step's
  estimate bit for bit equal.

Targets (issue 4): >= 10x the reference for sigma-v=8, <= 3 ms per step at N = 4 on one core, time
per step about linear in N (the paper's Fig. 13), never like 2^N. Issue 17: <= 1.0 ms per step at
N = 4, sigma-v=8, <= 2.5 ns per term, <= 2.0 ms per step with visual-hull priors
(docs/performance.md: the profile before and after).

    python benchmarks/bench_tracker.py [--steps 150] [--quick] [--priors none,perfect,sigma-v=8,visual-hull]

`--priors` picks the prior modes (visual-hull: general, non-isotropic Σ, the q rows' other path).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

import occplan.compiled  # noqa: F401 (numba's features, before the reference kernel is decorated)

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))

import reference_kernel_f4e4232 as today  # noqa: E402
import reference_likelihood as ref  # noqa: E402

from occplan.model.room import load_room  # noqa: E402
from occplan.model.scene import Scene  # noqa: E402
from occplan.model.world import simulate_world  # noqa: E402
from occplan.prior_spec import PriorMode  # noqa: E402
from occplan.priors.produce import make_priors  # noqa: E402
from occplan.seeding import stream  # noqa: E402
from occplan.tracking.filter import Tracker, TrackerSettings  # noqa: E402
from occplan.tracking.likelihood import GaussianOccluders, occlusion_model_for  # noqa: E402

# the reference's names of the occlusion model of each prior mode
REF_KIND = {PriorMode.NONE: "none", PriorMode.PERFECT: "perfect"}


def cpu() -> float:
    return time.process_time()


class TodayGaussian(GaussianOccluders):
    """GaussianOccluders with the kernel of f4e4232 (benchmarks/reference_kernel_f4e4232.py)."""

    def log_pattern(self, points, visible, seen, cams):
        p = self.priors
        return today.log_likelihood_pattern(
            points, visible, seen, cams, p.means, p.lam, p.major, p.iso,
            p.sigma_major, p.sqrt_alpha, 0.5 * self.diameter, self.zcut, self.exact,
        )  # fmt: skip


def as_today(occ):
    """The same step's occlusion model on today's kernel (other kinds unchanged)."""
    if isinstance(occ, GaussianOccluders):
        return TodayGaussian(occ.priors, occ.diameter, occ.exact, occ.zcut)
    return occ


def run(room, camset: str, prior: str, steps: int, warm: int, seed: int, ref_reps: int):
    scene = Scene(room, camset)
    cams, vis = scene.cameras, scene.visibility
    M = 40
    T = warm + steps
    trace = simulate_world(room, cams, M, T, seed, scene=scene)
    pri = make_priors(trace, prior, room, stream(seed, "priors"), scene=scene)
    kind = REF_KIND.get(pri.spec.mode, "gaussian")
    model = occlusion_model_for(pri.spec)
    settings = TrackerSettings()
    tr, tt = (
        Tracker(room, cams, settings, stream(seed, "tracker"), diameter=trace.diameter, scene=scene)
        for _ in range(2)
    )  # tt: the same filter on today's kernel (f4e4232), stepped alternately with tr
    step_prior = [tr.like.occlusion(model, *pri.at(t)) for t in range(T)]
    today_prior = [as_today(o) for o in step_prior]
    for t in range(warm):
        tr.step(trace.measurements[t], step_prior[t])
        tt.step(trace.measurements[t], today_prior[t])
    clouds = []
    spent = spent_today = 0.0
    same = True
    for t in range(warm, T):
        if len(clouds) < 8 and t % max(steps // 8, 1) == 0:
            clouds.append((tr.predicted(), trace.measurements[t], t))
        c0 = cpu()
        tr.step(trace.measurements[t], step_prior[t])
        c1 = cpu()
        tt.step(trace.measurements[t], today_prior[t])
        spent_today += cpu() - c1
        spent += c1 - c0
        same = same and np.array_equal(tr.estimate(), tt.estimate())
    ms_step = 1000.0 * spent / steps
    ms_today = 1000.0 * spent_today / steps
    # likelihood alone, fast and reference, on the same recorded clouds
    like = tr.like
    reps = 20
    c0 = cpu()
    for _ in range(reps):
        for pts, z, t in clouds:
            like.log_likelihood(pts, z, step_prior[t])
    lik_ms = 1000.0 * (cpu() - c0) / (reps * len(clouds))
    c0 = cpu()
    n_ref = 0
    worst = 0.0
    for _ in range(ref_reps):
        for pts, z, t in clouds:
            means, covs = pri.at(t)
            visible = vis.sees(pts)
            b = ref.log_likelihood(
                pts, z, cams, kind, means, covs, trace.diameter, visible, erf=ref.erf_fast_np
            )
            n_ref += 1
            a = like.log_likelihood(pts, z, step_prior[t])
            top = np.max(b)
            if np.isfinite(top):
                fa, fb = np.exp(a - top), np.exp(b - top)
                big = fb > 1e-13
                if big.any():
                    worst = max(worst, float(np.max(np.abs(fa[big] - fb[big]) / fb[big])))
    # the comparison's own fast call is small next to the reference; subtract it
    ref_ms = 1000.0 * (cpu() - c0) / max(n_ref, 1) - lik_ms
    L = settings.n_particles
    N = len(cams)
    return {
        "cameras": camset,
        "N": N,
        "prior": prior,
        "ms_step": ms_step,
        "ms_today": ms_today,
        "same": same,
        "lik_ms": lik_ms,
        "ns_term": 1e6 * lik_ms / (L * N * M),
        "ref_x": ref_ms / lik_ms,
        "max_rel": worst,
        "rmse_occ": pri.rmse_occ,
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--warm", type=int, default=30)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--quick", action="store_true", help="N = 4 only, fewer steps")
    ap.add_argument(
        "--priors", default="none,perfect,sigma-v=8,visual-hull", help="comma-separated modes"
    )
    args = ap.parse_args()
    room = load_room(ROOT / "rooms" / "paper-sim-open.toml")
    sets = ["n4"] if args.quick else ["n2", "n4", "n8"]
    steps = 40 if args.quick else args.steps
    rows = []
    print(
        f"occplan tracker benchmark: L=1000, M=40, paper-sim-open, {steps} timed steps, pid {os.getpid()}"
    )
    print(
        f"{'cams':>5} {'N':>2} {'prior':>10} {'ms/step':>8} {'f4e4232':>8} {'ratio':>6} {'same':>5} "
        f"{'lik ms':>7} {'ns/term':>8} {'ref x':>7} {'max rel diff':>12}"
    )
    for camset in sets:
        for prior in args.priors.split(","):
            r = run(room, camset, prior, steps, args.warm, args.seed, ref_reps=1)
            rows.append(r)
            print(
                f"{r['cameras']:>5} {r['N']:>2} {r['prior']:>10} {r['ms_step']:8.2f} "
                f"{r['ms_today']:8.2f} {r['ms_today'] / r['ms_step']:6.2f} {str(r['same']):>5} "
                f"{r['lik_ms']:7.3f} "
                f"{r['ns_term']:8.2f} {r['ref_x']:7.1f} {r['max_rel']:12.1e}"
            )
    by = {(r["N"], r["prior"]): r for r in rows}
    print()
    if all((4, p) in by for p in ("none", "perfect", "sigma-v=8")):
        r = by[(4, "sigma-v=8")]
        print(f"target >= 10x reference (sigma-v=8, N=4): {r['ref_x']:.1f}x")
        print(
            f"target <= 3 ms/step at N=4: none {by[(4, 'none')]['ms_step']:.2f}, "
            f"perfect {by[(4, 'perfect')]['ms_step']:.2f}, sigma-v=8 {r['ms_step']:.2f} ms"
        )
    if (4, "sigma-v=8") in by:
        r = by[(4, "sigma-v=8")]
        print(
            f"issue 17 (N=4): sigma-v=8 {r['ms_step']:.2f} ms/step (<= 1.0), "
            f"{r['ns_term']:.2f} ns/term (<= 2.5)"
        )
    if (4, "visual-hull") in by:
        print(
            f"issue 17 (N=4): visual-hull {by[(4, 'visual-hull')]['ms_step']:.2f} ms/step (<= 2.0)"
        )
    if all((n, p) in by for n in (2, 8) for p in ("none", "sigma-v=8")):
        for prior in ("none", "sigma-v=8"):
            a, b = by[(2, prior)]["ms_step"], by[(8, prior)]["ms_step"]
            la, lb = by[(2, prior)]["lik_ms"], by[(8, prior)]["lik_ms"]
            print(
                f"growth N=2 -> 8 ({prior}): step x{b / a:.2f}, likelihood x{lb / la:.2f} "
                f"(linear: x4, 2^N: x64)"
            )


if __name__ == "__main__":
    main()
