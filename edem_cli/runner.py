"""`edem run`: run folder, writers, checkpoints, resume and interruption around the Stepper.

Run folder (docs/architecture.md, section 6): case.toml (resolved case), trajectory.h5,
checkpoint.h5, log.txt. Frames are written at step 0, every `output_every` steps and at the
last step; checkpoints every `checkpoint_every` steps, at the end and on interruption.
"""

from __future__ import annotations

import signal
import time as clock
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from edem_cli import __version__
from edem_cli.config.load import case_to_toml, load_case
from edem_cli.errors import CaseError, Interrupted, OutputError, SimulationDiverged, first_line
from edem_cli.io import run_folder
from edem_cli.io.lock import RunLock
from edem_cli.io.room import check_room
from edem_cli.io.writers import RunContext, TrajectoryOutput, Writer, WriterEntry, run_writers
from edem_cli.stop import StopRequest, StopRequested
from edem_cli.thermo_log import ThermoLine


@dataclass
class RunSummary:
    folder: Path
    particles: int
    first_step: int
    last_step: int
    dt: float
    wall_seconds: float
    frames: int

    def line(self) -> str:
        stepped = self.last_step - self.first_step
        rate = stepped / self.wall_seconds if self.wall_seconds > 0 else float("inf")
        return (
            f"done: {self.particles} particles, steps {self.first_step}->{self.last_step} "
            f"(t = {self.last_step * self.dt:.6g} s) in {self.wall_seconds:.2f} s "
            f"({rate:.4g} steps/s), {self.frames} frames in {self.folder}"
        )


ProgressCallback = Callable[[int, int], None]
"""Called with (steps done, steps to do) now and then during the loop."""


class RunLog:
    """Appends time-stamped lines to log.txt."""

    def __init__(self, path: Path):
        self.handle = open(path, "a", encoding="utf-8")  # noqa: SIM115 (open for the whole run)

    def write(self, message: str) -> None:
        stamp = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
        self.handle.write(f"{stamp} {message}\n")
        self.handle.flush()

    def close(self) -> None:
        self.handle.close()


SLICE_SECONDS = 0.2
"""Wall time of one call to Stepper.advance between checks of Ctrl-C and progress."""


def _write_due(
    writers: list, stepper, log: Callable[[str], None], folder: Path, thermo: ThermoLine
) -> None:
    """Every writer due at the current step writes, in order; before a writer that syncs
    (the checkpoint) the state is checked and the writers before it are flushed. At each
    trajectory frame the log gets its thermo line. Nothing is written unless the disk has
    room for it (io/room.py)."""
    from edem_cli.stepper import assert_finite

    step = stepper.state.step
    if any(writer.due(step) for _, writer in writers):
        check_room(folder, _frame_bytes(stepper), _checkpoint_bytes(stepper))
    if any(isinstance(writer, TrajectoryOutput) and writer.due(step) for _, writer in writers):
        log(thermo(stepper))
    for index, (entry, writer) in enumerate(writers):
        if writer.due(step):
            if entry.syncs:
                assert_finite(stepper.state, stepper.sim)
                for _, earlier in writers[:index]:
                    earlier.save()
            writer.write()


def _close_writers(writers: list) -> None:
    """Close every writer, even when one fails (on a full disk the trajectory's close can),
    then raise the first failure."""
    failure = None
    for _, writer in writers:
        try:
            writer.close()
        except OSError as exc:
            failure = failure or exc
    if failure is not None:
        raise failure


def _frame_bytes(stepper) -> int:
    """Estimated bytes of one trajectory frame: 25 numbers per particle, the surface charges,
    up to one contact record (17 numbers) per particle and pair."""
    state = stepper.state
    surface = stepper.electrostatics.surface_charge()
    contacts = stepper.contact.touching_pairs() + state.count
    return 8 * (25 * state.count + (0 if surface is None else surface.size) + 17 * contacts)


def _checkpoint_bytes(stepper) -> int:
    """Bytes of the arrays a checkpoint holds."""
    arrays = list(stepper.state.arrays().values())
    arrays += [a for stage in stepper.stage_arrays().values() for a in stage.values()]
    return sum(np.asarray(a).nbytes for a in arrays)


