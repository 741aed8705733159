"""The paper's camera model (eqs. 1-2, Appendix A), vectorised over points and cameras.

Conventions. A camera at c looking along heading ψ (radians, CCW from +x). For a point x with
r = x - c, the depth along the optical axis and the lateral offset (positive to the camera's left) are

    d(x) = cos ψ r_x + sin ψ r_y,     h(x) = -sin ψ r_x + cos ψ r_y.

This is the paper's Appendix A with θ = ψ + π (the paper's θ points from the scene to the camera).
The scan-line measurement is z = f h(x) / d(x) pixels (eq. 1), with noise std σ_v(x) from eq. 2.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from occplan.model.room import Mount


@dataclass(frozen=True, eq=False)
class Cameras:
    """N cameras as arrays (one row per camera), built from mounts with `Cameras.from_mounts`."""

    ids: tuple[str, ...]
    positions: np.ndarray  # (N, 2)
    headings: np.ndarray  # (N,) radians
    focal_px: np.ndarray  # (N,)
    half_fov: np.ndarray  # (N,) radians
    max_range: np.ndarray  # (N,) np.inf when unlimited
    sigma_pos: np.ndarray  # (N,)
    sigma_theta: np.ndarray  # (N,)
    sigma_read: np.ndarray  # (N,) pixels
    p_detect: np.ndarray  # (N,)
    costs: np.ndarray  # (N,)
    # Mounting height (issue 13). A 2-D room's cameras: height 0, tilt 0, half_vfov pi/2, which with
    # the room's crowd height +inf and visible height 0 is the paper's flat model exactly.
    heights: np.ndarray | None = None  # (N,) above the floor
    tilts: np.ndarray | None = None  # (N,) radians below horizontal
    half_vfov: np.ndarray | None = None  # (N,) radians

    def __post_init__(self) -> None:
        n = len(self.ids)
        for name, default in (("heights", 0.0), ("tilts", 0.0), ("half_vfov", np.pi / 2)):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.full(n, default))

    @property
    def has_height(self) -> bool:
        """True when the cameras have mounting heights (the 2.5-D model applies)."""
        heights = self.heights
        assert heights is not None  # set in __post_init__
        return bool(np.any(heights > 0.0))

    @classmethod
    def from_mounts(cls, mounts: Sequence[Mount]) -> Cameras:
        m = list(mounts)

        def arr(get) -> np.ndarray:
            return np.array([get(x) for x in m], dtype=float)

        return cls(
            ids=tuple(x.id for x in m),
            positions=arr(lambda x: x.position).reshape(len(m), 2),
            headings=arr(lambda x: x.heading),
            focal_px=arr(lambda x: x.model.focal_px),
            half_fov=np.radians(arr(lambda x: x.model.fov_deg)) / 2.0,
            max_range=arr(lambda x: x.model.max_range if x.model.max_range > 0 else np.inf),
            sigma_pos=arr(lambda x: x.model.sigma_pos),
            sigma_theta=arr(lambda x: x.model.sigma_theta),
            sigma_read=arr(lambda x: x.model.sigma_read_px),
            p_detect=arr(lambda x: x.model.p_detect),
            costs=arr(lambda x: x.model.cost),
            heights=arr(lambda x: 0.0 if x.model.height is None else x.model.height),
            tilts=np.radians(arr(lambda x: 0.0 if x.model.height is None else x.model.tilt_deg)),
            half_vfov=np.radians(
                arr(lambda x: 180.0 if x.model.height is None else x.model.vfov_deg)
            )
            / 2.0,
        )

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def n_cameras(self) -> int:
        return len(self.ids)

    def subset(self, index: Sequence[int] | np.ndarray) -> Cameras:
        idx = np.asarray(index, dtype=int)
        return Cameras(
            ids=tuple(self.ids[i] for i in idx),
            **{
                name: getattr(self, name)[idx]
                for name in (
                    "positions",
                    "headings",
                    "focal_px",
                    "half_fov",
                    "max_range",
                    "sigma_pos",
                    "sigma_theta",
                    "sigma_read",
                    "p_detect",
                    "costs",
                    "heights",
                    "tilts",
                    "half_vfov",
                )
            },
        )


def camera_frame(cameras: Cameras, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lateral h(x) and depth d(x) of (L, 2) points in every camera's frame: two (L, N) arrays."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    rx = pts[:, None, 0] - cameras.positions[None, :, 0]
    ry = pts[:, None, 1] - cameras.positions[None, :, 1]
    c, s = np.cos(cameras.headings), np.sin(cameras.headings)
    depth = c * rx + s * ry
    lateral = -s * rx + c * ry
    return lateral, depth


def project(cameras: Cameras, points: np.ndarray) -> np.ndarray:
    """Noise-free scan-line coordinate z = f h(x)/d(x) in pixels, eq. 1: (L, N). NaN behind the camera."""
    lateral, depth = camera_frame(cameras, points)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = cameras.focal_px * lateral / depth
    return np.where(depth > 0, z, np.nan)


def measurement_std(cameras: Cameras, points: np.ndarray) -> np.ndarray:
    """σ_v_i(x) of eq. 2, (L, N):

    σ_v² = f² (1 + h²/d²)² σ_θ² + f² (h² + d²)/d⁴ σ_pos² + σ_read².
    """
    lateral, depth = camera_frame(cameras, points)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio2 = (lateral / depth) ** 2
        f2 = cameras.focal_px**2
        var = (
            f2 * (1.0 + ratio2) ** 2 * cameras.sigma_theta**2
            + f2 * (lateral**2 + depth**2) / depth**4 * cameras.sigma_pos**2
            + cameras.sigma_read**2
        )
    return np.where(depth > 0, np.sqrt(var), np.nan)


def in_field_of_view(cameras: Cameras, points: np.ndarray) -> np.ndarray:
    """True where x is in front of camera i, inside its FOV wedge and within range: (L, N) bool.

    Geometry only (static occluders are the visibility module's business)."""
    lateral, depth = camera_frame(cameras, points)
    inside = (depth > 0) & (np.abs(lateral) <= np.tan(cameras.half_fov) * depth)
    dist2 = lateral**2 + depth**2
    return inside & (dist2 <= cameras.max_range**2)
