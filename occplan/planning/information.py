"""The information model of camera placement (eqs. 1-2): per floor point and candidate camera, the
Fisher information a scan-line measurement carries and the chance p_i(g) that it is delivered.

For a floor point g and camera i, the scan-line measurement z_i = f h_i(g)/d_i(g) + v_i (eq. 1) carries
the Fisher information

    J_i(g) = ∇z_i ∇z_iᵀ / σ_v_i(g)²,   ∇z_i = f / d² (d ∇h - h ∇d),   σ_v_i from eq. 2,

about the object's position. Camera i delivers it with probability p_i(g): 0/1 from walls, static
occluders, FOV and range (`VisibilityMap.sees`, the model's point query: with mounting heights also
the vertical FOV, the blind zone below a camera and bounded shadows), times `p_detect`, times the
chance that no person of the crowd blocks the line of sight, exp(-ρ D ℓ), with ρ = M / free floor
area and ℓ the length of the sight line's part the people can block: the plan distance from the
camera to g in a 2-D room, (t_hi - t_lo) x it with heights (`people_block_span`: the part lower than
the people's heads). People are a Poisson field: a cylinder of diameter D hides g when its centre
lies in the D-wide strip along that part, of area D ℓ. The noise σ_v stays eq. 2's plan-view model.

The expected information of a camera set S at g is P0 + Σ_{i∈S} p_i(g) J_i(g), with the small prior
information P0 = (2 / RMSE_max²) I, where RMSE_max is the RMS distance of the free floor from its
centroid: a point no camera sees is "known" as well as guessing the room centre, i.e. its predicted
error is RMSE_max. `occplan.planning.placement` selects cameras on it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import shapely

from occplan.errors import InputError, ParameterError
from occplan.model.camera import Cameras, camera_frame, measurement_std
from occplan.model.room import Mount, Room
from occplan.model.sightline import people_block_span
from occplan.model.visibility import VisibilityMap

DEFAULT_GRID_POINTS = 200


# ---------------------------------------------------------------------------------------------
# The floor grid and per-camera information
# ---------------------------------------------------------------------------------------------


def floor_grid(room: Room, n_points: int = DEFAULT_GRID_POINTS) -> np.ndarray:
    """About `n_points` cell centres of a square grid covering the free floor, (G, 2).

    Every point stands for the same floor area, so plain means over the grid are floor averages."""
    free = room.free_floor
    xmin, ymin, xmax, ymax = free.bounds
    spacing = math.sqrt(free.area / max(n_points, 1))
    for _ in range(8):  # shrink the spacing until enough cells fall on a thin or odd-shaped floor
        xs = np.arange(xmin + spacing / 2, xmax, spacing)
        ys = np.arange(ymin + spacing / 2, ymax, spacing)
        gx, gy = np.meshgrid(xs, ys)
        gx, gy = gx.ravel(), gy.ravel()
        inside = shapely.contains_xy(free, gx, gy)
        if inside.sum() >= 0.7 * n_points:
            break
        spacing /= 1.25
    return np.column_stack([gx[inside], gy[inside]])


def fisher_information(cameras: Cameras, points: np.ndarray) -> np.ndarray:
    """J_i(g) = ∇z ∇zᵀ / σ_v² for z = f h/d (eqs. 1-2), (G, N, 2, 2); zero behind a camera."""
    lateral, depth = camera_frame(cameras, points)
    c, s = np.cos(cameras.headings), np.sin(cameras.headings)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = cameras.focal_px / depth**2
        # ∇h = (-sin ψ, cos ψ), ∇d = (cos ψ, sin ψ)
        gx = scale * (depth * -s - lateral * c)
        gy = scale * (depth * c - lateral * s)
        var = measurement_std(cameras, points) ** 2
    grad = np.stack([gx, gy], axis=-1)  # (G, N, 2)
    info = grad[..., :, None] * grad[..., None, :] / var[..., None, None]
    return np.where((depth > 0)[..., None, None], np.nan_to_num(info), 0.0)


def clear_view_probability(
    room: Room,
    cameras: Cameras,
    points: np.ndarray,
    n_occluders: int,
    sees: np.ndarray | None = None,
) -> np.ndarray:
    """p_i(g), (G, N): static visibility and FOV (0/1) x p_detect x exp(-ρ D ℓ), ρ = M / free area.

    The visibility is the model's point query (`VisibilityMap.sees`: with mounting heights it
    follows the vertical FOV, the blind zone below a camera and the occluders' bounded shadows),
    or `sees` when the caller has it ((G, N) bool, e.g. read back from a store: the query is the
    only compiled call a repeated plan would make).
    ℓ is the length of the part of the sight line the people can block, (t_hi - t_lo) x the plan
    distance (`people_block_span`; the whole distance in a 2-D room, where the span is (0, 1))."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if sees is None:
        sees = VisibilityMap(room, cameras).sees(pts)
    elif sees.shape != (len(pts), len(cameras)):
        raise ParameterError("sees", f"shape {sees.shape}, expected {(len(pts), len(cameras))}")
    dist = np.linalg.norm(pts[:, None, :] - cameras.positions[None, :, :], axis=-1)
    t_lo, t_hi = people_block_span(cameras, room.crowd_height, room.visible_height)
    blocking = dist * np.maximum(t_hi - t_lo, 0.0)  # x 1.0 exactly in a 2-D room
    density = n_occluders / room.free_floor.area
    no_person = np.exp(-density * room.crowd.diameter * blocking)
    return sees * cameras.p_detect * no_person


