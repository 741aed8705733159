"""What a recommended deployment guarantees (issue 14): one `Guarantee` per requirement, stated
even when nothing is required (coverage is always reported), and the N-1 table of `CameraLoss`.

A simulated guarantee is judged by its own one-sided confidence bound (the upper bound for an error,
the lower bound for a probability); a geometric one (blind floor, K-coverage, a zone's minimum camera
count) is exact for the grid it is computed on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

__all__ = ["CameraLoss", "Guarantee", "Sense"]


class Sense(StrEnum):
    """How a value meets its requirement: at most (an error, a share of blind floor) or at least
    (a probability, a share of covered floor, a camera count)."""

    AT_MOST = "<="
    AT_LEAST = ">="


@dataclass(frozen=True)
class Guarantee:
    """One requirement of the recommendation and how it is met.

    requirement: what is required, in words ("RMSE_tr", "P95 error", "blind floor", "2-coverage",
    "zone 'tills' DORI identify", ...); kind: a stable key for programs ("rmse_tr", "p95_error",
    "track_loss", "blind_fraction", "k_coverage", "zone_rmse", "zone_p95", "zone_min_cameras",
    "zone_dori"); zone: the zone's name or ""; required: the bound (None: reported, not required);
    value: the estimate (the mean over runs, or the geometric value); lower / upper: its confidence
    interval (equal to value when geometric); margin: how far the judged bound is inside the
    requirement, in the requirement's unit (negative: missed; NaN when nothing is required);
    binding: the requirement with the smallest relative margin; simulated: False for geometry."""

    requirement: str
    kind: str
    sense: Sense
    required: float | None
    value: float
    lower: float
    upper: float
    unit: str = ""
    zone: str = ""
    simulated: bool = True
    binding: bool = False

    @property
    def judged(self) -> float:
        """The bound the requirement is judged by: the upper bound of an at-most value, the lower
        bound of an at-least value."""
        return self.upper if self.sense is Sense.AT_MOST else self.lower

    @property
    def margin(self) -> float:
        if self.required is None or not math.isfinite(self.judged):
            return math.nan
        return (
            self.required - self.judged
            if self.sense is Sense.AT_MOST
            else self.judged - self.required
        )

    @property
    def relative_margin(self) -> float:
        """The margin as a share of the requirement (what `binding` compares)."""
        if self.required is None or self.required == 0:
            return self.margin
        return self.margin / abs(self.required)

    @property
    def met(self) -> bool:
        return self.required is None or (math.isfinite(self.margin) and self.margin >= 0)


@dataclass(frozen=True)
class CameraLoss:
    """The recommendation with one camera out: RMSE_tr and P95 error (means over runs with their
    two-sided 95% intervals) and whether every requirement still holds."""

    camera: str
    rmse_tr: float
    rmse_lower: float
    rmse_upper: float
    p95_error: float
    p95_lower: float
    p95_upper: float
    meets: bool
    simulated: bool = True  # False: ranked by the information model only, not simulated
    predicted_rmse: float = math.nan  # the information model's RMSE without this camera
