"""The room's costs table (`[costs]`): what obtaining occluder priors costs, per prior mode.

Each prior mode (section 5: none, the visual hull, sensors with noise sigma_v, perfect) has a
fixed cost plus a cost per installed camera; the planner prices a configuration with it.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, replace
from typing import Any

from occplan.model.room_reader import RoomReader, type_name
from occplan.prior_spec import PriorMode, PriorSpec

PRIOR_MODE_KINDS = ("none", "visual-hull", "sensors", "perfect")


@dataclass(frozen=True)
class PriorModeCost:
    """Cost of obtaining occluder priors one way (`spec`): a fixed cost plus a cost per installed
    camera. The room file's `sensors` mode with `sigma_v = S` is `PriorSpec.sensors(S)`."""

    spec: PriorSpec
    cost: float = 0.0
    cost_per_camera: float = 0.0

    @property
    def mode(self) -> str:
        """The mode as the room file spells it (one of PRIOR_MODE_KINDS: `sensors`, not `sigma-v`)."""
        return "sensors" if self.spec.mode is PriorMode.SIGMA_V else self.spec.mode.value

    @property
    def sigma_v(self) -> float | None:
        return self.spec.sigma_v

    def to_dict(self) -> dict[str, Any]:
        """The `[[costs.prior_modes]]` entry of a room file (unset fields left out)."""
        fields = (
            ("mode", self.mode),
            ("cost", self.cost),
            ("cost_per_camera", self.cost_per_camera),
            ("sigma_v", self.sigma_v),
        )
        return {k: v for k, v in fields if v is not None}


DEFAULT_PRIOR_MODE_COSTS: tuple[PriorModeCost, ...] = (
    PriorModeCost(PriorSpec(PriorMode.NONE), 0.0, 0.0),
    PriorModeCost(PriorSpec(PriorMode.VISUAL_HULL), 0.0, 0.05),
    PriorModeCost(PriorSpec.sensors(8.0), 2.0, 0.0),
    PriorModeCost(PriorSpec(PriorMode.PERFECT), 20.0, 0.0),
)


#: σ_v of the default `sensors` prior mode as a share of the room's size (√ floor area): the
#: paper's σ_v = 8 in its 100 x 100 room (section 5), so a default prior is as informative relative
#: to the room (and to RMSE_max, which grows with it) as the paper's, whatever the units.
SIGMA_V_SHARE = 0.08


def default_prior_modes(floor_area: float) -> tuple[PriorModeCost, ...]:
    """The default prior modes and costs with the sensors' σ_v scaled to the room: SIGMA_V_SHARE x
    √ floor area, to two significant figures (8 in the paper's 100 x 100 room)."""
    sigma_v = float(f"{SIGMA_V_SHARE * math.sqrt(floor_area):.2g}")
    return tuple(
        replace(p, spec=PriorSpec.sensors(sigma_v)) if p.spec.mode is PriorMode.SIGMA_V else p
        for p in DEFAULT_PRIOR_MODE_COSTS
    )


@dataclass(frozen=True)
class Costs:
    currency: str = "unit"
    prior_modes: tuple[PriorModeCost, ...] = DEFAULT_PRIOR_MODE_COSTS


COST_KEYS = {"currency", "prior_modes"}
PRIOR_COST_KEYS = {"mode", "cost", "cost_per_camera", "sigma_v"}


def read_costs(r: RoomReader, raw: Any, floor_area: float) -> Costs:
    """The `[costs]` table; without `prior_modes`, the default modes scaled to the room's size."""
    t = r.table(raw, "costs")
    r.keys(t, COST_KEYS, "costs")
    currency = r.string(t.get("currency", "unit"), "costs.currency")
    if "prior_modes" not in t:
        return Costs(currency=currency, prior_modes=default_prior_modes(floor_area))
    modes_raw = t["prior_modes"]
    if not isinstance(modes_raw, list):
        raise r.fail("costs.prior_modes", f"expected a list, got {type_name(modes_raw)}")
    modes: list[PriorModeCost] = []
    for i, p_raw in enumerate(modes_raw):
        path = f"costs.prior_modes[{i}]"
        p = r.table(p_raw, path)
        r.keys(p, PRIOR_COST_KEYS, path)
        mode = r.string(r.required(p, "mode", path), f"{path}.mode")
        if mode not in PRIOR_MODE_KINDS:
            close = difflib.get_close_matches(str(mode), PRIOR_MODE_KINDS, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise r.fail(
                f"{path}.mode",
                f"unknown mode {mode!r}; use one of {', '.join(PRIOR_MODE_KINDS)}{hint}",
            )
        cost = r.number(p.get("cost", 0.0), f"{path}.cost", minimum=0.0)
        per_cam = r.number(p.get("cost_per_camera", 0.0), f"{path}.cost_per_camera", minimum=0.0)
        if mode == "sensors":
            sigma_v = r.number(r.required(p, "sigma_v", path), f"{path}.sigma_v", positive=True)
            spec = PriorSpec.sensors(sigma_v)
        elif "sigma_v" in p:
            raise r.fail(f"{path}.sigma_v", "only a 'sensors' mode takes sigma_v")
        else:
            spec = PriorSpec(PriorMode(mode))
        modes.append(PriorModeCost(spec, cost, per_cam))
    return Costs(currency=currency, prior_modes=tuple(modes))
