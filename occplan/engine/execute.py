"""One run of a config, as a worker executes it: the config's arguments handed to the run function.

`execute(room, config)` is what every executor calls (in a worker process or in this one). The run
function defaults to `occplan.engine.run.run_once`; any function of its signature that returns a
typed result (a dataclass with `to_dict` / `from_dict`) will do. This module is the entry of the
code fingerprint (`occplan.engine.config.SIMULATION_ENTRY`): it and everything it imports can
change a simulated number.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from occplan.engine.config import RunConfig
from occplan.engine.run import run_once
from occplan.errors import ParameterError
from occplan.model.room import Room
from occplan.tracking.filter import TrackerSettings

__all__ = ["RunFunction", "execute", "tracker_settings"]

#: The signature of `occplan.engine.run.run_once`: (room, mounts, n_occluders, prior, steps, seed,
#: settings, **world_options) -> a typed result.
RunFunction = Callable[..., Any]


def tracker_settings(config: RunConfig) -> TrackerSettings:
    """The tracker settings of a run (L particles, the resampler, further options)."""
    return TrackerSettings(
        n_particles=config.particles, resampler=config.resampler, **dict(config.tracker_options)
    )


def execute(room: Room, config: RunConfig, run_fn: RunFunction | None = None) -> Any:
    """Run one config and return the run function's typed result (`RunResult` by default)."""
    if room.content_hash != config.room_hash:
        raise ParameterError("room", "does not match the config's room hash")
    fn = run_once if run_fn is None else run_fn
    mounts = tuple(room.mount(m) for m in config.cameras)
    return fn(
        room,
        mounts,
        config.n_occluders,
        config.prior,
        config.steps,
        config.seed,
        tracker_settings(config),
        **dict(config.world_options),
    )