def worst_case_rmse(points: np.ndarray) -> float:
    """RMSE_max on the grid: RMS distance of the floor points from their centroid (guessing the centre)."""
    pts = np.asarray(points, dtype=float)
    return float(np.sqrt(np.mean(np.sum((pts - pts.mean(axis=0)) ** 2, axis=1))))


def _det2(a: np.ndarray) -> np.ndarray:
    return a[..., 0, 0] * a[..., 1, 1] - a[..., 0, 1] * a[..., 1, 0]


def _inv2(a: np.ndarray) -> np.ndarray:
    out = np.empty_like(a)
    out[..., 0, 0], out[..., 1, 1] = a[..., 1, 1], a[..., 0, 0]
    out[..., 0, 1], out[..., 1, 0] = -a[..., 0, 1], -a[..., 1, 0]
    return out / _det2(a)[..., None, None]


@dataclass(frozen=True, eq=False)
class InformationModel:
    """Expected Fisher information of every candidate mount over a floor grid, at one crowd size.

    `weighted[g, i] = p_i(g) J_i(g)`; `prior` is P0 (2x2). Selections are index arrays into `mounts`.
    """

    room: Room
    mounts: tuple[Mount, ...]
    points: np.ndarray  # (G, 2)
    n_occluders: int
    visible: np.ndarray  # (G, K) p_i(g), the chance that camera i measures the object at g
    weighted: np.ndarray  # (G, K, 2, 2)
    prior: np.ndarray  # (2, 2)
    rmse_max: float

    @property
    def mount_ids(self) -> tuple[str, ...]:
        return tuple(m.id for m in self.mounts)

    @cached_property
    def site_of(self) -> np.ndarray:
        """The physical mount of each candidate (`Mount.site_id`) as a code 0..S-1, (K,): the
        options of one mount share a code, and a selection holds at most one camera per code."""
        codes: dict[str, int] = {}
        return np.array([codes.setdefault(m.site_id, len(codes)) for m in self.mounts], dtype=int)

    @property
    def n_sites(self) -> int:
        return int(self.site_of.max()) + 1 if len(self.mounts) else 0

    @cached_property
    def has_options(self) -> bool:
        """True when some physical mount has several options (candidates sharing a site)."""
        return self.n_sites < len(self.mounts)

    def fits(self, selection: Sequence[int] | np.ndarray) -> bool:
        """True when the selection (indices) uses each physical mount at most once."""
        sites = self.site_of[np.asarray(selection, dtype=int)]
        return len(np.unique(sites)) == len(sites)

    def index(self, mount_ids: Sequence[str]) -> np.ndarray:
        """Indices of these mount ids in `mounts`."""
        lookup = {m: i for i, m in enumerate(self.mount_ids)}
        try:
            return np.array([lookup[m] for m in mount_ids], dtype=int)
        except KeyError as exc:
            raise InputError(f"mount {exc.args[0]!r} is not a candidate of this room") from None

    def information(self, z: np.ndarray) -> np.ndarray:
        """P0 + Σ_i z_i p_i J_i per grid point, (G, 2, 2), for weights z over the mounts (K,)."""
        return self.prior + np.einsum("k,gkab->gab", np.asarray(z, dtype=float), self.weighted)

    def _weights(self, selection: Sequence[int] | np.ndarray) -> np.ndarray:
        z = np.zeros(len(self.mounts))
        z[np.asarray(selection, dtype=int)] = 1.0
        return z

    def objective(self, selection: Sequence[int] | np.ndarray) -> float:
        """mean_g log det(P0 + Σ_{i∈S} p_i J_i) for a camera set S (indices)."""
        return self.relaxed_objective(self._weights(selection))

    def relaxed_objective(self, z: np.ndarray) -> float:
        """The same objective at fractional weights z (concave in z)."""
        return float(np.mean(np.log(_det2(self.information(z)))))

    def gradient(self, z: np.ndarray) -> np.ndarray:
        """∂/∂z_i of the relaxed objective: mean_g trace(A_g(z)^-1 p_i J_i), (K,)."""
        inv = _inv2(self.information(z))
        return np.einsum("gab,gkba->k", inv, self.weighted) / len(self.points)

    def error_map(self, selection: Sequence[int] | np.ndarray) -> np.ndarray:
        """Predicted error per grid point, sqrt(trace((P0 + Σ p_i J_i)^-1)), (G,)."""
        a = self.information(self._weights(selection))
        return np.sqrt((a[:, 0, 0] + a[:, 1, 1]) / _det2(a))

    def predicted_rmse(self, selection: Sequence[int] | np.ndarray) -> float:
        """RMS of the predicted error map over the floor."""
        return float(np.sqrt(np.mean(self.error_map(selection) ** 2)))

    def coverage(self, selection: Sequence[int] | np.ndarray) -> np.ndarray:
        """Number of selected cameras with a static line of sight to each grid point, (G,)."""
        idx = np.asarray(selection, dtype=int)
        return (self.visible[:, idx] > 0).sum(axis=1)


