"""The stop request: how Ctrl-C and SIGTERM reach a long computation.

The runner's signal handler raises the flag; the run loop looks at it between slices of
steps, and the induced-charge solve looks at it between pieces of its work (GMRES
iterations, chunks of targets of every large sum, batches of near integrals), so that a
solve of any size stops within a fraction of a second. A computation that sees the flag
raises StopRequested; the runner then rewinds to the start of the slice of steps (a
completed step; the steps done in the slice are done again on resume), writes the checkpoint
and ends with Interrupted (errors.py).
"""

from __future__ import annotations


class StopRequested(Exception):
    """A computation saw the stop request and gave up; its partial results are void."""


class StopRequest:
    def __init__(self):
        self.raised = False

    def check(self) -> None:
        """Raise StopRequested if the flag is up."""
        if self.raised:
            raise StopRequested


def never() -> None:
    """The check of a computation that nothing can stop."""
