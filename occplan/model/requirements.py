"""What a deployment must guarantee (issue 14): the room's `[requirements]` and `[[zones]]`, and the
pixel-density (DORI) bands of IEC 62676-4.

Lengths (`target_rmse`, `p95_error`, `track_loss_distance`, zone `max_rmse`, ...) are in the room's
units. Pixel densities are in pixels per metre at the person (the standard's unit); a room in
`unit`s is read as metres for them (`METRES_PER_UNIT`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shapely.geometry import Polygon

__all__ = [
    "DORI_EDITION",
    "DORI_PX_PER_M",
    "METRES_PER_UNIT",
    "Coverage",
    "Requirements",
    "Zone",
    "px_per_m_of",
]

#: The edition whose bands the words name (FIELD.md; the 2025 edition revised them: give
#: `min_px_per_m` directly to use another table).
DORI_EDITION = "IEC 62676-4:2014"
#: Pixels per metre at the target, IEC 62676-4:2014 (detect, observe, recognise, identify).
DORI_PX_PER_M: dict[str, float] = {
    "detect": 25.0,
    "observe": 62.5,
    "recognise": 125.0,
    "identify": 250.0,
}
#: Metres per room unit (a room in `unit`s is read as metres for pixel densities).
METRES_PER_UNIT: dict[str, float] = {
    "m": 1.0,
    "cm": 0.01,
    "mm": 0.001,
    "ft": 0.3048,
    "in": 0.0254,
    "unit": 1.0,
}
#: Default share of the time a zone's DORI density must hold (issue 14).
DEFAULT_DORI_PROBABILITY = 0.9


def px_per_m_of(dori: str) -> float:
    """The 2014 edition's pixel density for a DORI word (KeyError for an unknown word)."""
    return DORI_PX_PER_M[dori]


@dataclass(frozen=True)
class Coverage:
    """`min_coverage`: at least `fraction` of the free floor is seen by at least `cameras` cameras
    (static occluders and walls only: people move, this is the floor the design can ever see)."""

    cameras: int
    fraction: float


@dataclass(frozen=True)
class Requirements:
    """The room's `[requirements]`; None (or False) means not required.

    target_rmse: RMSE_tr (the CLI's target overrides it); p95_error: 95th percentile of the per-step
    position error; max_blind_fraction: share of the free floor no camera sees; min_coverage:
    K-coverage; survive_camera_loss: every requirement holds with any one camera out; max_track_loss:
    share of steps whose error exceeds `track_loss_distance` (None: `default_track_loss_distance`).
    """

    target_rmse: float | None = None
    p95_error: float | None = None
    max_blind_fraction: float | None = None
    min_coverage: Coverage | None = None
    survive_camera_loss: bool = False
    max_track_loss: float | None = None
    track_loss_distance: float | None = None

    @property
    def is_empty(self) -> bool:
        return self == Requirements()


def default_track_loss_distance(crowd_diameter: float) -> float:
    """A step counts as a lost track when the error exceeds two body widths (2 D): the estimate
    then sits on someone else, not on the person tracked (docs/planner.md)."""
    return 2.0 * crowd_diameter


@dataclass(frozen=True)
class Zone:
    """A named part of the floor with its own requirements (`[[zones]]`).

    max_rmse / p95_error: of the steps the person spends in the zone; min_cameras: every point of
    the zone's free floor seen by at least that many cameras; dori / min_px_per_m: the pixel density
    at the person; dori_probability: the share of the zone's steps the person must be seen,
    unobstructed by walls and people, by at least one camera at that density."""

    name: str
    polygon: Polygon
    max_rmse: float | None = None
    p95_error: float | None = None
    min_cameras: int | None = None
    dori: str | None = None
    min_px_per_m: float | None = None
    dori_probability: float = DEFAULT_DORI_PROBABILITY

    @property
    def px_per_m(self) -> float | None:
        """The density the zone asks for: `min_px_per_m` when given, else its DORI word's."""
        if self.min_px_per_m is not None:
            return self.min_px_per_m
        return None if self.dori is None else px_per_m_of(self.dori)

    @property
    def has_requirement(self) -> bool:
        return any(
            v is not None for v in (self.max_rmse, self.p95_error, self.min_cameras, self.px_per_m)
        )


def pixel_density(focal_px: float, distance: float, units: str) -> float:
    """Pixels per metre at a point `distance` (room units, slant when the camera hangs high) from a
    camera of focal length `focal_px` (FIELD.md: f / distance)."""
    metres = distance * METRES_PER_UNIT[units]
    return math.inf if metres <= 0 else focal_px / metres
