"""Errors that reach the user as one line (no traceback) with a documented exit code."""

from __future__ import annotations


class OccplanError(Exception):
    """Base of every error the CLI reports as a single line.

    `exit_code` is the process exit status the CLI uses (2 = bad input).
    """

    exit_code: int = 2


class RoomError(OccplanError):
    """A room file (or room dict) is invalid: names the file, the field path and the reason."""

    def __init__(self, source: str, field: str, reason: str) -> None:
        self.source = source
        self.field = field
        self.reason = reason
        where = f"{source}: {field}" if field else source
        super().__init__(f"{where}: {reason}")


class InputError(OccplanError):
    """Any other bad user input (a store file, an import file, a value out of range)."""


class ParameterError(InputError):
    """A bad value of one named parameter of the Python API (`n_particles`, `prior`, `steps`...).

    The message names the parameter as the API spells it (`n_particles: must be at least 1, got
    0`); the CLI prints the same reason under the name of the option that sets it, so no
    layer below the CLI knows a flag."""

    def __init__(self, parameter: str, reason: str) -> None:
        self.parameter = parameter
        self.reason = reason
        super().__init__(f"{parameter}: {reason}")


class WorkerError(OccplanError):
    """A worker process of the local executor died (killed, out of memory, or a script without
    the `if __name__ == "__main__":` guard that multiprocessing needs). Runs that finished before
    are in the results store; the same sweep again computes the rest."""

    exit_code = 1
