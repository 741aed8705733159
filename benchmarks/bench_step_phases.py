"""The ASIR step outside the likelihood, phase by phase, before and after (issue 17).

L = 1000, N = 4 (n4), M = 40, sigma-v=8 on rooms/paper-sim-open.toml (the issue's setting), one
process. Four trackers with the same seed are stepped alternately over the same steps:

- `new`: the package's `Tracker.step` as it is (the step time);
- `old`: the step as it was before the phase work (commit ce4bd5e's filter, proposal, resampling,
  propagation kernel and point query, copied below: `OldTracker`), its step time;
- `new phases` / `old phases`: the same two steps spelt out with a CPU clock between phases
  (`new_step_phases`, `old_step_phases`), each checked to give the same estimate as its
  untimed step bit for bit at every step (`same`), so the phase split is the step's own.

Phases: the predicted means κ; the visibility query (`VisibilityMap.sees`, twice); the likelihood
(eqs. 3-6 without the visibility query, twice: helper K's part, timed apart); the first-stage
weights; resampling; propagation (4.1's regimes); the second-stage weights with the recovery
check; the estimate; and, outside `step` but per step in `track`, the covariance of the metrics
and the step's occlusion model (the priors' eigen-decomposition, `Likelihood.occlusion`). Times are
CPU seconds of this process (time.process_time): the machine is shared.

    python benchmarks/bench_step_phases.py [--steps 150] [--warm 30] [--robust]

`--robust`: robust priors on (the robust-prior update becomes a phase of its own).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

import occplan.compiled  # noqa: F401 (numba's features, before this file's kernels are decorated)

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from occplan.model.motion import draw_target, step_free  # noqa: E402
from occplan.model.room import load_room  # noqa: E402
from occplan.model.scene import Scene  # noqa: E402
from occplan.model.visibility_query import flat_sees_kernel, sees_kernel  # noqa: E402
from occplan.model.world import simulate_world  # noqa: E402
from occplan.priors.produce import make_priors  # noqa: E402
from occplan.seeding import stream  # noqa: E402
from occplan.tracking.filter import Tracker, TrackerSettings, _second_stage, occluder_points  # noqa: E402
from occplan.tracking.likelihood import NoInformation, occlusion_model_for  # noqa: E402
from occplan.tracking.proposal import TARGET_TRIES, first_stage, first_stage_weights  # noqa: E402
from occplan.tracking.resampling import shift_by_max  # noqa: E402
from occplan.tracking.robust import RobustOccluders  # noqa: E402

# -- the old functions (before the phase work), for the "before" column -------------------------


def old_normalised(logw):
    w = np.exp(logw - np.max(logw))
    return w / w.sum()


def old_cumulative(weights):
    w = np.asarray(weights, dtype=float)
    c = np.cumsum(w)
    total = c[-1]
    if not np.isfinite(total) or total <= 0 or w.min() < 0:
        raise ValueError("weights")
    c /= total
    c[-1] = 1.0
    return c


def old_systematic(weights, rng, n=None):
    c = old_cumulative(weights)
    n = len(c) if n is None else int(n)
    u = (rng.random() + np.arange(n)) / n
    return np.searchsorted(c, u, side="right").astype(np.intp)


@njit(cache=True, error_model="numpy")
def old_propagate_particles(x, tau, s, parents, p_at, p_away, sigma_nu, phi, space, rng, tries):
    """The propagation kernel taking the Generator itself (unboxed at every call)."""
    n = parents.shape[0]
    xo = np.empty((n, 2))
    to = np.empty((n, 2))
    so = np.empty(n)
    reg = np.empty(n, dtype=np.int8)
    for l in range(n):  # noqa: E741
        k = parents[l]
        px, py = x[k, 0], x[k, 1]
        tx, ty = tau[k, 0], tau[k, 1]
        sp = s[k]
        dx, dy = tx - px, ty - py
        dist = math.sqrt(dx * dx + dy * dy)
        probs = p_at if dist < sp else p_away
        u = rng.random()
        r = 0 if u < probs[0] else (1 if u < probs[0] + probs[1] else 2)
        nux = sigma_nu * rng.standard_normal()
        nuy = sigma_nu * rng.standard_normal()
        if r == 1:
            tx, ty = draw_target(space, rng, px, py, tries)
            dx, dy = tx - px, ty - py
            dist = math.sqrt(dx * dx + dy * dy)
        nx, ny = px, py
        if r != 2:
            if dist > 0.0:
                nx = px + sp * dx / dist + nux
                ny = py + sp * dy / dist + nuy
            else:
                nx = px + nux
                ny = py + nuy
            if step_free(space, px, py, nx, ny):
                step = math.sqrt((nx - px) ** 2 + (ny - py) ** 2)
                sp = (1.0 - phi) * sp + phi * step
            else:
                nx, ny = px, py
                tx, ty = draw_target(space, rng, px, py, tries)
        xo[l, 0], xo[l, 1] = nx, ny
        to[l, 0], to[l, 1] = tx, ty
        so[l] = sp
        reg[l] = r
    return xo, to, so, reg


def old_propagate(prop, x, tau, s, parents, rng):
    return old_propagate_particles(
        x, tau, s, np.ascontiguousarray(parents, dtype=np.int64), prop.p_at, prop.p_away,
        float(prop.sigma_nu), float(prop.motion.phi), prop.space.kernel_space, rng, TARGET_TRIES,
    )  # fmt: skip


class OldSees:
    """The point query as it was: the kernel and its arguments looked up at every call."""

    def __init__(self, vis):
        self.vis = vis

    def sees(self, points):
        pts = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 2))
        if self.vis.cameras.has_height:
            return sees_kernel(pts, *self.vis.polar)
        return flat_sees_kernel(pts, *self.vis.polar[:7])


def _noop(_name):
    pass


def old_step_phases(tr, z, occ, clock=_noop):
    """The step before the phase work (the tracker has started), `clock(phase)` after each phase."""
    z = np.asarray(z, dtype=np.float64).reshape(-1)
    if tr.reliability is not None and not isinstance(occ, NoInformation):
        occ = tr.reliability.model(occ)
    clock("glue")
    kappa = tr.predicted()
    clock("predict κ")
    vis = tr.like.visible(kappa)
    clock("visibility query")
    ll_kappa = tr.log_likelihood_at(kappa, z, occ, vis)
    clock("likelihood (K)")
    if isinstance(occ, RobustOccluders):
        tr.reliability.update(tr.logw, ll_kappa, occ, tr.like.cams)
        clock("robust update")
    first, ll_k, fell_back = first_stage(tr.logw, ll_kappa)
    tr.sir_fallbacks += fell_back
    w = old_normalised(first)
    clock("first-stage weights")
    parents = old_systematic(w, tr.rng)
    clock("resample")
    missing = ~np.isfinite(z)  # the old propagate_shadow's checks, made before the share's
    occ_pts = occluder_points(occ)
    if tr.settings.shadow_share <= 0.0 or not missing.any() or not len(occ_pts):
        tr.x, tr.tau, tr.s, tr.regime = old_propagate(
            tr.proposal, tr.x, tr.tau, tr.s, parents, tr.rng
        )
        corr = None
    else:
        corr = tr.propagate_shadow(parents, z, occ)
    clock("propagate")
    vis = tr.like.visible(tr.x)
    clock("visibility query")
    ll = tr.log_likelihood_at(tr.x, z, occ, vis)
    clock("likelihood (K)")
    logw = ll - ll_k[parents]
    if corr is not None:
        logw = logw + corr
    top = np.max(logw)
    if not np.isfinite(top):
        tr.recover(z, occ)
        clock("recovery")
        return old_estimate(tr, clock)
    logw = logw - top
    tr.logw = logw - math.log(np.sum(np.exp(logw)))
    clock("second-stage weights")
    return old_estimate(tr, clock)


def old_estimate(tr, clock=_noop):
    w = np.exp(tr.logw - np.max(tr.logw))
    tr._w = w
    out = (w @ tr.x) / w.sum()
    clock("estimate")
    return out


def new_step_phases(tr, z, occ, clock=_noop):
    """`Tracker.step` (the tracker has started) with `clock(phase)` after each phase."""
    z = np.asarray(z, dtype=np.float64).reshape(-1)
    if tr.reliability is not None and not isinstance(occ, NoInformation):
        occ = tr.reliability.model(occ)
    clock("glue")
    kappa = tr.predicted()
    clock("predict κ")
    vis = tr.like.visible(kappa)
    clock("visibility query")
    ll_kappa = tr.log_likelihood_at(kappa, z, occ, vis)
    clock("likelihood (K)")
    if isinstance(occ, RobustOccluders):
        tr.reliability.update(tr.logw, ll_kappa, occ, tr.like.cams)
        clock("robust update")
    w, ll_k, fell_back = first_stage_weights(tr.logw, ll_kappa)
    tr.sir_fallbacks += fell_back
    clock("first-stage weights")
    parents = tr.resample(w, tr.rng)
    clock("resample")
    corr = tr.propagate_shadow(parents, z, occ)
    clock("propagate")
    vis = tr.like.visible(tr.x)
    clock("visibility query")
    ll = tr.log_likelihood_at(tr.x, z, occ, vis)
    clock("likelihood (K)")
    logw = np.empty(len(ll))
    if corr is None:
        top = _second_stage(ll, ll_k, parents, logw)
    else:
        logw = ll - ll_k[parents] + corr
        top = np.max(logw)
        logw -= top
    if not np.isfinite(top):
        tr.recover(z, occ)
        clock("recovery")
        return new_estimate(tr, clock)
    w = tr._weights(len(logw))
    np.exp(logw, out=w)
    logw -= math.log(np.sum(w))
    tr.logw = logw
    clock("second-stage weights")
    return new_estimate(tr, clock)


def new_estimate(tr, clock=_noop):
    w = tr._weights(len(tr.logw))
    shift_by_max(tr.logw, w)
    np.exp(w, out=w)
    out = (w @ tr.x) / w.sum()
    clock("estimate")
    return out


class Bench(Tracker):
    """A tracker with the hooks the spelt-out steps need (the package's step is untouched)."""

    def log_likelihood_at(self, pts, z, occ, vis):
        return self.like.log_likelihood(pts, z, occ, visible=vis)

    def recover(self, z, occ):
        self.recoveries += 1
        if not self._roughen(z, occ):
            self.global_reseeds += 1
            if not self._reseed(z, occ):
                self.logw = np.full(len(self.x), -math.log(len(self.x)))


class OldTracker(Bench):
    """The tracker before the phase work: old resampler, propagation and point query."""

    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        self.resample = old_systematic
        self.like.visibility = OldSees(self.like.visibility)

    def step(self, z, occ):
        if not self.started:
            return super().step(z, occ)
        return old_step_phases(self, z, occ)

    def estimate(self):
        return old_estimate(self)


class Clock:
    def __init__(self):
        self.acc: dict[str, float] = {}
        self.t = time.process_time()

    def start(self):
        self.t = time.process_time()

    def __call__(self, name):
        t = time.process_time()
        self.acc[name] = self.acc.get(name, 0.0) + t - self.t
        self.t = time.process_time()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--warm", type=int, default=30)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--robust", action="store_true")
    args = ap.parse_args()
    room = load_room(ROOT / "rooms" / "paper-sim-open.toml")
    scene = Scene(room, "n4")
    cams = scene.cameras
    T = args.warm + args.steps
    trace = simulate_world(room, cams, 40, T, args.seed, scene=scene)
    pri = make_priors(trace, "sigma-v=8", room, stream(args.seed, "priors"), scene=scene)
    model = occlusion_model_for(pri.spec)
    settings = TrackerSettings(robust_priors=args.robust)

    def make(cls):
        return cls(
            room, cams, settings, stream(args.seed, "tracker"), diameter=trace.diameter, scene=scene
        )

    new, old, new_p, old_p = make(Bench), make(OldTracker), make(Bench), make(OldTracker)
    trackers = (new, old, new_p, old_p)
    for t in range(args.warm):
        for tr in trackers:
            occ = tr.like.occlusion(model, *pri.at(t))
            tr.covariance(tr.step(trace.measurements[t], occ))
    spent = {"new": 0.0, "old": 0.0}
    clocks = {"new": Clock(), "old": Clock()}
    outside = {"new": Clock(), "old": Clock()}  # per step in `track`, outside `step`
    same = True
    for t in range(args.warm, T):
        z = trace.measurements[t]
        est = []
        for name, tr in (("new", new), ("old", old)):
            occ = tr.like.occlusion(model, *pri.at(t))
            c0 = time.process_time()
            e = tr.step(z, occ)
            spent[name] += time.process_time() - c0
            tr.covariance(e)
            est.append(e)
        for name, tr, fn in (("new", new_p, new_step_phases), ("old", old_p, old_step_phases)):
            out = outside[name]
            out.start()
            occ = tr.like.occlusion(model, *pri.at(t))
            out("occlusion model of the step (priors)")
            clocks[name].start()
            e = fn(tr, z, occ, clocks[name])
            out.start()
            tr.covariance(e)
            out("covariance (metrics)")
            est.append(e)
        same = same and all(np.array_equal(est[0], e) for e in est[1:])
    n = args.steps
    load = os.getloadavg()
    print(
        f"ASIR step phases: paper-sim-open n4, L = {settings.n_particles}, M = 40, sigma-v=8"
        f"{', robust priors' if args.robust else ''}, {n} timed steps, CPU ms per step, "
        f"load {load[0]:.2f} {load[1]:.2f}"
    )
    names = list(dict.fromkeys(list(clocks["old"].acc) + list(clocks["new"].acc)))
    lik = "likelihood (K)"
    print(f"{'phase':<38} {'before':>8} {'after':>8} {'ratio':>6} {'share b':>8} {'share a':>8}")

    def row(label, b, a, tb, ta):
        r = f"{b / a:6.2f}" if a > 0 else "     -"
        print(
            f"{label:<38} {1000 * b / n:8.3f} {1000 * a / n:8.3f} {r} "
            f"{100 * b / tb:7.1f}% {100 * a / ta:7.1f}%"
        )

    tb = sum(clocks["old"].acc.values())
    ta = sum(clocks["new"].acc.values())
    for name in names:
        row(name, clocks["old"].acc.get(name, 0.0), clocks["new"].acc.get(name, 0.0), tb, ta)
    row("step, phases summed", tb, ta, tb, ta)
    ob = tb - clocks["old"].acc.get(lik, 0.0)
    oa = ta - clocks["new"].acc.get(lik, 0.0)
    row("step outside the likelihood", ob, oa, tb, ta)
    for name in outside["old"].acc:
        row(name + " *", outside["old"].acc[name], outside["new"].acc[name], tb, ta)
    print(
        f"step time, untimed (Tracker.step): before {1000 * spent['old'] / n:.3f} ms, after "
        f"{1000 * spent['new'] / n:.3f} ms, ratio {spent['old'] / spent['new']:.2f}; "
        f"same estimates, bit for bit, every step: {same}"
    )
    print("* per step in track(), not part of Tracker.step; shares are of the summed step")


if __name__ == "__main__":
    main()
