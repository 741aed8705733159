"""Progress bars (rich) for the engine's progress hooks: a sweep's runs, the runs of `track`.

In the output layer (not cli/) so that drivers of the output layer (the paper's figures) and the
commands share them; the engine only knows the small protocols they implement.
"""

from __future__ import annotations

from typing import Any

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

__all__ = ["RichProgress", "TrackBars"]


class RichProgress:
    """A sweep's runs as a rich progress bar with elapsed time and ETA (an
    `occplan.engine.sweep.Progress`)."""

    def __init__(self, description: str = "runs", console: Console | None = None) -> None:
        self.description = description
        self.console = console
        self._bar: Progress | None = None
        self._task: TaskID | None = None

    def start(self, total: int, cached: int) -> None:
        desc = self.description + (f" ({cached} from store)" if cached else "")
        self._bar = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            console=self.console,
            transient=False,
        )
        self._bar.start()
        self._task = self._bar.add_task(desc, total=total)

    def advance(self) -> None:
        if self._bar is not None and self._task is not None:
            self._bar.advance(self._task)

    def stop(self) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None


class TrackBars:
    """The runs of `track` and the steps of the current run, as two transient rich bars (an
    `occplan.engine.track.TrackProgress`). Use as a context manager."""

    def __init__(self, runs: int, console: Console | None = None, disable: bool = False) -> None:
        self.runs = runs
        self._bar = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeRemainingColumn(),
            console=console,
            transient=True,
            disable=disable,
        )
        self._all: TaskID | None = None
        self._run: TaskID | None = None

    def __enter__(self) -> TrackBars:
        self._bar.start()
        self._all = self._bar.add_task("runs", total=self.runs)
        return self

    def __exit__(self, *_: Any) -> None:
        self._bar.stop()

    def run_started(self, run: int, steps: int) -> None:
        self._run = self._bar.add_task(f"run {run + 1}/{self.runs} steps", total=steps)

    def advanced(self, steps: int) -> None:
        if self._run is not None:
            self._bar.update(self._run, advance=steps)

    def run_finished(self, run: int) -> None:
        if self._run is not None:
            self._bar.remove_task(self._run)
            self._run = None
        if self._all is not None:
            self._bar.update(self._all, advance=1)
