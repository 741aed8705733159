"""A configuration: a camera set with a way of obtaining occluder priors, its cost (docs/planner.md,
step 2) and its simulation results by stage (screening, refining) and crowd size."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from occplan.planning.candidates import CameraCandidate, PriorOption
from occplan.planning.evaluate import Samples
from occplan.planning.status import Status, check_transition
from occplan.prior_spec import PriorMode, PriorSpec

__all__ = ["Configuration"]


@dataclass(eq=False)
class Configuration:
    """A camera set with a prior mode, its cost and its simulation results by stage and crowd size.

    `status` moves only through `advance` (the legal moves are `planning.status.TRANSITIONS`).
    `dominated_by` is the configuration that dominated this one (None unless dominated);
    `reopened_for` the dominators it was reopened for (`planning.reopen`), which never dominate
    it again."""

    cameras: CameraCandidate
    prior: PriorOption
    screen: dict[int, Samples] = field(default_factory=dict)
    refined: dict[int, Samples] = field(default_factory=dict)
    status: Status = Status.PENDING
    note: str = ""
    dominated_by: Configuration | None = field(default=None, repr=False)
    reopened_for: list[Configuration] = field(default_factory=list, repr=False)
    _before_dominated: Status | None = field(default=None, repr=False)

    def advance(self, status: Status, note: str | None = None) -> None:
        """Move to `status` (IllegalTransition if the move is not listed); `note` says why."""
        self.status = check_transition(self.status, status)
        if note is not None:
            self.note = note

    def dominate(self, by: Configuration, note: str) -> None:
        """Dropped as dominated by `by` (`planning.pruning`), remembering the state it had."""
        before = self.status
        self.advance(Status.DOMINATED, note)
        self.dominated_by, self._before_dominated = by, before

    def may_be_dominated_by(self, other: Configuration) -> bool:
        """False for a dominator this configuration was reopened for (once per dominator)."""
        return all(other is not d for d in self.reopened_for)

    def reopen(self, note: str) -> None:
        """Back to the state it had before it was dominated, its runs kept; `note` says why."""
        if self.dominated_by is None or self._before_dominated is None:
            raise RuntimeError(f"{self.label} was not dominated by a configuration")
        self.advance(self._before_dominated)
        self.add_note(note)
        self.reopened_for.append(self.dominated_by)
        self.dominated_by = self._before_dominated = None

    def add_note(self, text: str) -> None:
        self.note = f"{self.note}; {text}" if self.note else text

    def sensitivity_copy(self) -> Configuration:
        """A copy for the crowd-sensitivity runs, with this one's refined runs."""
        return Configuration(
            self.cameras, self.prior, refined=dict(self.refined), status=Status.SENSITIVITY
        )

    @property
    def n_cameras(self) -> int:
        return self.cameras.n_cameras

    @property
    def mounts(self) -> tuple[str, ...]:
        return self.cameras.mounts

    @property
    def mode(self) -> PriorMode:
        return self.prior.spec.mode

    @property
    def cost(self) -> float:
        return self.cameras.camera_cost + self.prior.cost(self.n_cameras)

    @property
    def key(self) -> tuple[tuple[str, ...], PriorSpec]:
        return (self.mounts, self.prior.spec)

    @property
    def label(self) -> str:
        return f"{self.n_cameras} cameras {','.join(self.mounts)} + {self.prior.spec}"

    @property
    def stage(self) -> str:
        return "refined" if self.refined else "screened" if self.screen else "not screened"

    def results(self) -> dict[int, Samples]:
        """The best-fidelity results: refined when there are any, else the screening runs."""
        return self.refined or self.screen

    def worst(self, confidence: float) -> tuple[int, Samples, float]:
        """(crowd size, samples, upper bound) at the crowd size with the highest upper bound."""
        items = [(m, s, s.bounds(confidence)[1]) for m, s in self.results().items()]
        if not items:
            return -1, Samples(()), math.inf
        return max(items, key=lambda t: (t[2], t[1].mean, t[0]))

    def worst_mean(self) -> float:
        res = self.results()
        return max((s.mean for s in res.values()), default=math.nan)

    def upper(self, confidence: float) -> float:
        return self.worst(confidence)[2]

    def meets(self, target: float, confidence: float) -> bool:
        return bool(self.refined) and self.upper(confidence) <= target
