"""Exceptions that map to the command line's exit codes (DESIGN.md, "Command line")."""


class CaseError(Exception):
    """Bad input: an invalid case file, override or run folder. Exit code 2."""

    exit_code = 2


class SimulationDiverged(Exception):
    """The state became non-finite or unphysical. Exit code 3 (last checkpoint kept).
    `detail` says what was found, without the advice."""

    exit_code = 3

    def __init__(self, message: str, detail: str = ""):
        super().__init__(message)
        self.detail = detail or message
