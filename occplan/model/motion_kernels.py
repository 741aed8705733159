"""Compiled kernels of the tracker's random-waypoint importance density (paper 4.1), numba cache=True.

`predict_positions` is the first ASIR stage's κ = E[x(t) | u(t-1)]; `propagate_particles` draws
u(t) ~ f(u(t) | u(t-1)) by the regime model of `occplan.model.motion.MotionParams`, walking the free
floor with the world's own rules (`step_free`, `draw_target` of `occplan.model.motion`), so particles
and walkers obey the same geometry. `occplan.tracking.proposal` calls them for the whole cloud.

`GeneratorBox` holds a `numpy.random.Generator` unboxed once for compiled code: numba unboxes a
Generator argument on every call (three ctypes casts, about 15-20 µs), while a box passes as one
pointer. Draws through the box advance the Generator itself, in the same order as draws made
from Python between the calls (`propagate_boxed` is `propagate_particles` taking a box).
"""

from __future__ import annotations

import math

import numpy as np
from numba.core import types
from numba.experimental import structref

from occplan.compiled import njit, numba
from occplan.model.motion import draw_target, step_free

__all__ = ["GeneratorBox", "predict_positions", "propagate_boxed", "propagate_particles"]


@structref.register
class _GeneratorBoxType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(t)) for name, t in fields)


_BOX_TYPE = _GeneratorBoxType(fields=[("rng", numba.typeof(np.random.default_rng(0)))])


class GeneratorBox(structref.StructRefProxy):
    """`rng` unboxed once for the compiled kernels (keeps a reference to it): pass the box where
    a kernel would take the Generator; its draws advance `rng`'s own stream."""

    def __new__(cls, rng: np.random.Generator) -> GeneratorBox:
        return _new_box(rng)


structref.define_boxing(_GeneratorBoxType, GeneratorBox)


@njit(cache=True)
def _new_box(rng):
    box = structref.new(_BOX_TYPE)
    box.rng = rng
    return box


@njit(cache=True, error_model="numpy")
def predict_positions(x, tau, s, p_at, p_away):
    """κ = E[x(t) | u(t-1)] = x + s P_MTT (τ - x)/|τ - x| (E[direction to a new target] taken as 0)."""
    n = x.shape[0]
    out = np.empty((n, 2))
    for l in range(n):  # noqa: E741
        dx = tau[l, 0] - x[l, 0]
        dy = tau[l, 1] - x[l, 1]
        dist = math.sqrt(dx * dx + dy * dy)
        p_mtt = p_at[0] if dist < s[l] else p_away[0]
        g = p_mtt * s[l] / dist if dist > 0.0 else 0.0
        out[l, 0] = x[l, 0] + g * dx
        out[l, 1] = x[l, 1] + g * dy
    return out


@njit(cache=True, error_model="numpy")
def propagate_boxed(x, tau, s, parents, p_at, p_away, sigma_nu, phi, space, box, max_tries):
    """`propagate_particles` drawing from a `GeneratorBox` (the same draws, no Generator unboxing)."""
    return propagate_particles(
        x, tau, s, parents, p_at, p_away, sigma_nu, phi, space, box.rng, max_tries
    )


@njit(cache=True, error_model="numpy")
def propagate_particles(x, tau, s, parents, p_at, p_away, sigma_nu, phi, space, rng, max_tries):
    """u_ℓ(t) ~ f(u(t) | u_{parent ℓ}(t-1)): regime by (β, λ) at / away from the target, CT draws a
    new line-of-sight target then moves, MTT moves s toward τ plus N(0, σ_ν² I), W stays; a step
    that would cross the free floor's boundary is not taken and the target is redrawn. Speed
    s = (1 - φ) s + φ |Δx| after a move. Returns x, τ, s, regime (0 MTT, 1 CT, 2 W)."""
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
            tx, ty = draw_target(space, rng, px, py, max_tries)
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
                tx, ty = draw_target(space, rng, px, py, max_tries)
        xo[l, 0], xo[l, 1] = nx, ny
        to[l, 0], to[l, 1] = tx, ty
        so[l] = sp
        reg[l] = r
    return xo, to, so, reg
