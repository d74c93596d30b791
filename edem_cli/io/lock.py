"""One writer per run folder: an exclusive lock on `<folder>/edem.lock`, held while a run
writes the folder.

The lock is fcntl's flock on the open file, so the kernel releases it when the process
ends, however it ends (a kill -9 included): a stale lock file is never a problem, and the
file stays in the folder (removing it would let two runs lock two different files). While
held, the file names the process that holds it (pid, host, start time), which a second run
that finds the folder locked prints.
"""

from __future__ import annotations

import fcntl
import os
import socket
import time
from pathlib import Path

from edem_cli.errors import CaseError

LOCK_FILE = "edem.lock"


def in_use_error(folder: Path, holder: str) -> CaseError:
    return CaseError(
        f"run folder {str(folder)!r} is in use by another edem run ({holder}); wait for it "
        "to end, or choose another folder with --out"
    )


def holder(folder: Path) -> str | None:
    """Who holds the folder's lock (the lock file's text), or None when nobody does."""
    try:
        handle = open(folder / LOCK_FILE, encoding="utf-8")  # noqa: SIM115
    except OSError:
        return None
    with handle:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return handle.read().strip() or "an unknown process"
        fcntl.flock(handle.fileno(), fcntl.LOCK_UN)
        return None


def _lock_soon(handle, tries: int = 5) -> None:
    """The exclusive lock, tried a few times over a few tens of ms: holder()'s brief shared
    probe of another starting run must not be taken for a running one."""
    for attempt in range(tries):
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            return
        except BlockingIOError:
            if attempt == tries - 1:
                raise
            time.sleep(0.01 * (attempt + 1))


class RunLock:
    """The held lock of one run folder; release() (or process exit) frees it."""

    def __init__(self, handle):
        self.handle = handle

    @classmethod
    def take(cls, folder: Path) -> RunLock:
        """Create `folder` if needed and lock it; CaseError (exit 2: a bad output location,
        nothing written) if another process holds it or it cannot be created or written."""
        where = repr(str(folder))
        try:
            folder.mkdir(parents=True, exist_ok=True)
            handle = open(folder / LOCK_FILE, "a+", encoding="utf-8")  # noqa: SIM115
        except OSError as exc:
            raise CaseError(
                f"cannot create or write the run folder {where} ({exc.strerror}); choose "
                "another folder with --out"
            ) from None
        try:
            _lock_soon(handle)
        except BlockingIOError:
            handle.seek(0)
            text = handle.read().strip() or "an unknown process"
            handle.close()
            raise in_use_error(folder, text) from None
        try:
            handle.seek(0)
            handle.truncate()
            handle.write(
                f"pid {os.getpid()} on {socket.gethostname()}, since "
                f"{time.strftime('%Y-%m-%d %H:%M:%S')}\n"
            )
            handle.flush()
        except OSError as exc:
            handle.close()
            raise CaseError(
                f"cannot write the run folder {where} ({exc.strerror}); choose another "
                "folder with --out"
            ) from None
        return cls(handle)

    def release(self) -> None:
        """Free the lock (closing the file releases it)."""
        self.handle.close()

    def __enter__(self) -> RunLock:
        return self

    def __exit__(self, *exc) -> None:
        self.release()
