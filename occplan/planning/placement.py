"""Camera placement from Fisher information (eqs. 1-2): convex sensor selection and a predicted error map.

The information model (`occplan.planning.information`): J_i(g), the chance p_i(g) that camera i
delivers it at floor point g, and the expected information P0 + Σ_{i∈S} p_i(g) J_i(g) of a camera
set S. Sensor selection (Joshi and Boyd 2009) maximises mean_g log det of it over a grid of floor
points; its convex relaxation over 0 <= z <= 1, Σ z = N, is solved with cvxpy (the 2 x 2 log det in
second-order-cone form), rounded to the N largest z, improved by 1-swaps, and certified by a
Frank-Wolfe duality bound.

The predicted error map sqrt(trace((P0 + Σ p_i J_i)^-1)) is a Cramér-Rao-type bound with the
information-reduction factors p_i (a snapshot bound: it ignores what the motion model carries over
from step to step, and Jensen makes it optimistic about occlusions). Its RMS over the floor is the
predicted RMSE; docs/planner.md says how well it predicts the simulated RMSE_tr.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cache, cached_property
from typing import TYPE_CHECKING, Protocol

import numpy as np

from occplan.errors import InputError, ParameterError

# The information model lives in `information`; its names are the placement's vocabulary too
# (`placement.information_model`, `placement.floor_grid`, ...), so they are re-exported here.
from occplan.planning.information import DEFAULT_GRID_POINTS as DEFAULT_GRID_POINTS
from occplan.planning.information import InformationModel as InformationModel
from occplan.planning.information import _det2
from occplan.planning.information import clear_view_probability as clear_view_probability
from occplan.planning.information import fisher_information as fisher_information
from occplan.planning.information import floor_grid as floor_grid
from occplan.planning.information import information_model as information_model
from occplan.planning.information import static_visibility as static_visibility
from occplan.planning.information import worst_case_rmse as worst_case_rmse

if TYPE_CHECKING:  # cvxpy (seconds to import) is imported by the solves only
    import cvxpy as cp

# ---------------------------------------------------------------------------------------------
# Convex sensor selection (Joshi and Boyd 2009)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Selection:
    """An optimised camera set of size N and its certificate.

    `bound` is an upper bound on the objective of every N-camera set (the relaxed optimum, certified by
    the Frank-Wolfe duality gap at the solver's point, so it holds whatever the solver's accuracy);
    `gap = bound - value` (nats of mean log det). exp(gap / 2) bounds how much smaller the geometric
    mean error-ellipse area of any other N-camera set can be.
    """

    n_cameras: int
    indices: tuple[int, ...]
    mount_ids: tuple[str, ...]
    value: float  # objective after rounding and swaps
    rounded_value: float  # objective of the top-N rounding
    relaxed_value: float  # objective at the relaxed solution z
    bound: float
    z: tuple[float, ...] = field(repr=False)
    swaps: int = 0
    solver: str = ""
    solve_seconds: float = 0.0

    @property
    def gap(self) -> float:
        return self.bound - self.value


def _scales(model: InformationModel) -> tuple[float, ...]:
    """Common factors to scale the information by, in the order tried: the geometric mean of the
    prior and the median camera information, the median camera information, the prior. Interior
    point solvers are sensitive to scale (rooms in metres have information 10^4 x the prior), and
    log det(sA) = 2 log s + log det A does not move the optimum."""
    tr = model.weighted[:, :, 0, 0] + model.weighted[:, :, 1, 1]
    med = float(np.median(tr[tr > 0])) if np.any(tr > 0) else 1.0
    p0 = float(model.prior[0, 0])
    return (1.0 / math.sqrt(p0 * med), 1.0 / med, 1.0 / p0)


class Relaxation:
    """The convex relaxation of one information model as cvxpy problems, compiled on first use
    (one per scale of `_scales`) with N as a parameter: the caller keeps one to solve for several N
    with one compilation (`select_cameras(..., relaxation=)`)."""

    def __init__(self, model: InformationModel) -> None:
        self.model = model
        self._problems: dict[int, tuple[cp.Problem, cp.Variable, cp.Parameter]] = {}

    def problem(self, i: int, scale: float) -> tuple[cp.Problem, cp.Variable, cp.Parameter]:
        """The problem at the i-th scale (`scale`), built the first time it is asked for."""
        if i not in self._problems:
            self._problems[i] = _relaxation_problem(self.model, scale)
        return self._problems[i]


def relaxed_selection(
    model: InformationModel,
    n_cameras: int,
    solver: str | None = None,
    relaxation: Relaxation | None = None,
) -> tuple[np.ndarray, str, float]:
    """Solve max mean_g log det(P0 + Σ z_i p_i J_i(g)), Σ z = N, 0 <= z <= 1 with cvxpy.

    Returns (z, solver name, seconds). The problems come from `relaxation` (a fresh one when None),
    which compiles each scale once with N as a parameter. CLARABEL is tried at each scale of
    `_scales`, then SCS (slower); the first optimal solution is returned."""
    if relaxation is None:
        relaxation = Relaxation(model)
    elif relaxation.model is not model:
        raise ValueError("relaxed_selection: the relaxation belongs to another information model")
    import cvxpy as cp

    names = [solver] if solver else list(_solvers())
    t0 = time.perf_counter()
    last: Exception | str = "no solver installed"
    for name in names:
        for i, scale in enumerate(_scales(model)):
            problem, z, n_param = relaxation.problem(i, scale)
            n_param.value = float(n_cameras)
            try:
                with warnings.catch_warnings():  # "may be inaccurate": the bound covers it
                    warnings.simplefilter("ignore", UserWarning)
                    problem.solve(solver=name)
            except cp.SolverError as exc:
                last = exc
                continue
            last = problem.status
            if z.value is not None and problem.status in ("optimal", "optimal_inaccurate"):
                raw = np.asarray(z.value)
                if model.has_options:
                    zz = _project_sites(raw, n_cameras, model.site_of)
                else:
                    zz = _project(raw, n_cameras)
                return zz, name, time.perf_counter() - t0
    raise InputError(f"placement: the convex relaxation did not solve ({last})")


@cache
def _solvers() -> tuple[str, ...]:
    """CLARABEL then SCS, those installed (cvxpy's check imports every solver: once per process)."""
    import cvxpy as cp

    return tuple(s for s in ("CLARABEL", "SCS") if s in cp.installed_solvers())


def _relaxation_problem(
    model: InformationModel, scale: float
) -> tuple[cp.Problem, cp.Variable, cp.Parameter]:
    """The relaxation as a cvxpy problem, with the log det of each point's 2 x 2 information matrix
    A = [[a, b], [b, c]] (affine in z) written in its second-order-cone form, vectorised over points:

        log det A = max 2 log s  subject to  ||(a - c, 2b, 2s)|| <= a + c,

    since the cone constraint says s² <= ac - b² with a + c >= 0, i.e. A is PSD with det A >= s².
    This is exactly `cvxpy.log_det` of the 2 x 2 matrix (tests/test_placement.py solves both and
    compares) but compiles in milliseconds instead of seconds (one cone block, not G PSD atoms).
    The information is multiplied by `scale` for conditioning."""
    import cvxpy as cp

    g, k = model.weighted.shape[:2]
    w = model.weighted * scale
    p0 = model.prior * scale
    z = cp.Variable(k)
    root = cp.Variable(g)  # s_g = sqrt of det A_g at the optimum
    n_param = cp.Parameter(nonneg=True)
    a = w[:, :, 0, 0] @ z + p0[0, 0]
    b = w[:, :, 0, 1] @ z + p0[0, 1]
    c = w[:, :, 1, 1] @ z + p0[1, 1]
    constraints = [
        cp.SOC(a + c, cp.vstack([a - c, 2 * b, 2 * root]), axis=0),
        cp.sum(z) == n_param,
        z >= 0,
        z <= 1,
    ]
    shared = _shared_sites(model)
    if len(shared):  # at most one option per physical mount: Σ_{i in site} z_i <= 1
        constraints.append((model.site_of[None, :] == shared[:, None]).astype(float) @ z <= 1)
    problem = cp.Problem(cp.Maximize(2 * cp.sum(cp.log(root)) / g), constraints)
    return problem, z, n_param


def _shared_sites(model: InformationModel) -> np.ndarray:
    """The site codes held by more than one candidate (a room without options has none)."""
    counts = np.bincount(model.site_of, minlength=model.n_sites)
    return np.flatnonzero(counts > 1)


def _project(z: np.ndarray, n: int) -> np.ndarray:
    """Euclidean projection onto {0 <= z <= 1, Σ z = n} (bisection on the shift), to clean solver output."""
    lo, hi = z.min() - 1.0, z.max()
    for _ in range(100):
        mid = (lo + hi) / 2
        if np.clip(z - mid, 0.0, 1.0).sum() > n:
            lo = mid
        else:
            hi = mid
    return np.clip(z - (lo + hi) / 2, 0.0, 1.0)


def _project_sites(z: np.ndarray, n: int, site_of: np.ndarray) -> np.ndarray:
    """Euclidean projection onto {0 <= z <= 1, Σ z = n, Σ_{i in site} z_i <= 1}: z_i =
    clip(z_i - μ - λ_site(i), 0, 1) with λ >= 0 capping each site's sum at 1 (bisection), and μ
    (bisection) bringing the total to n (the total falls as μ rises)."""
    n_sites = int(site_of.max()) + 1

    def capped(mu: float) -> np.ndarray:
        lam_lo, lam_hi = np.zeros(n_sites), np.full(n_sites, max(float(np.ptp(z)), 0.0) + 2.0)
        over = np.bincount(site_of, np.clip(z - mu, 0.0, 1.0), n_sites) > 1.0
        for _ in range(60):
            lam = (lam_lo + lam_hi) / 2
            total = np.bincount(site_of, np.clip(z - mu - lam[site_of], 0.0, 1.0), n_sites)
            lam_lo = np.where(total > 1.0, lam, lam_lo)
            lam_hi = np.where(total > 1.0, lam_hi, lam)
        lam = np.where(over, lam_hi, 0.0)
        return np.clip(z - mu - lam[site_of], 0.0, 1.0)

    lo, hi = z.min() - 1.0, z.max()
    for _ in range(100):
        mid = (lo + hi) / 2
        if capped(mid).sum() > n:
            lo = mid
        else:
            hi = mid
    return capped((lo + hi) / 2)


def relaxation_bound(model: InformationModel, z: np.ndarray, n_cameras: int) -> float:
    """Certified upper bound on the relaxed (hence on every integer) optimum from any z:
    f(z) + max_{s feasible} ∇f(z)ᵀ(s - z) (f is concave, so this holds wherever the solver
    stopped). The max is the sum of the N largest gradient entries, one per physical mount (the
    gradient is >= 0: the best option of each site, then the N best sites)."""
    grad = model.gradient(z)
    if model.has_options:
        per_site = np.full(model.n_sites, -np.inf)
        np.maximum.at(per_site, model.site_of, grad)
        top = np.sort(per_site)[::-1][:n_cameras].sum()
    else:
        top = np.sort(grad)[::-1][:n_cameras].sum()
    return model.relaxed_objective(z) + float(top - grad @ z)


def round_selection(model: InformationModel, z: np.ndarray, n_cameras: int) -> np.ndarray:
    """The N largest z (ties by file order), skipping an option whose mount is already taken."""
    order = np.lexsort((np.arange(len(z)), -np.asarray(z)))
    if not model.has_options:
        return np.sort(order[:n_cameras])
    taken: set[int] = set()
    out = []
    for i in order:
        if int(model.site_of[i]) not in taken:
            taken.add(int(model.site_of[i]))
            out.append(int(i))
            if len(out) == n_cameras:
                break
    return np.sort(np.array(out, dtype=int))


def improve_by_swaps(
    model: InformationModel,
    selection: Sequence[int] | np.ndarray,
    max_swaps: int = 1000,
    keep: Callable[[np.ndarray], bool] | None = None,
) -> tuple[np.ndarray, int]:
    """Greedy 1-swap local search on the true objective: swap in the best outside candidate for an
    inside one while that improves; returns (selection, swaps made). Never makes the objective
    worse. A swap may change a mount's option but never puts two cameras on one mount; with
    `keep`, only swaps to selections for which keep(selection) holds (the geometric requirements)."""
    sel = np.array(sorted(selection), dtype=int)
    k = len(model.mounts)
    best = model.objective(sel)
    swaps = 0
    while swaps < max_swaps:
        outside = np.setdiff1d(np.arange(k), sel)
        if len(outside) == 0 or len(sel) == 0:
            break
        base = model.information(model._weights(sel))  # (G, 2, 2)
        # every (leave a, enter b) pair at once: base - W_a + W_b, (G, |sel|, |outside|, 2, 2)
        cand = (
            base[:, None, None]
            - model.weighted[:, sel][:, :, None]
            + model.weighted[:, outside][:, None, :]
        )
        values = np.mean(np.log(_det2(cand)), axis=0)
        if model.has_options:  # b may enter for a if b's mount is a's or free
            s_in, s_out = model.site_of[sel], model.site_of[outside]
            free = ~np.isin(s_out, s_in)
            values = np.where(free[None, :] | (s_in[:, None] == s_out[None, :]), values, -np.inf)
        found = None
        for flat in np.argsort(-values, axis=None, kind="stable"):
            a, b = np.unravel_index(flat, values.shape)
            if values[a, b] <= best + 1e-12:
                break
            trial = np.sort(np.concatenate([np.delete(sel, a), [outside[b]]]))
            if keep is None or keep(trial):
                found = trial
                break
        if found is None:
            break
        sel = found
        best = model.objective(sel)
        swaps += 1
    return sel, swaps


class Guard(Protocol):
    """Requirements a selection must meet besides the objective (see `select_cameras`)."""

    def repair(self, model: InformationModel, selection: np.ndarray) -> np.ndarray: ...

    def keeper(
        self, model: InformationModel, start: np.ndarray
    ) -> Callable[[np.ndarray], bool]: ...


def select_cameras(
    model: InformationModel,
    n_cameras: int,
    solver: str | None = None,
    relaxation: Relaxation | None = None,
    guard: Guard | None = None,
) -> Selection:
    """The optimised N-camera set: convex relaxation, top-N rounding (one camera per physical
    mount), 1-swaps, certified bound.

    Pass one `Relaxation(model)` to several calls to compile the relaxation once for all N.
    `guard` (`occplan.planning.coverage_check.CoverageGuard`: the geometric requirements) repairs
    the rounded set and restricts the swaps to sets that miss the requirements no more."""
    k = len(model.mounts)
    if not 1 <= n_cameras <= model.n_sites:
        raise ParameterError(
            "n_cameras", f"{n_cameras} cameras asked for, the room has {model.n_sites} mounts"
        )
    if n_cameras == k:
        z = np.ones(k)
        name, seconds = "", 0.0
    else:
        z, name, seconds = relaxed_selection(model, n_cameras, solver, relaxation)
    rounded = round_selection(model, z, n_cameras)
    rounded_value = model.objective(rounded)
    start = rounded if guard is None else guard.repair(model, rounded)
    keep = None if guard is None else guard.keeper(model, start)
    sel, swaps = improve_by_swaps(model, start, keep=keep)
    value = model.objective(sel)
    bound = relaxation_bound(model, z, n_cameras)
    return Selection(
        n_cameras=n_cameras,
        indices=tuple(int(i) for i in sel),
        mount_ids=tuple(model.mounts[i].id for i in sel),
        value=value,
        rounded_value=rounded_value,
        relaxed_value=model.relaxed_objective(z),
        bound=bound,
        z=tuple(float(v) for v in z),
        swaps=swaps,
        solver=name,
        solve_seconds=seconds,
    )


def loss_ranking(model: InformationModel, mount_ids: Sequence[str]) -> list[tuple[str, float]]:
    """Each camera of the set with the predicted RMSE of the set without it, worst loss first
    (highest predicted RMSE; ties by the set's order): which single failure to simulate first."""
    ids = list(mount_ids)
    idx = model.index(ids)
    out = [(m, model.predicted_rmse(np.delete(idx, j))) for j, m in enumerate(ids)]
    return sorted(out, key=lambda t: -t[1])


def best_addition(model: InformationModel, mount_ids: Sequence[str]) -> tuple[str, float] | None:
    """The candidate (an option at a mount the set does not use) whose addition raises the
    objective most, with the set's predicted RMSE with it; None when every mount is used."""
    idx = model.index(mount_ids)
    free = ~np.isin(model.site_of, model.site_of[idx])
    if not free.any():
        return None
    outside = np.flatnonzero(free)
    base = model.information(model._weights(idx))
    values = np.mean(np.log(_det2(base[:, None] + model.weighted[:, outside])), axis=0)
    best = int(outside[int(np.argmax(values))])
    return model.mounts[best].id, model.predicted_rmse(np.append(idx, best))


@dataclass(frozen=True, eq=False)
class Prediction:
    """Predicted error map of one camera set: per grid point, and its RMS (the predicted RMSE)."""

    mount_ids: tuple[str, ...]
    points: np.ndarray
    error: np.ndarray
    coverage: np.ndarray

    @cached_property
    def rmse(self) -> float:
        return float(np.sqrt(np.mean(self.error**2)))


def predict(model: InformationModel, mount_ids: Sequence[str]) -> Prediction:
    """The predicted error map and RMSE of the camera set `mount_ids`."""
    idx = model.index(mount_ids)
    return Prediction(tuple(mount_ids), model.points, model.error_map(idx), model.coverage(idx))
