"""Occluder priors by prior mode (paper 4.4 and section 5): `make_priors` picks the producer.

One `occplan.prior_spec.PriorSpec` travels from the room file or the command line to here; its mode
chooses, once, which module produces the priors:

- `none`, `perfect`: the two extremes of section 5 (`occplan.priors.occluder_priors`);
- `sigma-v=S`: sensors and a Kalman filter (`occplan.priors.kalman`);
- `visual-hull`: the cameras' own scan lines intersected into a visual hull
  (`occplan.priors.hull_priors`); the number of priors K may then differ from M.

A new prior mode is a new member of `PriorMode`, a producer module in this package and one more
case below.
"""

from __future__ import annotations

import numpy as np

from occplan.errors import ParameterError
from occplan.model.camera import Cameras
from occplan.model.room import Room
from occplan.model.scene import Scene
from occplan.model.world import WorldTrace
from occplan.prior_spec import PriorMode, PriorSpec
from occplan.priors.hull_priors import visual_hull_mode
from occplan.priors.kalman import sensor_priors
from occplan.priors.occluder_priors import OccluderPriors, no_priors, perfect_priors

__all__ = ["make_priors"]


def make_priors(
    trace: WorldTrace,
    spec: PriorSpec | str,
    room: Room,
    rng: np.random.Generator,
    *,
    scene: Scene | None = None,
) -> OccluderPriors:
    """Priors for the people of `trace` by the mode of `spec` (rng: the "priors" stream).

    `scene`: the trace's room and cameras, whose free spaces the Kalman filter's motion model uses
    (and keeps) and whose cameras the visual hull sees with; built from `room` and the trace's
    cameras when not given."""
    spec = PriorSpec.of(spec)
    if scene is not None and not scene.belongs_to(room):
        raise ParameterError("scene", "the scene was built for another room")
    match spec.mode:
        case PriorMode.NONE:
            return no_priors(trace, room)
        case PriorMode.PERFECT:
            return perfect_priors(trace, room)
        case PriorMode.SIGMA_V:
            people = None
            if scene is not None and trace.n_occluders:
                people = scene.free_space(trace.diameter / 2.0)
            return sensor_priors(trace, spec, room, rng, people)
        case PriorMode.VISUAL_HULL:
            if scene is None:
                scene = Scene(room, Cameras.from_mounts([room.mount(c) for c in trace.camera_ids]))
            return visual_hull_mode(trace, scene)
    raise ParameterError("prior", f"no producer for prior mode {spec.mode!r}")
