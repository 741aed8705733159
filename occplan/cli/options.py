"""Options shared by the commands, declared once, and the names of the API's parameters as flags.

A command writes `room: RoomArg` or `cameras: CamerasOpt = None`; errors raised below the CLI name
the API's parameter (`n_particles: must be at least 1`), and `flag_for` gives the option a user
typed (`--particles`), so the one red line speaks the user's language.
"""

from __future__ import annotations

import errno
import os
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
    "occlusion_region": "--occlusion-region",
    "robust_priors": "--robust-priors",
    "erf": "--erf",
    "perfect_softness": "--perfect-softness",
    "n_occluders": "--occluders",
    "occluders": "--occluders",
    "crowd_sizes": "--occluders",
    "cameras": "--cameras",
    "camera_sets": "--cameras",
    "max_cameras": "--max-cameras",
    "target_rmse": "--target-rmse",
    "p95_error": "--p95",
    "max_blind_fraction": "--max-blind",
    "survive_camera_loss": "--survive-camera-loss",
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
    "camera_height": "--camera-height",
    "occluder_height": "--occluder-height",
}


def flag_for(parameter: str) -> str:
    """The option a user types for an API parameter (the parameter itself when no flag sets it)."""
    return PARAMETER_FLAGS.get(parameter, parameter)


#: What `Figure.savefig` writes (the canvas's supported filetypes, `tests/test_output_paths.py`
#: checks the list against matplotlib's), less `.pgf`, which needs a LaTeX installation.
FIGURE_SUFFIXES = (
    ".png", ".svg", ".pdf", ".jpg", ".jpeg", ".tif", ".tiff", ".webp", ".gif", ".avif",
    ".eps", ".ps", ".svgz", ".raw", ".rgba",
)  # fmt: skip
#: Animated images the animation's writer (matplotlib's PillowWriter) can write, as far as the
#: installed Pillow saves every frame in that format (`animation_suffixes`).
_ANIMATION_CANDIDATES = (".gif", ".webp", ".apng", ".png", ".avif")
TRACE_SUFFIXES = (".npz",)
ROOM_SUFFIXES = (".toml",)


def animation_suffixes() -> tuple[str, ...]:
    """The animated-image suffixes the installed Pillow writes with every frame (`save_all`)."""
    from PIL import Image

    Image.init()
    ext = Image.registered_extensions()
    return tuple(s for s in _ANIMATION_CANDIDATES if ext.get(s) in Image.SAVE_ALL)


def _probe_folder(folder: Path, option: str, path: Path) -> None:
    """Create and remove a file in `folder`: the one sure test that we may write there (os.access
    says yes to root on a read-only mount)."""
    import tempfile

    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"{option} {path}: folder {folder} is not writable")
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".occplan-probe-"):
            pass
    except OSError as exc:  # a read-only mount (EROFS), or /proc (ENOENT), even as root
        why = "" if exc.errno == errno.ENOENT else f" ({exc.strerror or exc})"
        raise InputError(f"{option} {path}: folder {folder} is not writable{why}") from None


def _parent(path: Path, option: str) -> Path:
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.exists():
        raise InputError(f"{option} {path}: folder {parent} does not exist")
    if not parent.is_dir():
        raise InputError(f"{option} {path}: {parent} is not a folder")
    return parent


def check_output_file(
    path: Path | None, option: str, suffixes: tuple[str, ...] | None = None
) -> None:
    """Refuse, before any work, a file the command could not write at the end: a type it does not
    write (`suffixes`, lower case with the dot; None: any name), a folder given where a file is
    wanted, a parent folder that does not exist or is not writable, an existing file that is not
    writable. Writes nothing; an InputError names the option and the reason (exit code 2)."""
    if path is None:
        return
    path = Path(path)
    if path.is_dir() or str(path).endswith(("/", os.sep)):
        raise InputError(f"{option} {path}: is a folder; give a file name")
    if suffixes is not None and path.suffix.lower() not in suffixes:
        raise InputError(
            f"{option} {path}: unsupported file type {path.suffix or '(none)'!r}; "
            f"use {', '.join(suffixes)}"
        )
    parent = _parent(path, option)
    if path.exists():
        try:  # opening to append changes neither the content nor the modification time
            with path.open("ab"):
                pass
        except OSError as exc:
            raise InputError(f"{option} {path}: not writable ({exc.strerror or exc})") from None
    else:
        _probe_folder(parent, option, path)


def check_output_dir(path: Path | None, option: str) -> None:
    """Refuse, before any work, a folder the command could not fill: a file given where a folder is
    wanted, a parent folder that does not exist, a folder (or, for a new folder, its parent) that is
    not writable. Creates nothing (the command creates the folder when it writes)."""
    if path is None:
        return
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"{option} {path}: is a file, not a folder")
    if path.is_dir():
        _probe_folder(path, option, path)
    else:
        _probe_folder(_parent(path, option), option, path)


def check_store_path(path: Path | None, option: str = "--store") -> None:
    """A results store the command will write: a file (SQLite) in an existing, writable folder.
    The default (None: `.occplan/results.sqlite`) is created with its folder by the store."""
    check_output_file(path, option)


def ensure_out_dir(out: Path | None, option: str = "--out") -> None:
    """Check the output folder now (`check_output_dir`), so a bad --out fails before any work."""
    check_output_dir(out, option)


def cli_executor(executor: str, workers: int | None, scheduler: str | None, tls: tuple) -> Any:
    from occplan.engine.executors import make_executor, tls_security

    security = None
    if scheduler and scheduler.startswith("tls://"):
        security = tls_security(*tls)
    elif any(tls):
        raise InputError("--tls-ca-file/--tls-cert/--tls-key: only with a tls:// --scheduler")
    return make_executor(executor, workers, scheduler, security)


# The tracker settings of issue 16 (docs/tracker.md "Using the settings"): track, sweep, plan.
OcclusionRegionOpt: Any = typer.Option(
    "rectangle",
    "--occlusion-region",
    help="Region of occluder centres that block a view in q (eq. 4): rectangle (the paper's "
    "A_s(x)) or capsule (A_s(x) plus half-discs of radius D/2, what the world simulates).",
)
RobustPriorsOpt: Any = typer.Option(
    False,
    "--robust-priors/--no-robust-priors",
    help="Mix the priors' occlusion model with the no-prior model at a weight learned online.",
)
ErfOpt: Any = typer.Option(
    "fast",
    "--erf",
    help="erf in the likelihood: fast (the default), exact (math.erf, slower) or tail "
    "(accurate to 1e-3 relative down to p = 1e-12).",
)

PerfectSoftnessOpt: Any = typer.Option(
    0.0,
    "--perfect-softness",
    help="Soft edges for perfect priors: a person blocks a view with probability "
    "Phi((D/2 - r)/S), r its distance from the sight line, S this value in room units (0: the "
    "paper's 0/1 model; 0.1 measured in docs/reproduction.md). Other prior modes ignore it.",
)


def tracker_options(
    occlusion_region: str, robust_priors: bool, erf: str, perfect_softness: float = 0.0
) -> dict[str, Any]:
    """The TrackerSettings fields these options set, only those off their default, so a run with
    the defaults keeps its store key; checked here, so a bad value is one line before any work."""
    from occplan.tracking.filter import MODEL_FIELDS, TrackerSettings

    given = dict(
        zip(MODEL_FIELDS, (occlusion_region, robust_priors, erf, perfect_softness), strict=True)
    )
    default = TrackerSettings()
    options = {k: v for k, v in given.items() if v != getattr(default, k)}
    TrackerSettings(**options)  # a bad value raises ParameterError naming its option
    return options
