"""The run folder's rules: never overwrite silently, resume only a matching run, and check
everything before the first byte is written (docs/architecture.md, section 6)."""

from __future__ import annotations

from pathlib import Path

from edem_cli.config.load import parse_toml
from edem_cli.errors import CaseError
from edem_cli.io.writers import run_files

RESUMABLE_KEYS = ("steps", "duration")
"""Keys of [time] that may change on --resume (to extend a run)."""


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


def check(folder: Path, resume: bool, overwrite: bool) -> None:
    """Refuse an existing run unless --resume or --overwrite; refuse --overwrite of a folder
    holding anything edem did not write; refuse --resume without checkpoint and trajectory."""
    where = repr(str(folder))
    if resume and overwrite:
        raise CaseError(
            "--resume and --overwrite exclude each other: resume continues the run "
            "in the folder, overwrite discards it"
        )
    if folder.exists() and not folder.is_dir():
        raise CaseError(f"run folder {where} exists and is not a folder")
    entries = sorted(p.name for p in folder.iterdir()) if folder.is_dir() else []
    if resume:
        missing = [name for name in ("checkpoint.h5", "trajectory.h5") if name not in entries]
        if missing:
            raise CaseError(
                f"--resume: {where} has no {' or '.join(missing)} to resume from; "
                "run without --resume to start the run"
            )
    elif entries and not overwrite:
        raise CaseError(
            f"run folder {where} already exists; add --resume to continue it, "
            "--overwrite to replace it, or choose another folder with --out"
        )
    elif entries:
        foreign = [name for name in entries if name not in run_files()]
        if foreign:
            raise CaseError(
                f"--overwrite: {where} holds files that edem did not write "
                f"({', '.join(foreign[:5])}); refusing to delete them. Choose "
                "another folder with --out."
            )


def clear(folder: Path) -> None:
    """Delete the files of an earlier run (only those: see check)."""
    for name in run_files():
        (folder / name).unlink(missing_ok=True)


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
    except (OSError, ValueError, KeyError) as exc:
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
            "Start a new run (another --out, or --overwrite) for a changed case."
        )
    try:
        frame_count(folder)
    except (OSError, KeyError) as exc:
        raise CaseError(
            f"--resume: {str(folder / 'trajectory.h5')!r} cannot be read as an edem "
            f"trajectory ({exc}); start again with --overwrite."
        ) from None
    return checkpoint


def frame_count(folder: Path) -> int:
    """Frames in the folder's trajectory."""
    import h5py

    with h5py.File(folder / "trajectory.h5", "r") as file:
        return int(file["frames/step"].shape[0])
