"""The exceptions that end a command, and the exit code of each: the one place that fixes the
command line's exit codes (README, "Exit codes").

    0    done
    1    a validation benchmark failed          ValidationFailed
    2    bad input (case, override, folder)     CaseError
    3    the simulation diverged                SimulationDiverged
    4    the run folder could not be written    OutputError
    5    a sweep ended with failed runs         SweepIncomplete
    130  interrupted (Ctrl-C, SIGTERM)          Interrupted
"""

EXIT_DONE = 0


def first_line(exc: BaseException, limit: int = 300) -> str:
    """An exception in one line for a message: its first line (HDF5 appends its error
    stack below), cut to `limit` characters, or its type's name when it has no text."""
    text = str(exc)
    return text.splitlines()[0][:limit] if text.strip() else type(exc).__name__


class EdemError(Exception):
    """An error that ends a command with `exit_code` and a one-paragraph message."""

    exit_code = 1


class ValidationFailed(EdemError):
    """A validation benchmark missed its bound. Exit code 1."""

    exit_code = 1


class CaseError(EdemError):
    """Bad input: an invalid case file, override or run folder. Exit code 2."""

    exit_code = 2


class SimulationDiverged(EdemError):
    """The state became non-finite or unphysical. Exit code 3 (last checkpoint kept).
    `detail` says what was found, without the advice."""

    exit_code = 3

    def __init__(self, message: str, detail: str = ""):
        super().__init__(message)
        self.detail = detail or message


class OutputError(EdemError):
    """Writing the run folder failed (disk full, file too large, read-only, no permission).
    Exit code 4; the last complete checkpoint is kept."""

    exit_code = 4


class Interrupted(EdemError):
    """Ctrl-C (or SIGTERM) stopped the run after a checkpoint. Exit code 130."""

    exit_code = 130


class SweepIncomplete(EdemError):
    """A sweep ended with runs that failed (each recorded in sweep.csv). Exit code 5."""

    exit_code = 5
