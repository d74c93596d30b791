"""The run folder's rules: never overwrite silently, resume only a matching run, and check
everything before the first byte is written (docs/architecture.md, section 6)."""

from __future__ import annotations

import re
from pathlib import Path

from edem_cli.config.load import parse_toml
from edem_cli.errors import CaseError, first_line
from edem_cli.io.lock import LOCK_FILE, in_use_error
from edem_cli.io.lock import holder as lock_holder
from edem_cli.io.writers import run_files

RESUMABLE_KEYS = ("steps", "duration")
"""Keys of [time] that may change on --resume (to extend a run)."""
VIEWER_FILES = (
    "energies.png",
    "contacts.png",
    "electrostatics.png",
    "trajectory.dump",
    "trajectory_shape.h5",
    "trajectory_surface.h5",
)
"""What edem writes into a run folder for viewers besides the writers' files: the pictures
of `edem plot` (plot.py), `edem export`'s files (run_export.py) and the data of
trajectory.xdmf that the trajectory does not hold (io/xdmf.py)."""
RENDER = re.compile(r"render_\d+\.png")
"""What `edem render` writes into a run folder (render.py): render_<frame>.png."""


def written_by_edem(name: str) -> bool:
    """Whether a run folder's entry is a file edem writes there (a run's writers, the
    files for viewers, the pictures of edem render)."""
    return name in run_files() or name in VIEWER_FILES or RENDER.fullmatch(name) is not None


def _differences(old: dict, new: dict, prefix: str = "") -> list[str]:
    keys = []
    for key in sorted(set(old) | set(new)):
        path = f"{prefix}{key}"
        a, b = old.get(key), new.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            keys += _differences(a, b, path + ".")
        elif a != b:
            keys.append(path)
    return keys


def check(folder: Path, resume: bool, overwrite: bool, locked: bool = False) -> bool:
    """Refuse an existing run unless --resume or --overwrite; refuse --overwrite of a folder
    holding anything edem did not write; refuse --resume without checkpoint and trajectory.
    A folder of edem's files without a checkpoint is a start killed before its first
    checkpoint: nothing in it can be resumed, and a plain run starts it again (returns
    True then). The lock file alone does not count (io/lock.py); a folder whose lock
    another run holds is refused, unless `locked` (this run holds it)."""
    where = repr(str(folder))
    if resume and overwrite:
        raise CaseError(
            "--resume and --overwrite exclude each other: resume continues the run "
            "in the folder, overwrite discards it"
        )
    if folder.exists() and not folder.is_dir():
        raise CaseError(f"run folder {where} exists and is not a folder")
    entries = sorted(p.name for p in folder.iterdir()) if folder.is_dir() else []
    if not locked and LOCK_FILE in entries and (running := lock_holder(folder)) is not None:
        raise in_use_error(folder, running)
    entries = [name for name in entries if name != LOCK_FILE]
    ours = all(written_by_edem(name) for name in entries)
    unstarted = (
        bool(entries) and ours and "checkpoint.h5" not in entries and _at_most_one_frame(folder)
    )
    if resume:
        missing = [name for name in ("checkpoint.h5", "trajectory.h5") if name not in entries]
        if missing:
            raise CaseError(
                f"--resume: {where} has no {' or '.join(missing)} to resume from; "
                "run without --resume to start the run"
            )
    elif unstarted and not overwrite:
        return True
    elif entries and not overwrite:
        raise CaseError(
            f"run folder {where} already exists; add --resume to continue it, "
            "--overwrite to replace it, or choose another folder with --out"
        )
    elif entries and not ours:
        foreign = [name for name in entries if not written_by_edem(name)]
        if foreign:
            raise CaseError(
                f"--overwrite: {where} holds files that edem did not write "
                f"({', '.join(foreign[:5])}); refusing to delete them. Choose "
                "another folder with --out."
            )
    return False


def _at_most_one_frame(folder: Path) -> bool:
    """Whether the folder's trajectory is absent, unreadable or holds at most the step-0
    frame: what a start killed before its first checkpoint leaves (a run whose checkpoint
    was deleted has more, and is not started again over)."""
    from edem_cli.io.trajectory import open_for_reading, readable_frames

    try:
        with open_for_reading(folder / "trajectory.h5") as file:
            return readable_frames(file) <= 1
    except (OSError, KeyError, RuntimeError):
        return True


