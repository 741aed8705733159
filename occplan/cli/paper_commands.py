"""CLI command `reproduce`: the paper's figures 9-13 and 15 (CSV, PNG, Markdown each)."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape

from occplan.cli.app import app, console, err_console
from occplan.cli.options import STORE_HELP, check_output_dir, check_store_path, cli_executor
from occplan.errors import InputError

# ---------------------------------------------------------------------------------------------
# occplan reproduce
# ---------------------------------------------------------------------------------------------


@app.command("reproduce")
def reproduce(
    figures: list[str] = typer.Argument(
        ...,
        metavar="FIG",
        help="fig9 fig10 fig11 fig12 fig13 fig15, or all.",
        show_default=False,
    ),
    quick: bool = typer.Option(
        False, "--quick", help="Few short runs (all six figures in under a minute on 2 idle cores)."
    ),
    fidelity: str = typer.Option(
        None,
        "--fidelity",
        help="quick, standard (3 runs x 1000 steps, L = 1000) or paper (the default: 5 x 4000).",
    ),
    out: Path = typer.Option(Path("reproduction"), "--out", "-o", help="Output folder."),
    executor: str = typer.Option("local", "--executor", help="local or dask."),
    workers: int = typer.Option(
        None, "--workers", "-w", help="Worker processes (default: all cores)."
    ),
    scheduler: str = typer.Option(None, "--scheduler", help="Dask scheduler address."),
    store: Path = typer.Option(None, "--store", help=STORE_HELP),
) -> None:
    """Reproduce the paper's figures 9-13 and 15: a CSV, a PNG and a Markdown section each."""
    check_output_dir(out, "--out")  # every output path before any work
    check_store_path(store)
    from occplan.engine.fidelity import fidelity_of
    from occplan.engine.paper import FIGURES
    from occplan.engine.store import open_store
    from occplan.engine.sweep import SweepInterrupted
    from occplan.output.paper_figures import reproduce_figures

    names: list[str] = []
    for f in figures:
        for part in f.split(","):
            p = part.strip().lower()
            if not p:
                continue
            if p == "all":
                names.extend(FIGURES)
            elif p in FIGURES:
                names.append(p)
            else:
                raise InputError(
                    f"reproduce: unknown figure {part!r}; use {', '.join(FIGURES)} or all"
                )
    names = list(dict.fromkeys(names))
    level = fidelity_of(fidelity if fidelity is not None else ("quick" if quick else "paper"))
    rerun = {"quick": " --quick", "paper": ""}.get(level.name, f" --fidelity {level.name}")
    ex = cli_executor(executor, workers, scheduler, (None, None, None))
    with open_store(store) as st:
        try:
            with ex:
                done = reproduce_figures(
                    names,
                    out,
                    fidelity=level,
                    store=st,
                    executor=ex,
                    progress=True,
                    console=console,
                    command="occplan reproduce {fig}" + rerun,
                )
        except SweepInterrupted as exc:
            err_console.print(f"[yellow]{escape(str(exc))}[/]", highlight=False, soft_wrap=True)
            raise typer.Exit(130) from None
    for fig in done:
        console.print(
            f"[green]{fig.name}[/]: {escape(str(fig.csv))}, {escape(fig.png.name)}, "
            f"{escape(fig.markdown.name)}  [dim]{escape(fig.headline)}[/]",
            highlight=False,
        )
