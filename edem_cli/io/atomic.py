"""Files replaced whole: a reader sees the old file or the new one, never a part."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path


def write_atomically(path: Path, write: Callable[[Path], None], durable: bool = False) -> None:
    """Call write(temporary) on `path` + ".tmp" beside it, then move that over `path`
    (os.replace, atomic within a file system); `durable` syncs it to the disk first. On any
    failure, an interrupt included, the temporary file is removed and `path` is unchanged."""
    temporary = path.with_name(path.name + ".tmp")
    try:
        write(temporary)
        if durable:
            with open(temporary, "rb+") as handle:
                os.fsync(handle.fileno())
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
