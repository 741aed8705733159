"""CLI commands of the experiment engine: `sweep`, `store info|export|prune`.

A thin layer over occplan.engine.sweep, occplan.engine.executors and occplan.engine.store: parsing,
progress, tables and files only.
"""

from __future__ import annotations

import csv
import json
import math
import re
import sys
from pathlib import Path
from typing import Any

import typer
from rich.markup import escape
from rich.table import Table

from occplan.cli.app import OccplanTyper, app, console, err_console
from occplan.cli.options import (
    STORE_HELP,
    ErfOpt,
    OcclusionRegionOpt,
    PerfectSoftnessOpt,
    RobustPriorsOpt,
    RoomArg,
    check_output_dir,
    check_output_file,
    check_store_path,
    cli_executor,
    tracker_options,
)
from occplan.errors import InputError
from occplan.output.format import format_interval, format_number
from occplan.output.labels import camera_set_label


def _fmt(x: float) -> str:
    """Two decimals; `-` for a missing value, `inf` for an infinite one."""
    return format_number(x, 2, fixed=True, missing="-", show_inf=True)


def _ci(mean: float, ci: tuple[float, float]) -> str:
    """The 95% CI as `lo–hi`, two decimals (`0.00–inf` with one run)."""
    return format_interval(*ci, 2, fixed=True, missing="-")


def summary_table(room: Any, summaries: list[Any], title: str) -> Table:
    """One row per configuration: mean RMSE_tr over runs with its 95% CI."""
    from rich import box

    t = Table(
        title=title,
        title_justify="left",
        box=box.SIMPLE_HEAD,
        padding=(0, 1),
        collapse_padding=True,
        show_edge=False,
    )
    for col, just in (
        ("cameras", "left"),
        ("N", "right"),
        ("prior", "left"),
        ("M", "right"),
        ("runs", "right"),
        ("RMSE_tr", "right"),
        ("95% CI", "right"),
        ("P95", "right"),
        ("loss", "right"),
        ("ANEES", "right"),
        ("RMSE_occ", "right"),
        ("RMSE_max", "right"),
        ("ms/step", "right"),
    ):
        t.add_column(col, justify=just, no_wrap=True)
    for s in summaries:
        t.add_row(
            escape(camera_set_label(room, s.cameras)),
            str(s.n_cameras),
            str(s.prior),
            str(s.n_occluders),
            str(s.runs),
            _fmt(s.rmse_tr),
            _ci(s.rmse_tr, s.rmse_tr_ci95),
            _fmt(s.extra.get("p95_error", math.nan)),
            _pct(s.extra.get("track_loss", math.nan)),
            format_number(s.extra.get("anees", math.nan), 3, missing="-"),
            _fmt(s.rmse_occ),
            _fmt(s.rmse_max),
            _fmt(s.ms_per_step),
        )
    return t


def _pct(x: float) -> str:
    """A share as a percentage, one decimal; `-` for a missing value."""
    return "-" if not math.isfinite(x) else f"{100 * x:.1f}%"


#: Per-zone statistics of a summary, in column order (CSV: `zone:<name>:<statistic>`).
ZONE_STATS = ("rmse", "p95", "dori_probability", "steps")


def zone_table(room: Any, summaries: list[Any]) -> Table | None:
    """One row per (configuration, zone): the zone's mean RMSE, P95, DORI probability and steps
    over the runs; None when no configuration has zones."""
    from rich import box

    rows = [(s, name, z) for s in summaries for name, z in s.zones.items()]
    if not rows:
        return None
    t = Table(title="zones (means over runs)", title_justify="left", box=box.SIMPLE_HEAD)
    for col in ("cameras", "prior", "M", "zone", "steps", "RMSE", "P95", "DORI prob."):
        t.add_column(col, justify="left" if col in ("cameras", "prior", "zone") else "right")
    for s, name, z in rows:
        t.add_row(
            escape(camera_set_label(room, s.cameras)),
            str(s.prior),
            str(s.n_occluders),
            escape(name),
            format_number(z.get("steps", math.nan), 0, fixed=True, missing="-"),
            _fmt(z.get("rmse", math.nan)),
            _fmt(z.get("p95", math.nan)),
            _pct(z.get("dori_probability", math.nan)),
        )
    return t


