"""The console entry point (`edem`, `python -m edem_cli`): Ctrl-C and SIGTERM are turned into
one line and exit code 130 before anything else is imported, so that a signal during
start-up (imports take a second or more) ends as cleanly as one during a command. Only the
interpreter's own start, before this module runs, keeps the default actions."""

import contextlib
import os
import signal
import sys


def _flush() -> None:
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # a closed pipe: nothing to say
            stream.flush()


def interrupt(signum, frame) -> None:
    """Outside the run's loop (which takes the signals over, runner.py, and ends at a
    checkpoint) nothing is being written: leave at once with one line. An exception raised
    here instead would surface wherever the interpreter happens to be, inside a library that
    may catch it and print a traceback."""
    sys.stderr.write("error: interrupted\n")
    _flush()
    os._exit(130)


def _exit_code(code) -> int:
    """SystemExit's code as the shell sees it: None is 0, a message is printed and is 1."""
    if code is None:
        return 0
    if isinstance(code, int):
        return code
    sys.stderr.write(f"{code}\n")
    return 1


def main() -> None:
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, interrupt)
    try:
        from edem_cli.cli import main as command_line

        command_line()
        code = 0
    except SystemExit as exc:
        code = _exit_code(exc.code)
    # The command's files are closed. Leave without the interpreter's shutdown, during which
    # the default signal actions are back (a SIGTERM there would kill the process).
    _flush()
    os._exit(code)
