"""The console entry point (`edem`, `python -m edem_cli`): Ctrl-C and SIGTERM are turned into
one line and exit code 130 before anything else is imported, so that a signal during
start-up (imports take a second or more) ends as cleanly as one during a command. Only the
interpreter's own start, before this module runs, keeps the default actions."""

import signal
import sys


def interrupt(signum, frame) -> None:
    """Until the run's loop takes the signals over (runner.py, which checkpoints first): one
    line, then KeyboardInterrupt, which ends the command with exit code 130."""
    sys.stderr.write("error: interrupted\n")
    raise KeyboardInterrupt


def main() -> None:
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, interrupt)
    try:
        from edem_cli.cli import main as command_line

        command_line()
    except KeyboardInterrupt:
        sys.exit(130)