class _Pace:
    """How many steps fit in about SLICE_SECONDS, from the last slice's speed."""

    def __init__(self):
        self.steps = 1
        self.started = 0.0

    def start(self) -> None:
        self.started = clock.perf_counter()

    def stop(self, steps: int) -> None:
        per_step = (clock.perf_counter() - self.started) / steps
        self.steps = max(1, min(1000, int(SLICE_SECONDS / max(per_step, 1e-9))))


class _StopFlag:
    """SIGINT/SIGTERM raise the stop request (stop.py) that the loop checks between slices
    and the induced-charge solve within its work."""

    def __init__(self, request: StopRequest):
        self.request = request
        self.previous = {}

    @property
    def raised(self) -> bool:
        return self.request.raised

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            self.previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, frame):
        self.request.raised = True

    def __exit__(self, *exc):
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)


def run(
    case_path: Path,
    out: Path | None = None,
    overrides: list[str] | None = None,
    resume: bool = False,
    overwrite: bool = False,
    progress: ProgressCallback | None = None,
    warn: Callable[[str], None] | None = None,
) -> RunSummary:
    """Run (or resume) a case. Raises CaseError before touching any file on bad input (or
    when another run holds the folder), SimulationDiverged (last checkpoint kept),
    OutputError when the folder cannot be written (last complete checkpoint kept) and
    Interrupted (checkpoint written). Floating-point overflow is not warned about: a
    non-finite state is reported as divergence instead."""
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            return _run(case_path, out, overrides, resume, overwrite, progress, warn)
    except OSError as exc:
        UNCLOSED.append(exc)  # its traceback holds the open files (see _run)
        raise OutputError(
            f"writing the run folder failed: {os_reason(exc)}. The last complete checkpoint "
            "is kept: free space or fix the permission, then continue with --resume (or, if "
            "the run had not written its first checkpoint, run it again)"
        ) from None


UNCLOSED: list[OSError] = []
"""I/O failures whose files were left open: freeing them would write to them again, so the
command line ends the process without that (os._exit, cli.py)."""


def os_reason(exc: OSError) -> str:
    """An OSError in one line: its reason and file, without HDF5's error stack."""
    reason = exc.strerror or first_line(exc)
    return f"{reason} ({exc.filename})" if exc.filename else reason


