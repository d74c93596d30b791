"""`edem info`: what a run folder, trajectory or checkpoint holds, and how far the run is.

A run is "running" while a process holds its folder's lock (io/lock.py), and then its progress
is the step of the last complete frame (the trajectory is read in SWMR mode, io/trajectory.py);
otherwise it is "finished" when its checkpoint is at the case's last step, "stopped" (a run
that `--resume` continues) when it is below, and "not started" without a checkpoint.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import h5py

from edem_cli.derived import step_count
from edem_cli.errors import CaseError
from edem_cli.io import checkpoint as checkpoint_file
from edem_cli.io import trajectory as trajectory_file
from edem_cli.io.lock import holder


@dataclass
class RunStatus:
    """One run as `edem info` sees it (None: not known from the files given)."""

    path: Path
    particles: int
    dt: float
    total_steps: int | None
    frames: int | None
    last_frame_step: int | None
    checkpoint_step: int | None
    running: str | None
    """The lock holder's description while a process runs it."""

    @property
    def state(self) -> str:
        if self.running is not None:
            return "running"
        if self.checkpoint_step is None:
            return "not started"
        if self.total_steps is not None and self.checkpoint_step >= self.total_steps:
            return "finished"
        return "stopped"

    @property
    def step(self) -> int | None:
        """How far the run is: its last frame while it runs, else its checkpoint."""
        if self.running is None and self.checkpoint_step is not None:
            return self.checkpoint_step
        return self.last_frame_step

    def progress(self) -> str:
        if self.step is None:
            return "-"
        if not self.total_steps:
            return f"step {self.step}"
        return f"step {self.step} of {self.total_steps} ({100 * self.step / self.total_steps:.0f}%)"


def _total_steps(case_toml: str, dt: float) -> int | None:
    """The resolved case's step count (time.steps, or from time.duration)."""
    try:
        time = tomllib.loads(case_toml).get("time", {})
        return step_count(time.get("steps"), time.get("duration"), dt)
    except (tomllib.TOMLDecodeError, TypeError, ZeroDivisionError):
        return None


def _not_readable(path: Path, exc: Exception) -> CaseError:
    return CaseError(f"{str(path)!r} cannot be read as an edem file: {exc}")


def _kind(path: Path) -> str:
    """'folder', 'trajectory' or 'checkpoint' (by the file's format attribute)."""
    if path.is_dir():
        return "folder"
    if not path.is_file():
        raise CaseError(
            f"{str(path)!r} is neither a run folder nor a trajectory.h5 or checkpoint.h5 file"
        )
    try:
        with trajectory_file.open_for_reading(path) as file:
            form = file.attrs.get("format")
    except OSError as exc:
        raise _not_readable(path, exc) from None
    if form == trajectory_file.FORMAT:
        return "trajectory"
    if form == checkpoint_file.FORMAT:
        return "checkpoint"
    raise CaseError(f"{str(path)!r} is not an edem trajectory or checkpoint")


def _checkpoint_step(path: Path) -> int | None:
    if not path.is_file():
        return None
    try:
        with h5py.File(path, "r") as file:
            return int(file.attrs["step"])
    except (OSError, KeyError) as exc:
        raise _not_readable(path, exc) from None


def run_status(path: Path) -> RunStatus:
    """The status of a run folder, trajectory or checkpoint (CaseError if unreadable)."""
    kind = _kind(path)
    folder = path if kind == "folder" else path.parent
    if kind == "checkpoint":
        try:
            with h5py.File(path, "r") as file:
                dt = float(file.attrs["dt"])
                return RunStatus(
                    path=path,
                    particles=int(file["state/mass"].shape[0]),
                    dt=dt,
                    total_steps=_total_steps(str(file.attrs["case_toml"]), dt),
                    frames=None,
                    last_frame_step=None,
                    checkpoint_step=int(file.attrs["step"]),
                    running=holder(folder),
                )
        except (OSError, KeyError) as exc:
            raise _not_readable(path, exc) from None
    trajectory = folder / "trajectory.h5" if kind == "folder" else path
    if not trajectory.is_file():
        raise CaseError(f"{str(path)!r} is a folder without a trajectory.h5: not an edem run")
    try:
        with trajectory_file.open_for_reading(trajectory) as file:
            if file.attrs.get("format") != trajectory_file.FORMAT:
                raise CaseError(f"{str(trajectory)!r} is not an edem trajectory")
            frames = trajectory_file.readable_frames(file)
            dt = float(file.attrs["dt"])
            status = RunStatus(
                path=path,
                particles=int(file["particles/mass"].shape[0]),
                dt=dt,
                total_steps=_total_steps(str(file.attrs["case_toml"]), dt),
                frames=frames,
                last_frame_step=int(file["frames/step"][frames - 1]) if frames else None,
                checkpoint_step=_checkpoint_step(folder / "checkpoint.h5"),
                running=holder(folder),
            )
    except (OSError, KeyError) as exc:
        raise _not_readable(trajectory, exc) from None
    return status


def _energy_lines(trajectory: Path, frames: int) -> list[str]:
    lines = []
    with trajectory_file.open_for_reading(trajectory) as file:
        steps, times = file["frames/step"], file["frames/time"]
        lines.append(
            f"steps                {steps[0]} .. {steps[frames - 1]} "
            f"(t = {times[0]:.4g} .. {times[frames - 1]:.4g} s)"
        )
        for name in trajectory_file.ENERGY_NAMES:
            values = file[f"frames/energy/{name}"]
            lines.append(f"energy {name:<21} {values[0]:.6g} -> {values[frames - 1]:.6g} J")
        version = f"v{file.attrs['format_version']}, written by edem {file.attrs['edem_version']}"
    return [f"format               {trajectory_file.FORMAT} {version}", *lines]


def info_report(path: Path) -> str:
    """The summary of one run folder, trajectory or checkpoint."""
    status = run_status(path)
    state = status.state + (f" ({status.running})" if status.running else "")
    lines = [
        f"run                  {path}",
        f"state                {state}, {status.progress()}",
        f"particles            {status.particles}",
        f"time step            {status.dt:.4g} s",
    ]
    folder = path if path.is_dir() else path.parent
    if status.frames is not None:
        lines.append(f"frames               {status.frames}")
        if status.frames:
            trajectory = folder / "trajectory.h5" if path.is_dir() else path
            lines += _energy_lines(trajectory, status.frames)
    if status.checkpoint_step is not None:
        lines.append(f"checkpoint           step {status.checkpoint_step}")
    if status.state == "stopped":
        lines.append(
            f"continue it with     edem run {folder / 'case.toml'} --out {folder} --resume"
        )
    return "\n".join(lines)


def info_table(paths: list[Path]) -> tuple[str, int]:
    """One row per run (a sweep at a glance) and the number of paths that are not runs."""
    header = ("run", "state", "particles", "frames", "progress")
    rows, bad = [], 0
    for path in paths:
        try:
            status = run_status(path)
        except CaseError as exc:
            bad += 1
            rows.append((str(path), "unreadable", "-", "-", str(exc)))
            continue
        frames = "-" if status.frames is None else str(status.frames)
        rows.append((str(path), status.state, str(status.particles), frames, status.progress()))
    widths = [max(len(row[i]) for row in [header, *rows]) for i in range(len(header) - 1)]
    lines = [
        "  ".join(cell.ljust(width) for cell, width in zip(row, widths)) + "  " + row[-1]
        for row in [header, *rows]
    ]
    return "\n".join(line.rstrip() for line in lines), bad
