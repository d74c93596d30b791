"""Exceptions that map to the command line's exit codes (DESIGN.md, "Command line")."""


class CaseError(Exception):
    """Bad input: an invalid case file, override or run folder. Exit code 2."""

    exit_code = 2


class SimulationDiverged(Exception):
    """The state became non-finite or unphysical. Exit code 3 (last checkpoint kept)."""

    exit_code = 3
