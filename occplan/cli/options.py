"""Options shared by the commands, declared once, and the names of the API's parameters as flags.

A command writes `room: RoomArg` or `cameras: CamerasOpt = None`; errors raised below the CLI name
the API's parameter (`n_particles: must be at least 1`), and `flag_for` gives the option a user
typed (`--particles`), so the one red line speaks the user's language.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from occplan.errors import InputError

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

STORE_HELP = "Results store (SQLite). Default: .occplan/results.sqlite in the working directory."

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
    "tls_ca_file": "--tls-ca-file",
    "tls_cert": "--tls-cert",
    "tls_key": "--tls-key",
    "sigma_v": "--sigma-v",
    "units": "--units",
    "wall_thickness": "--wall-thickness",
    "height": "--height",
    "up": "--up",
    "mount_spacing": "--mount-spacing",
    "fov_deg": "--fov",
}


def flag_for(parameter: str) -> str:
    """The option a user types for an API parameter (the parameter itself when no flag sets it)."""
    return PARAMETER_FLAGS.get(parameter, parameter)


def ensure_out_dir(out: Path | None) -> None:
    """Create the output folder now, so a bad --out fails before any simulation."""
    if out is None:
        return
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out: cannot create {out} ({exc.strerror or exc})") from None


def cli_executor(executor: str, workers: int | None, scheduler: str | None, tls: tuple) -> Any:
    from occplan.engine.executors import make_executor, tls_security

    security = None
    if scheduler and scheduler.startswith("tls://"):
        security = tls_security(*tls)
    elif any(tls):
        raise InputError("--tls-ca-file/--tls-cert/--tls-key: only with a tls:// --scheduler")
    return make_executor(executor, workers, scheduler, security)