def _run(
    case_path: Path,
    out: Path | None,
    overrides: list[str] | None,
    resume: bool,
    overwrite: bool,
    progress: ProgressCallback | None,
    warn: Callable[[str], None] | None,
) -> RunSummary:
    case, _ = load_case(case_path, overrides)
    folder = out if out is not None else Path("runs") / case.name
    run_folder.check(folder, resume, overwrite)
    case_toml = case_to_toml(case)
    # The numerical modules load only once the input is known to be good: bad input fails fast.
    from edem_cli.build import build
    from edem_cli.stages.detect import ContactList
    from edem_cli.stepper import Stepper, assert_finite

    with ExitStack() as locked:
        state, sim = build(case)
        if resume:
            # Read under the lock: no other run is writing the checkpoint.
            locked.enter_context(RunLock.take(folder))
            run_folder.check(folder, resume, overwrite, locked=True)
            checkpoint = run_folder.resumable_checkpoint(folder, case_toml)
            if checkpoint.dt != sim.dt:
                raise CaseError(
                    f"--resume: the time step resolved to {sim.dt!r} s but the run used "
                    f"{checkpoint.dt!r} s"
                )
            if sim.steps < checkpoint.state.step:
                raise CaseError(
                    f"--resume: time.steps = {sim.steps} is below the checkpoint's step "
                    f"{checkpoint.state.step}; give at least that many steps"
                )
            if checkpoint.state.count != state.count:
                raise CaseError(
                    f"--resume: the checkpoint holds {checkpoint.state.count} particles but "
                    f"the case has {state.count}; it is damaged. Start again with --overwrite."
                )
            state = checkpoint.state
            contacts = ContactList.from_arrays(checkpoint.stages["contacts"], state)
            held = checkpoint.stages.get("electrostatics")
            if state.step == sim.steps:
                return RunSummary(
                    folder=folder,
                    particles=state.count,
                    first_step=state.step,
                    last_step=state.step,
                    dt=sim.dt,
                    wall_seconds=0.0,
                    frames=run_folder.frame_count(folder),
                )
        else:
            contacts = held = None
        request = StopRequest()
        # From here to the end the run's signals only raise the stop request: the files are
        # written whole, and the loop ends at a checkpoint.
        with _StopFlag(request) as stop:
            stepper = Stepper(state, sim, contacts, held, request.check)
            if not resume:
                try:
                    stepper.evaluate_forces()
                    assert_finite(state, sim)
                except StopRequested:
                    raise Interrupted(
                        "interrupted at step 0, before anything was written"
                    ) from None
                except SimulationDiverged as exc:
                    raise CaseError(
                        f"the initial state cannot be simulated: {exc.detail} at step 0. "
                        "Start from a state with shallower overlaps (contact."
                        "allow_initial_overlap accepts overlaps of up to 30% of the "
                        "smaller semi-axis)."
                    ) from None
                # Locked before the first byte is written; checked again under the lock.
                locked.enter_context(RunLock.take(folder))
                restarted = run_folder.check(folder, resume, overwrite, locked=True)
                run_folder.clear(folder)  # an earlier run (--overwrite) or an interrupted start
            (folder / "case.toml").write_text(case_toml, encoding="utf-8")
            log = RunLog(folder / "log.txt")
            log.write(
                f"edem {__version__} {'resume' if resume else 'run'} {case_path} "
                f"name={case.name} particles={state.count} dt={sim.dt:.6g} s "
                f"steps={state.step}->{sim.steps}"
            )
            if not resume and restarted:
                log.write("the folder held a start interrupted before its first checkpoint; "
                          "started again")  # fmt: skip
            for warning in sim.warnings:
                log.write(f"warning: {warning}")
                if warn is not None:
                    warn(warning)
            context = RunContext(folder, stepper, case_toml, resume, log.write)
            first_step = state.step
            thermo = ThermoLine(first_step)
            started = clock.perf_counter()
            last_report = started
            writers: list[tuple[WriterEntry, Writer]] = []
            named: dict[str, Writer] = {}
            try:
                for name, entry in run_writers(case.output.writers):
                    named[name] = entry.open(context)
                    writers.append((entry, named[name]))
                if not resume:
                    # step 0: the first frame and checkpoint
                    _write_due(writers, stepper, log.write, folder, thermo)
                pace = _Pace()
                while state.step < sim.steps:
                    if stop.raised:  # during the last slice or the step-0 writes
                        assert_finite(state, sim)
                        for _, writer in writers:
                            writer.save()
                        log.write(f"interrupted at step {state.step}; checkpoint written")
                        raise Interrupted(
                            f"interrupted at step {state.step}; checkpoint written to "
                            f"{folder / 'checkpoint.h5'}; continue with --resume"
                        )
                    # Up to the next step at which a writer is due, in slices of about
                    # SLICE_SECONDS so that Ctrl-C and progress stay responsive.
                    boundary = min(writer.next_due(state.step) for _, writer in writers)
                    if boundary <= state.step:
                        raise RuntimeError(
                            f"a writer is due again at step {boundary} (now {state.step})"
                        )
                    steps = min(boundary - state.step, pace.steps)
                    snapshot = stepper.snapshot() if stepper.can_stop_mid_step else None
                    pace.start()
                    try:
                        stepper.advance(steps)
                    except StopRequested:
                        stepper.rewind(snapshot)  # to the slice's start: a completed step
                    else:
                        pace.stop(steps)
                        _write_due(writers, stepper, log.write, folder, thermo)
                    now = clock.perf_counter()
                    if progress is not None and now - last_report > 0.1:
                        progress(state.step - first_step, sim.steps - first_step)
                        last_report = now
            except SimulationDiverged as exc:
                log.write(str(exc))
                raise
            except OSError:
                # Closing an HDF5 file whose write failed writes again (and can crash): the
                # files stay open, and the command ends without closing them (cli.py).
                writers = []
                raise
            finally:
                frames = named["trajectory"].frame_count if writers and "trajectory" in named else 0
                _close_writers(writers)
            elapsed = clock.perf_counter() - started
            if progress is not None:
                progress(sim.steps - first_step, sim.steps - first_step)
            summary = RunSummary(
                folder=folder,
                particles=state.count,
                first_step=first_step,
                last_step=state.step,
                dt=sim.dt,
                wall_seconds=elapsed,
                frames=frames,
            )
            log.write(summary.line())
            log.close()
            return summary
