"""Room for the next writes of a run: a run stops cleanly (exit 4, OutputError) before a
write that the disk or the file-size limit (`ulimit -f`) cannot take. An HDF5 file whose
write failed cannot be closed or repaired, so a full disk must be seen coming, not met: the
trajectory then stays as its last flushed frame left it and the last checkpoint stays too,
and `--resume` continues once there is room.
"""

from __future__ import annotations

import resource
import shutil
from pathlib import Path

from edem_cli.errors import OutputError

MARGIN = 1 << 20
"""Bytes kept free beyond the estimate (HDF5's chunk index and metadata growth)."""
FRAME_FACTOR = 4
"""The estimated bytes of a frame, times this: a frame's chunks carry HDF5 overhead."""


def _size(count: float) -> str:
    return f"{count / 1e6:.3g} MB"


def check_room(folder: Path, frame_bytes: int, checkpoint_bytes: int) -> None:
    """OutputError unless the folder's disk and the file-size limit leave room for one more
    frame (frame_bytes, estimated) and one more checkpoint, written beside the one it
    replaces (checkpoint_bytes)."""
    frame = FRAME_FACTOR * frame_bytes + MARGIN
    checkpoint = 2 * checkpoint_bytes + MARGIN
    free = shutil.disk_usage(folder).free
    if free < frame + checkpoint:
        raise OutputError(
            f"the disk of {str(folder)!r} is nearly full ({_size(free)} free; the next frame "
            f"and checkpoint need about {_size(frame + checkpoint)}): the run stopped before "
            "writing them, with its trajectory and last checkpoint intact. Free space, then "
            "continue with --resume (or run it again if it had no checkpoint yet)"
        )
    limit = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    if limit == resource.RLIM_INFINITY:
        return
    trajectory = folder / "trajectory.h5"
    written = trajectory.stat().st_size if trajectory.exists() else 0
    if written + frame > limit or checkpoint_bytes + MARGIN > limit:
        raise OutputError(
            f"the file-size limit ({_size(limit)}, ulimit -f) is nearly reached "
            f"(trajectory.h5 is {_size(written)}): the run stopped before writing the next "
            "frame and checkpoint, with its trajectory and last checkpoint intact. Raise the "
            "limit, then continue with --resume (or run it again if it had no checkpoint yet)"
        )