SUMMARY_COLUMNS = (
    "cameras",
    "n_cameras",
    "prior",
    "occluders",
    "runs",
    "steps",
    "particles",
    "rmse_tr",
    "rmse_tr_ci95_lo",
    "rmse_tr_ci95_hi",
    "rmse_occ",
    "rmse_max",
    "p95_error",
    "track_loss",
    "anees",
    "recoveries",
    "ms_per_step",
)


def write_summaries(out: Path, room: Any, result: Any, settings: dict[str, Any]) -> None:
    """sweep.csv (one row per configuration) and sweep.json (configurations and every run)."""
    out.mkdir(parents=True, exist_ok=True)
    summaries = result.summaries()
    zone_names = list(dict.fromkeys(name for s in summaries for name in s.zones))
    zone_cols = [f"zone:{name}:{k}" for name in zone_names for k in ZONE_STATS]
    with (out / "sweep.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([*SUMMARY_COLUMNS, *zone_cols])
        for s in summaries:
            w.writerow(
                [
                    " ".join(s.cameras),
                    s.n_cameras,
                    str(s.prior),
                    s.n_occluders,
                    s.runs,
                    s.config.steps,
                    s.config.particles,
                    s.rmse_tr,
                    s.rmse_tr_ci95[0],
                    s.rmse_tr_ci95[1],
                    s.rmse_occ,
                    s.rmse_max,
                    s.extra.get("p95_error", math.nan),
                    s.extra.get("track_loss", math.nan),
                    s.extra.get("anees", math.nan),
                    s.recoveries,
                    s.ms_per_step,
                    *(
                        s.zones.get(name, {}).get(k, math.nan)
                        for name in zone_names
                        for k in ZONE_STATS
                    ),
                ]
            )
    from occplan.engine.store import plain

    doc = {
        "room": room.name,
        "room_source": room.source,
        "room_hash": room.content_hash,
        **settings,
        "configurations": [
            {"label": camera_set_label(room, s.cameras), **s.to_dict()} for s in summaries
        ],
        "runs": [
            {"key": r.config.key(), "config": r.config.to_dict(), "result": r.result.to_dict()}
            for r in result.records
        ],
    }
    (out / "sweep.json").write_text(json.dumps(plain(doc), indent=1) + "\n")


@app.command("sweep")
def sweep(
    room_file: RoomArg,
    cameras: list[str] = typer.Option(
        None,
        "--cameras",
        "-c",
        help="Camera sets: a range 2..8 (each N as --cameras N picks it), a count, a camera-set id "
        "or a comma list of mount ids; several separated by ';' or by repeating the option. "
        "Default: all mounts.",
    ),
    prior: list[str] = typer.Option(
        ["none"], "--prior", "-p", help="Prior modes, comma list: none,sigma-v=8,perfect."
    ),
    occluders: str = typer.Option(
        None,
        "--occluders",
        "-m",
        help="Crowd sizes M: 40, 0,20,40 or 0..80:20. Default: the room's.",
    ),
    runs: int = typer.Option(5, "--runs", "-r", help="Runs (world seeds) per configuration."),
    steps: int = typer.Option(4000, "--steps", "-t", help="Time steps per run."),
    particles: int = typer.Option(1000, "--particles", "-l", help="Particles L."),
    resampler: str = typer.Option("systematic", "--resampler", help="Resampling scheme."),
    occlusion_region: str = OcclusionRegionOpt,
    robust_priors: bool = RobustPriorsOpt,
    erf: str = ErfOpt,
    perfect_softness: float = PerfectSoftnessOpt,
    seed: int = typer.Option(0, "--seed", help="Base seed; run r uses run_seed(seed, r)."),
    executor: str = typer.Option("local", "--executor", help="local (process pool) or dask."),
    workers: int = typer.Option(
        None, "--workers", "-w", help="Worker processes (default: all cores)."
    ),
    scheduler: str = typer.Option(
        None, "--scheduler", help="Dask scheduler address (tcp://host:8786, tls://...)."
    ),
    tls_ca_file: str = typer.Option(None, "--tls-ca-file", help="CA file for a tls:// scheduler."),
    tls_cert: str = typer.Option(None, "--tls-cert", help="Client certificate (tls://)."),
    tls_key: str = typer.Option(None, "--tls-key", help="Client private key (tls://)."),
    store: Path = typer.Option(None, "--store", help=STORE_HELP),
    out: Path = typer.Option(None, "--out", "-o", help="Write sweep.csv and sweep.json here."),
    json_out: bool = typer.Option(False, "--json", help="Print the configurations as JSON."),
) -> None:
    """Run a Monte Carlo sweep: camera sets x priors x crowd sizes x runs, cached in the store.

    Only runs missing from the store are computed; Ctrl-C keeps every finished run (the same command resumes).

    Same numbers whichever executor and worker count.
    """
    check_output_dir(out, "--out")  # every output path before any work
    check_store_path(store)
    options = tracker_options(occlusion_region, robust_priors, erf, perfect_softness)  # keyed
    from occplan.cli.parsing import parse_camera_sets, parse_int_list, parse_priors
    from occplan.engine.store import open_store
    from occplan.engine.sweep import Sweep, SweepInterrupted, run_sweep
    from occplan.model.bundled import resolve_room_path
    from occplan.model.room import load_room
    from occplan.output.progress import RichProgress

    room = load_room(resolve_room_path(room_file))
    sets = parse_camera_sets(room, cameras or ["all"])
    crowd = parse_int_list(occluders, "--occluders") if occluders else [room.crowd.count]
    sw = Sweep(
        room=room,
        camera_sets=tuple(sets),
        priors=tuple(parse_priors(prior)),
        crowd_sizes=tuple(crowd),
        runs=runs,
        steps=steps,
        particles=particles,
        resampler=resampler,
        base_seed=seed,
        tracker_options=tuple(options.items()),
    )
    ex = cli_executor(executor, workers, scheduler, (tls_ca_file, tls_cert, tls_key))
    with open_store(store) as st:
        try:
            with ex:
                bar = None if json_out else RichProgress("runs", err_console)
                result = run_sweep(room, sw, store=st, executor=ex, progress=bar)
        except SweepInterrupted as exc:
            err_console.print(f"[yellow]{escape(str(exc))}[/]", highlight=False, soft_wrap=True)
            raise typer.Exit(130) from None
        store_path = st.path
    settings = {
        "steps": steps,
        "particles": particles,
        "resampler": resampler,
        "occlusion_region": occlusion_region,
        "robust_priors": robust_priors,
        "erf": erf,
        "perfect_softness": perfect_softness,
        "runs": runs,
        "seed": seed,
        "executor": executor,
        "computed": result.computed,
        "from_store": result.cached,
    }
    if out is not None:
        write_summaries(out, room, result, settings)
    if json_out:
        from occplan.engine.store import plain

        doc = [s.to_dict() for s in result.summaries()]
        sys.stdout.write(json.dumps(plain(doc), indent=1) + "\n")
        return
    console.print(
        summary_table(
            room,
            result.summaries(),
            f"{room.name}: {result.computed} runs computed, {result.cached} from {store_path} "
            f"({result.seconds:.1f} s)",
        )
    )
    zones = zone_table(room, result.summaries())
    if zones is not None:
        console.print(zones)
    if out is not None:
        console.print(f"wrote {escape(str(out / 'sweep.csv'))} and sweep.json", highlight=False)


# ---------------------------------------------------------------------------------------------
# occplan store info | export | prune
# ---------------------------------------------------------------------------------------------

store_app = OccplanTyper(help="Show, export or prune the results store.", no_args_is_help=True)
app.add_typer(store_app, name="store")

_DURATION = re.compile(r"^\s*(\d+(?:\.\d+)?)\s*([smhdw]?)\s*$")
_UNIT_S = {"": 86400.0, "s": 1.0, "m": 60.0, "h": 3600.0, "d": 86400.0, "w": 604800.0}


def parse_duration(text: str) -> float:
    """`30d`, `12h`, `90m`, `3600s`, `2w` (a bare number is days) -> seconds."""
    m = _DURATION.match(text)
    if not m:
        raise InputError(f"--older-than: {text!r} is not a duration like 30d, 12h, 90m or 2w")
    return float(m.group(1)) * _UNIT_S[m.group(2)]


@store_app.command("info")
def store_info(store: Path = typer.Option(None, "--store", help=STORE_HELP)) -> None:
    """Runs, rooms, model versions and size of the store."""
    import datetime as dt

    from occplan.engine.config import MODEL_VERSION
    from occplan.engine.store import open_store

    with open_store(store, create=False) as st:
        info = st.info()

    def when(t: float | None) -> str:
        return dt.datetime.fromtimestamp(t).isoformat(timespec="seconds") if t else "-"

    console.print(
        f"[bold]{escape(info.path)}[/]: {info.runs} runs, {info.size_bytes / 1e6:.2f} MB, "
        f"{info.compute_seconds / 3600:.2f} CPU-hours of simulation; "
        f"oldest {when(info.oldest)}, newest {when(info.newest)}",
        highlight=False,
    )
    t = Table(title="rooms", title_justify="left")
    t.add_column("room")
    t.add_column("content hash")
    t.add_column("runs", justify="right")
    for h, name, n in info.rooms:
        t.add_row(escape(name), h[:12], str(n))
    console.print(t)
    v = Table(title="model versions", title_justify="left")
    v.add_column("version")
    v.add_column("runs", justify="right")
    for ver, n in info.model_versions:
        v.add_row(escape(ver) + (" (current)" if ver == MODEL_VERSION else " (outdated)"), str(n))
    console.print(v)


@store_app.command("export")
def store_export(
    store: Path = typer.Option(None, "--store", help=STORE_HELP),
    output: Path = typer.Option(
        None, "--output", "-o", help="CSV file (default: standard output)."
    ),
) -> None:
    """Export every run as CSV (one row per run: config and headline results)."""
    check_output_file(output, "-o")  # any name: the content is CSV whatever the suffix
    from occplan.engine.store import open_store

    with open_store(store, create=False) as st:
        if output is None:
            st.export_csv(sys.stdout)
            return
        try:
            with output.open("w", newline="") as fh:
                n = st.export_csv(fh)
        except OSError as exc:
            raise InputError(f"-o {output}: cannot write ({exc.strerror or exc})") from None
    err_console.print(f"exported {n} runs to {escape(str(output))}", highlight=False)


@store_app.command("prune")
def store_prune(
    store: Path = typer.Option(None, "--store", help=STORE_HELP),
    model_version: str = typer.Option(None, "--model-version", help="Runs of this model version."),
    outdated: bool = typer.Option(
        False, "--outdated", help="Runs of any model version but the current one."
    ),
    older_than: str = typer.Option(None, "--older-than", help="Runs older than 30d, 12h, 2w, ..."),
    room: str = typer.Option(
        None, "--room", help="Runs of this room (a room file, or a content-hash prefix)."
    ),
    dry_run: bool = typer.Option(False, "--dry-run", help="Only count what would be removed."),
) -> None:
    """Remove runs matching every given filter (at least one)."""
    from occplan.engine.config import MODEL_VERSION
    from occplan.engine.store import open_store

    if store is not None and not dry_run:  # prune writes the store
        check_store_path(store)
    if model_version is None and not outdated and older_than is None and room is None:
        raise InputError(
            "store prune: give at least one filter (--model-version, --outdated, --older-than, "
            "--room)"
        )
    room_hash = None
    if room is not None:
        if Path(room).is_file():
            from occplan.model.room import load_room

            room_hash = load_room(room).content_hash
        elif re.fullmatch(r"[0-9a-f]{4,64}", room):
            room_hash = room
        else:
            raise InputError(f"--room: {room!r} is neither a room file nor a content-hash prefix")
    with open_store(store, create=False) as st:
        n = st.prune(
            model_version=model_version,
            not_model_version=MODEL_VERSION if outdated else None,
            older_than_s=parse_duration(older_than) if older_than else None,
            room_hash=room_hash,
            dry_run=dry_run,
        )
        left = len(st)
    verb = "would remove" if dry_run else "removed"
    console.print(f"{verb} {n} runs; {left if not dry_run else left} runs in the store")
