"""Output writers: what a run writes into its folder, each on its own cadence.

The runner (runner.py) builds the writers of a run from WRITERS, advances the stepper to the
next step at which any writer is due, and then calls `write()` on every writer due at that
step, in registration order. A writer whose entry has `syncs` (the checkpoint) is a sync
point: every writer before it is flushed first, so that what the checkpoint refers to is on
disk when the checkpoint is. On Ctrl-C the runner calls `save()` on every writer (flush; the
checkpoint writes itself). Built in:

    trajectory   trajectory.h5, frames at step 0, every output_every steps, at the end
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
        """Whether the writer writes after `step` (the run's last step included)."""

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
    """open(context) -> Writer; files: what the writer writes in the run folder (a fresh
    run refuses nothing else, --overwrite deletes these); always: runs in every run; syncs:
    a sync point (see the module docstring)."""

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
        path = context.folder / "trajectory.h5"
        if context.resume:
            self.file = TrajectoryWriter.reopen(path, state.step, self.every, context.case_toml)
        else:
            self.file = TrajectoryWriter.create(
                path, state, sim.dt, context.case_toml, stepper.electrostatics.surface()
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
        )

    def save(self) -> None:
        self.file.flush()

    def close(self) -> None:
        self.file.close()


class CheckpointOutput(Cadence):
    """checkpoint.h5 (io/checkpoint.py), written atomically, at time.checkpoint_every and the
    last step, and on save(). A fresh run writes one at step 0."""

    def __init__(self, context: RunContext):
        super().__init__(context.sim.case.time.checkpoint_every, context.sim.steps)
        self.context = context
        self.path = context.folder / "checkpoint.h5"

    def write(self) -> None:
        from edem_cli.io.checkpoint import write_checkpoint

        context = self.context
        state = context.state
        write_checkpoint(
            self.path, state, context.stepper.stage_arrays(), context.sim.dt, context.case_toml
        )
        if 0 < state.step < context.sim.steps:
            context.log(f"checkpoint at step {state.step}")

    def save(self) -> None:
        self.write()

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


class ThermoOutput(Cadence):
    """thermo.csv: one row per trajectory frame (THERMO_COLUMNS), flushed row by row so that
    a running job can be watched (`tail -f`). A resumed run drops the rows after its
    checkpoint, as the trajectory does its frames."""

    def __init__(self, context: RunContext):
        sim, state = context.sim, context.state
        super().__init__(sim.case.time.output_every, sim.steps)
        self.stepper = context.stepper
        path = context.folder / "thermo.csv"
        if context.resume and path.exists():
            _truncate_rows(path, state.step, self.every)
            self.handle = open(path, "a", newline="", encoding="utf-8")  # noqa: SIM115
        else:
            self.handle = open(path, "w", newline="", encoding="utf-8")  # noqa: SIM115
            self.handle.write(",".join(THERMO_COLUMNS) + "\n")
        self.rows = csv.writer(self.handle, lineterminator="\n")

    def write(self) -> None:
        import numpy as np

        stepper = self.stepper
        state = stepper.state
        energies = stepper.energies()
        speed = np.sqrt((state.velocity**2).sum(axis=1)).max() if state.count else 0.0
        self.rows.writerow(
            [state.step, repr(state.step * stepper.sim.dt)]
            + [repr(float(energies[name])) for name in THERMO_COLUMNS[2:7]]
            + [stepper.contact.touching_pairs(), repr(float(speed))]
        )
        self.handle.flush()

    def save(self) -> None:
        self.handle.flush()
        os.fsync(self.handle.fileno())

    def close(self) -> None:
        self.handle.close()


def _truncate_rows(path: Path, keep_through_step: int, every: int) -> None:
    """Keep the header and the rows of steps below `keep_through_step`, and the row at it if
    it is on the cadence (as TrajectoryWriter.reopen does with frames)."""
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    kept = lines[:1]
    for line in lines[1:]:
        step = int(line.split(",", 1)[0])
        if step < keep_through_step or (step == keep_through_step and step % every == 0):
            kept.append(line)
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text("".join(kept), encoding="utf-8")
    os.replace(temporary, path)


WRITERS.register(
    "trajectory",
    WriterEntry(TrajectoryOutput, ("trajectory.h5",), "HDF5 frames", always=True),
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
    """The writers of a run, in registration order: those that always run and those named."""
    return [(name, entry) for name, entry in WRITERS.items() if entry.always or name in names]


def run_files() -> tuple[str, ...]:
    """Every file any writer may write, plus case.toml and log.txt."""
    files = ["case.toml", "log.txt"]
    for entry in WRITERS.items():
        files += [name for name in entry[1].files if name not in files]
    return tuple(files)
