"""Output writers: what a run writes into its folder, each on its own cadence.

The runner (runner.py) builds the writers of a run from WRITERS, advances the stepper to the
next step at which any writer is due, and then calls `write()` on every writer due at that
step, in registration order. A writer whose entry has `syncs` (the checkpoint) is a sync
point: every writer before it is flushed first, so that what the checkpoint refers to is on
disk when the checkpoint is. On Ctrl-C the runner calls `save()` on every writer (flush; the
checkpoint writes itself). Built in:

    trajectory   trajectory.h5, frames at step 0, every output_every steps, at the end
                 (with [output] contacts, every contact of each frame); trajectory.xdmf,
                 its description for ParaView, when the run stops
    thermo       thermo.csv, one row per frame: energies, contacts, largest speed
    checkpoint   checkpoint.h5, at step 0, every checkpoint_every steps, at the end

`trajectory` and `checkpoint` always run; others run when `[output] writers` names them.
This module imports nothing heavy: a writer loads what it needs when it opens. How to add a
writer: docs/architecture.md, "Add an output writer".
"""

from __future__ import annotations

import csv
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from edem_cli.registry import Registry


@dataclass
class RunContext:
    """What a writer sees of a run: the folder, the stepper (its state, simulation and stage
    arrays), the resolved case as TOML, whether the run resumes, and a log function."""

    folder: Path
    stepper: Any
    case_toml: str
    resume: bool
    log: Callable[[str], None]

    @property
    def state(self):
        return self.stepper.state

    @property
    def sim(self):
        return self.stepper.sim


class Writer(Protocol):
    def due(self, step: int) -> bool:
        """Whether the writer writes at `step` (the run's last step included)."""

    def next_due(self, step: int) -> int:
        """The first step after `step` at which it is due (the runner stops there)."""

    def write(self) -> None:
        """Write the run's current state (its step is state.step)."""

    def save(self) -> None:
        """Make everything written so far durable (the run is being interrupted)."""

    def close(self) -> None:
        """Release files; called once, also after an error."""


@dataclass(frozen=True)
class WriterEntry:
    """open(context) -> Writer; files: what the writer writes in the run folder (what
    --overwrite may delete; any other file in the folder makes it refuse); always: runs in
    every run; syncs: a sync point, run after every other writer (module docstring)."""

    open: Callable[[RunContext], Writer]
    files: tuple[str, ...]
    summary: str
    always: bool = False
    syncs: bool = False


WRITERS: Registry[WriterEntry] = Registry("output writer", "output.writers")