def clear(folder: Path) -> None:
    """Delete the files of an earlier run, its pictures included (only those: see check)."""
    if folder.is_dir():
        for entry in folder.iterdir():
            if written_by_edem(entry.name):
                entry.unlink(missing_ok=True)


def _resolved(case_toml: str) -> dict:
    """A stored case as this edem resolves it: keys added since it was written get their
    defaults, so that a checkpoint of an older edem compares equal to the same case today.
    A stored case that no longer validates is compared as it is."""
    from edem_cli.config.load import case_to_toml, validate_case

    data = parse_toml(case_toml, "checkpoint")
    try:
        return parse_toml(case_to_toml(validate_case(data, "checkpoint")), "checkpoint")
    except CaseError:
        return data


def resumable_checkpoint(folder: Path, case_toml: str):
    """The folder's checkpoint, if it can be read and belongs to the same case (only
    time.steps or time.duration may differ)."""
    from edem_cli.io.checkpoint import read_checkpoint

    path = folder / "checkpoint.h5"
    try:
        checkpoint = read_checkpoint(path)
    except (OSError, ValueError, KeyError, TypeError, IndexError, RuntimeError) as exc:
        # RuntimeError: HDF5's reports of damaged internal structures.
        raise CaseError(
            f"--resume: {str(path)!r} cannot be read as an edem checkpoint "
            f"({exc}); it may be damaged. Start again with --overwrite."
        ) from None
    stored, new = _resolved(checkpoint.case_toml), parse_toml(case_toml, "case")
    for data in (stored, new):
        for key in RESUMABLE_KEYS:
            data.get("time", {}).pop(key, None)
    changed = _differences(stored, new)
    if changed:
        raise CaseError(
            f"--resume: the case differs from the checkpointed run in "
            f"{', '.join(changed)}; only time.steps or time.duration may change. "
            "Start a new run (another --out, or --overwrite) for a changed case, or "
            f"continue the run as it was from the folder's own case file: edem run "
            f"{folder / 'case.toml'} --out {folder} --resume."
        )
    trajectory = folder / "trajectory.h5"
    try:
        every = int(parse_toml(case_toml, "case")["time"]["output_every"])
        check_trajectory(trajectory, checkpoint.state.step, every)
    except (OSError, KeyError, ValueError, RuntimeError) as exc:
        reason = first_line(exc)
        raise CaseError(
            f"--resume: {str(trajectory)!r} does not fit the checkpoint at step "
            f"{checkpoint.state.step} ({reason}); start again with --overwrite."
        ) from None
    return checkpoint


def check_trajectory(path: Path, step: int, every: int) -> None:
    """ValueError (or OSError) unless the trajectory holds, readably, exactly the frames a
    run checkpointed at `step` has written: steps 0, every, 2 every, ... up to `step`, in
    that order, every per-frame dataset that long (frames after them are dropped on resume,
    io/writers.kept_on_resume)."""
    import numpy as np

    from edem_cli.io.trajectory import (
        CONTACT_FIELDS,
        open_for_reading,
        per_frame_datasets,
        readable_frames,
    )

    with open_for_reading(path) as file:
        steps = file["frames/step"][: readable_frames(file)]
        expected = np.arange(0, step + 1, every)
        have = steps[: len(expected)]
        if len(have) < len(expected) or not np.array_equal(have, expected):
            shown = ", ".join(str(s) for s in have[:8]) + (" ..." if len(have) > 8 else "")
            raise ValueError(
                f"its frames are at steps [{shown}], not every {every} steps from 0 to "
                f"{expected[-1]}"
            )
        for dataset in per_frame_datasets(file):
            if dataset.shape[0] < len(expected):
                raise ValueError(
                    f"{dataset.name} has {dataset.shape[0]} frames, not {len(expected)}"
                )
            dataset[len(expected) - 1]  # the last kept frame reads back
        if "contacts" in file["frames"]:
            group = file["frames/contacts"]
            rows = int(group["start"][len(expected) - 1] + group["count"][len(expected) - 1])
            if any(group[name].shape[0] < rows for name in CONTACT_FIELDS):
                raise ValueError(
                    f"frames/contacts holds fewer than the {rows} records of its frames"
                )


def frame_count(folder: Path) -> int:
    """Complete frames in the folder's trajectory."""
    from edem_cli.io.trajectory import open_for_reading, readable_frames

    with open_for_reading(folder / "trajectory.h5") as file:
        return readable_frames(file)
