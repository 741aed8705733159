"""The one occluder-prior spec (paper 4.4 and section 5): a mode and, for sensors, their noise σ_v.

Every layer speaks it, from the room's `[costs]` table and the command line down to the likelihood:

- `none`: no information (RMSE_occ = RMSE_max); the tracker uses the static occluders and the FOV.
- `perfect`: the true positions (RMSE_occ = 0); the tracker treats the people as static occluders.
- `sigma-v=S`: sensors that measure each person with noise N(0, S² I), filtered by a Kalman filter
  (section 5). The room's costs table names this mode `sensors` with `sigma_v = S`: both parse to
  the same `PriorSpec(PriorMode.SIGMA_V, S)`.
- `visual-hull`: the cameras' own scan lines intersected into a visual hull (4.4).

It lives in the base layer, beside `errors`, because the room (the lowest layer above the base)
already prices prior modes in its costs table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

from occplan.errors import ParameterError

__all__ = ["NO_PRIORS", "PERFECT_PRIORS", "PriorMode", "PriorSpec", "parse_prior"]


class PriorMode(StrEnum):
    """How the occluder priors are obtained (the value is the command-line spelling)."""

    NONE = "none"
    PERFECT = "perfect"
    SIGMA_V = "sigma-v"
    VISUAL_HULL = "visual-hull"


@dataclass(frozen=True)
class PriorSpec:
    """A prior mode and its parameter; `str(spec)` is the canonical spelling (`sigma-v=8`)."""

    mode: PriorMode
    sigma_v: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "mode", PriorMode(self.mode))
        if self.mode is PriorMode.SIGMA_V:
            s = self.sigma_v
            if s is None or not math.isfinite(s) or s <= 0:
                raise ParameterError(
                    "prior",
                    f"sigma-v must be positive and finite, got {s!r} "
                    "(use 'perfect' for 0 and 'none' for no information)",
                )
            object.__setattr__(self, "sigma_v", float(s))
        elif self.sigma_v is not None:
            raise ParameterError("prior", f"only sigma-v takes a noise level, not {self.mode}")

    def __str__(self) -> str:
        if self.mode is PriorMode.SIGMA_V:
            return f"sigma-v={self.sigma_v:g}"
        return self.mode.value

    @property
    def equivalent_sigma_v(self) -> float | None:
        """σ_v on the axis of Figs. 10-11: 0 for perfect, ∞ for none, S for sensors; None for the
        visual hull (its accuracy is measured, not set)."""
        if self.mode is PriorMode.PERFECT:
            return 0.0
        if self.mode is PriorMode.NONE:
            return math.inf
        return self.sigma_v

    @classmethod
    def of(cls, value: PriorSpec | str) -> PriorSpec:
        """`value` itself when it is a spec, else `parse_prior(value)`."""
        return value if isinstance(value, PriorSpec) else parse_prior(value)

    @classmethod
    def sensors(cls, sigma_v: float) -> PriorSpec:
        """The costs table's `sensors` mode with noise `sigma_v`."""
        return cls(PriorMode.SIGMA_V, sigma_v)


NO_PRIORS = PriorSpec(PriorMode.NONE)
PERFECT_PRIORS = PriorSpec(PriorMode.PERFECT)


def parse_prior(text: str) -> PriorSpec:
    """Parse `none`, `perfect`, `sigma-v=S` (S > 0; `sigma_v=S` too) or `visual-hull`, case and
    blanks ignored; ParameterError("prior", ...) otherwise."""
    t = str(text).strip().lower().replace(" ", "")
    if t in (PriorMode.NONE, PriorMode.PERFECT, PriorMode.VISUAL_HULL):
        return PriorSpec(PriorMode(t))
    if t.startswith(("sigma-v=", "sigma_v=")):
        raw = t.split("=", 1)[1]
        try:
            s = float(raw)
        except ValueError:
            raise ParameterError("prior", f"sigma-v needs a number, got {raw!r}") from None
        return PriorSpec(PriorMode.SIGMA_V, s)
    raise ParameterError(
        "prior",
        f"unknown prior {text!r}; use none, perfect, sigma-v=S (e.g. sigma-v=8) or visual-hull",
    )