def _next_multiple(step: int, every: int) -> int:
    return (step // every + 1) * every


class Cadence:
    """Due at multiples of `every` and at the run's last step `last`."""

    def __init__(self, every: int, last: int):
        self.every = every
        self.last = last

    def due(self, step: int) -> bool:
        return step % self.every == 0 or step == self.last

    def next_due(self, step: int) -> int:
        return min(_next_multiple(step, self.every), self.last)


class TrajectoryOutput(Cadence):
    """Frames of trajectory.h5 (io/trajectory.py) at time.output_every and the last step."""

    def __init__(self, context: RunContext):
        from edem_cli.io.trajectory import TrajectoryWriter

        sim, state, stepper = context.sim, context.state, context.stepper
        super().__init__(sim.case.time.output_every, sim.steps)
        self.stepper = stepper
        self.contacts = None
        if sim.case.output.contacts:
            from edem_cli.stages.contact_records import contact_records

            self.contacts = contact_records
        path = self.path = context.folder / "trajectory.h5"
        if context.resume:
            self.file = TrajectoryWriter.reopen(path, state.step, self.every, context.case_toml)
        else:
            self.file = TrajectoryWriter.create(
                path,
                state,
                sim.dt,
                context.case_toml,
                stepper.electrostatics.surface(),
                contacts=self.contacts is not None,
            )

    @property
    def frame_count(self) -> int:
        return self.file.frame_count

    def write(self) -> None:
        stepper = self.stepper
        state = stepper.state
        self.file.append(
            state,
            state.step * stepper.sim.dt,
            stepper.energies(),
            stepper.electrostatics.surface_charge(),
            self.contacts(stepper) if self.contacts else None,
        )
        # Each frame reaches the file at once: a killed run leaves every written frame.
        self.file.flush()

    def save(self) -> None:
        self.file.flush()

    def close(self) -> None:
        """Close the trajectory, then describe its frames in trajectory.xdmf (ParaView)."""
        from edem_cli.io.xdmf import write_xdmf

        self.file.close()
        write_xdmf(self.path)


class CheckpointOutput(Cadence):
    """checkpoint.h5 (io/checkpoint.py), written atomically, at time.checkpoint_every and the
    last step, and on save(). A fresh run writes one at step 0."""

    def __init__(self, context: RunContext):
        super().__init__(context.sim.case.time.checkpoint_every, context.sim.steps)
        self.context = context
        self.path = context.folder / "checkpoint.h5"
        self.written = context.state.step if context.resume else -1
        """The step of the checkpoint on disk (a resumed run starts from one)."""

    def _checkpoint(self) -> bool:
        """Write the checkpoint of the current step unless it is on disk already."""
        from edem_cli.io.checkpoint import write_checkpoint

        context = self.context
        state = context.state
        if self.written == state.step:
            return False
        write_checkpoint(
            self.path, state, context.stepper.stage_arrays(), context.sim.dt, context.case_toml
        )
        self.written = state.step
        return True

    def write(self) -> None:
        step = self.context.state.step
        if self._checkpoint() and 0 < step < self.context.sim.steps:
            self.context.log(f"checkpoint at step {step}")

    def save(self) -> None:
        self._checkpoint()  # the runner logs the interruption

    def close(self) -> None:
        pass


THERMO_COLUMNS = (
    "step",
    "time",
    "kinetic_translational",
    "kinetic_rotational",
    "elastic",
    "electrostatic",
    "gravitational",
    "contacts",
    "largest_speed",
)
"""thermo.csv's columns: step, time (s), the energies of frames/energy (J), the touching pairs
(particle-particle), the largest particle speed (m/s)."""


def kept_on_resume(step, keep_through_step: int, every: int):
    """Whether output written at `step` survives a resume from the checkpoint at
    keep_through_step: everything before it, and the output at it if that is on the writer's
    cadence (an uninterrupted run would not have an off-cadence final one). Works on arrays."""
    return (step < keep_through_step) | ((step == keep_through_step) & (step % every == 0))


class RowLog(Cadence):
    """A CSV file of one row per due step (step first), flushed row by row so that a running
    job can be watched (`tail -f`). Opened for a resumed run, it drops the rows that
    kept_on_resume does not keep (and a row cut short by a kill), atomically. Subclasses give
    `filename`, `columns` and write() (calling row())."""

    filename = ""
    columns: tuple[str, ...] = ()

    def __init__(self, context: RunContext, every: int):
        super().__init__(every, context.sim.steps)
        self.stepper = context.stepper
        path = context.folder / self.filename
        if context.resume and path.exists():
            _truncate_rows(path, context.state.step, self.every, len(self.columns))
            self.handle = open(path, "a", newline="", encoding="utf-8")  # noqa: SIM115
        else:
            self.handle = open(path, "w", newline="", encoding="utf-8")  # noqa: SIM115
            self.handle.write(",".join(self.columns) + "\n")
        self.rows = csv.writer(self.handle, lineterminator="\n")

    def row(self, values) -> None:
        self.rows.writerow(values)
        self.handle.flush()

    def save(self) -> None:
        self.handle.flush()
        os.fsync(self.handle.fileno())

    def close(self) -> None:
        self.handle.close()


class ThermoOutput(RowLog):
    """thermo.csv: one row per trajectory frame (THERMO_COLUMNS)."""

    filename = "thermo.csv"
    columns = THERMO_COLUMNS

    def __init__(self, context: RunContext):
        super().__init__(context, context.sim.case.time.output_every)

    def write(self) -> None:
        import numpy as np

        stepper = self.stepper
        state = stepper.state
        energies = stepper.energies()
        speed = np.sqrt((state.velocity**2).sum(axis=1)).max() if state.count else 0.0
        self.row(
            [state.step, repr(state.step * stepper.sim.dt)]
            + [repr(float(energies[name])) for name in THERMO_COLUMNS[2:7]]
            + [stepper.contact.touching_pairs(), repr(float(speed))]
        )


def _truncate_rows(path: Path, keep_through_step: int, every: int, width: int) -> None:
    """Keep the header and the rows that kept_on_resume keeps; a row that is not `width`
    fields with a whole step first (the tail of a killed write) goes too."""
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    kept = lines[:1]
    for line in lines[1:]:
        fields = line.rstrip("\n").split(",")
        if not line.endswith("\n") or len(fields) != width or not fields[0].isdigit():
            continue
        if kept_on_resume(int(fields[0]), keep_through_step, every):
            kept.append(line)
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text("".join(kept), encoding="utf-8")
    os.replace(temporary, path)


WRITERS.register(
    "trajectory",
    WriterEntry(
        TrajectoryOutput,
        (
            "trajectory.h5",
            "trajectory.h5.tmp",
            "trajectory.xdmf",
            "trajectory.xdmf.tmp",
        ),
        "HDF5 frames, and their XDMF description for ParaView",
        always=True,
    ),
)
WRITERS.register(
    "thermo",
    WriterEntry(ThermoOutput, ("thermo.csv", "thermo.csv.tmp"), "energies and contacts per frame"),
)
WRITERS.register(
    "checkpoint",
    WriterEntry(
        CheckpointOutput,
        ("checkpoint.h5", "checkpoint.h5.tmp"),
        "complete state, atomically",
        always=True,
        syncs=True,
    ),
)


def run_writers(names: list[str]) -> list[tuple[str, WriterEntry]]:
    """The writers of a run: those that always run and those named, in registration order,
    except that the sync points (the checkpoint) come last, after every writer they sync."""
    chosen = [(name, entry) for name, entry in WRITERS.items() if entry.always or name in names]
    return [w for w in chosen if not w[1].syncs] + [w for w in chosen if w[1].syncs]


def run_files() -> tuple[str, ...]:
    """Every file any writer may write, plus case.toml and log.txt."""
    files = ["case.toml", "log.txt"]
    for entry in WRITERS.items():
        files += [name for name in entry[1].files if name not in files]
    return tuple(files)
