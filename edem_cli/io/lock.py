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


def in_use_error(folder: Path, holder: str, what: str = "run") -> CaseError:
    return CaseError(
        f"{what} folder {str(folder)!r} is in use by another edem {what} ({holder}); wait "
        "for it to end, or choose another folder with --out"
    )


def holder(folder: Path, name: str = LOCK_FILE) -> str | None:
    """Who holds the folder's lock (the lock file's text), or None when nobody does."""
    try:
        handle = open(folder / name, encoding="utf-8")  # noqa: SIM115
    except OSError:
        return None
    with handle:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return handle.read().strip() or "an unknown process"
        fcntl.flock(handle.fileno(), fcntl.LOCK_UN)
        return None


def _lock_soon(handle, shared: bool = False, tries: int = 5) -> None:
    """The lock, tried a few times over a few tens of ms: holder()'s brief shared probe of
    another starting run must not be taken for a running one."""
    kind = fcntl.LOCK_SH if shared else fcntl.LOCK_EX
    for attempt in range(tries):
        try:
            fcntl.flock(handle.fileno(), kind | fcntl.LOCK_NB)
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
    def take(
        cls, folder: Path, name: str = LOCK_FILE, what: str = "run", shared: bool = False
    ) -> RunLock:
        """Create `folder` if needed and lock it (through its file `name`); CaseError (exit
        2: a bad output location, nothing written) if another process holds it or it cannot
        be created or written. A `shared` lock admits other shared holders (the array tasks
        of one batch sweep) and refuses an exclusive one; the file names its latest holder."""
        where = repr(str(folder))
        try:
            folder.mkdir(parents=True, exist_ok=True)
            handle = open(folder / name, "a+", encoding="utf-8")  # noqa: SIM115
        except OSError as exc:
            raise CaseError(
                f"cannot create or write the {what} folder {where} ({exc.strerror}); choose "
                "another folder with --out"
            ) from None
        try:
            _lock_soon(handle, shared)
        except BlockingIOError:
            handle.seek(0)
            text = handle.read().strip() or "an unknown process"
            handle.close()
            raise in_use_error(folder, text, what) from None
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
                f"cannot write the {what} folder {where} ({exc.strerror}); choose another "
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
