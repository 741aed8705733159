"""Where a configuration stands in the race (docs/planner.md, steps 3-4): one enum and, in one
table, every move the planner may make between its states.

    pending -> screened | not screened
    screened -> infeasible | dominated | finalist          (dropped at screening, or raced)
    finalist -> refined | not refined                      (refined, or a cheaper one won)
    refined -> dominated | meets target | misses target
    meets target -> recommended
    misses target -> best achievable
    infeasible | dominated | not refined | not screened -> meets/misses target (refined later as a
        neighbour of the recommendation, or among the best achievable)
    dominated -> screened | refined                        (reopened: its dominator failed,
        `planning.reopen`; back to the state it had)

`sensitivity` marks the copies simulated across crowd sizes; it has no moves.
"""

from __future__ import annotations

from enum import StrEnum

__all__ = ["IllegalTransition", "Status", "TRANSITIONS"]


class Status(StrEnum):
    """A configuration's state; the value is how the report and the JSON spell it."""

    PENDING = "pending"
    SCREENED = "screened"
    NOT_SCREENED = "not screened"
    INFEASIBLE = "infeasible"
    DOMINATED = "dominated"
    FINALIST = "finalist"
    REFINED = "refined"
    NOT_REFINED = "not refined"
    MEETS_TARGET = "meets target"
    MISSES_TARGET = "misses target"
    RECOMMENDED = "recommended"
    BEST_ACHIEVABLE = "best achievable"
    SENSITIVITY = "sensitivity"

    @property
    def dropped(self) -> bool:
        """Dropped at screening by a confidence interval (clearly infeasible or dominated)."""
        return self in (Status.INFEASIBLE, Status.DOMINATED)


_JUDGED = frozenset({Status.MEETS_TARGET, Status.MISSES_TARGET})

#: Every legal move: state -> the states it may go to.
TRANSITIONS: dict[Status, frozenset[Status]] = {
    Status.PENDING: frozenset({Status.SCREENED, Status.NOT_SCREENED}),
    Status.SCREENED: frozenset({Status.INFEASIBLE, Status.DOMINATED, Status.FINALIST}),
    Status.FINALIST: frozenset({Status.REFINED, Status.NOT_REFINED}),
    Status.REFINED: frozenset({Status.DOMINATED}) | _JUDGED,
    Status.INFEASIBLE: _JUDGED,
    Status.DOMINATED: _JUDGED | {Status.SCREENED, Status.REFINED},
    Status.NOT_REFINED: _JUDGED,
    Status.NOT_SCREENED: _JUDGED,
    Status.MEETS_TARGET: frozenset({Status.RECOMMENDED}),
    Status.MISSES_TARGET: frozenset({Status.BEST_ACHIEVABLE}),
    Status.RECOMMENDED: frozenset(),
    Status.BEST_ACHIEVABLE: frozenset(),
    Status.SENSITIVITY: frozenset(),
}


class IllegalTransition(RuntimeError):
    """The planner tried a move `TRANSITIONS` does not list (a bug in the planner, not bad input)."""

    def __init__(self, old: Status, new: Status) -> None:
        super().__init__(f"configuration status: no move from {old.value!r} to {new.value!r}")
        self.old, self.new = old, new


def check_transition(old: Status, new: Status) -> Status:
    """`new` when the move old -> new is legal; IllegalTransition otherwise."""
    if new not in TRANSITIONS[old]:
        raise IllegalTransition(old, new)
    return new