def static_visibility(
    room: Room, n_grid: int = DEFAULT_GRID_POINTS, mounts: Sequence[Mount] | None = None
) -> np.ndarray:
    """(G, K) bool: mount k has a clear static line of sight to point g of `floor_grid(room,
    n_grid)` (`VisibilityMap.sees`; the room's mounts unless `mounts`)."""
    cand = tuple(room.mounts if mounts is None else mounts)
    cams = Cameras.from_mounts(cand)
    return VisibilityMap(room, cams).sees(floor_grid(room, n_grid))


def information_model(
    room: Room,
    n_occluders: int | None = None,
    n_grid: int = DEFAULT_GRID_POINTS,
    mounts: Sequence[Mount] | None = None,
    sees: np.ndarray | None = None,
) -> InformationModel:
    """Build the information model of the room's mounts (or `mounts`) at crowd size M (default:
    the room's); `sees`: their static visibility on `floor_grid(room, n_grid)` if known."""
    cand = tuple(room.mounts if mounts is None else mounts)
    m = room.crowd.count if n_occluders is None else int(n_occluders)
    pts = floor_grid(room, n_grid)
    cams = Cameras.from_mounts(cand)
    p = clear_view_probability(room, cams, pts, m, sees)
    weighted = p[..., None, None] * fisher_information(cams, pts)
    rmse_max = worst_case_rmse(pts)
    prior = (2.0 / rmse_max**2) * np.eye(2)
    return InformationModel(room, cand, pts, m, p, weighted, prior, rmse_max)
