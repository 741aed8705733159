"""Options shared by the commands, declared once, and the names of the API's parameters as flags.

A command writes `room: RoomArg` or `cameras: CamerasOpt = None`; errors raised below the CLI name
the API's parameter (`n_particles: must be at least 1`), and `flag_for` gives the option a user
typed (`--particles`), so the one red line speaks the user's language.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

RoomArg = Annotated[
    Path,
    typer.Argument(
        metavar="ROOM",
        help="Room file, or the name of a bundled room (occplan rooms lists them).",
        show_default=False,
    ),
]
CamerasOpt = Annotated[
    str | None,
    typer.Option(
        "--cameras",
        "-c",
        help="Camera set id, a count N, or mount ids a,b,c (default: all mounts).",
        show_default=False,
    ),
]
OccludersOpt = Annotated[
    int | None,
    typer.Option(
        "--occluders",
        "-m",
        help="Moving occluders M (default: the room's crowd.count).",
        show_default=False,
    ),
]

#: API parameter (as errors below the CLI name it) -> the option that sets it.
PARAMETER_FLAGS: dict[str, str] = {
    "prior": "--prior",
    "priors": "--prior",
    "n_particles": "--particles",
    "particles": "--particles",
    "steps": "--steps",
    "runs": "--runs",
    "seed": "--seed",
    "resampler": "--resampler",
    "n_occluders": "--occluders",
    "occluders": "--occluders",
    "crowd_sizes": "--occluders",
    "cameras": "--cameras",
    "camera_sets": "--cameras",
    "max_cameras": "--max-cameras",
    "target_rmse": "--target-rmse",
    "confidence": "--confidence",
    "fidelity": "--fidelity",
    "workers": "--workers",
    "scheduler": "--scheduler",
    "executor": "--executor",
    "sigma_v": "--sigma-v",
}


def flag_for(parameter: str) -> str:
    """The option a user types for an API parameter (the parameter itself when no flag sets it)."""
    return PARAMETER_FLAGS.get(parameter, parameter)
