"""Running the points of a sweep: one `edem run` process per point, whatever executes it
(the local pool, a Dask task, a batch array task).

Each run is the command line's own `python -m edem_cli run CASE --out DIR/<name> --quiet
--set ...`, in its own process: a crash of one run cannot take the sweep down, and its
results are bit for bit those of the same `edem run` typed by hand. Where the point stands
decides what runs: a finished folder is skipped, a stopped one (interrupted, or its worker
lost) continues with --resume from its checkpoint, anything else starts afresh. The outcome
of every run is a record, DIR/.sweep/runs/<name>.json, written whole (io/atomic.py), from
which sweep.csv is made (sweep/summary.py).
"""

from __future__ import annotations

import ctypes
import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from edem_cli.errors import CaseError
from edem_cli.io.atomic import write_atomically
from edem_cli.io.lock import holder
from edem_cli.run_info import run_status
from edem_cli.sweep.spec import Sweep, SweepPoint

STATE_FOLDER = ".sweep"
"""The sweep's own files inside its output folder: runs/<name>.json records, logs/."""
LOCK_WAIT = 120.0
"""Seconds a run waits for a folder that another process still holds (a lost worker's run
writing its last checkpoint) before it is recorded as failed."""
_LIBC = ctypes.CDLL(None, use_errno=True) if sys.platform.startswith("linux") else None
PR_SET_PDEATHSIG = 1


@dataclass
class RunRecord:
    """The outcome of one point (one row of sweep.csv before its summary scalars)."""

    run: str
    index: int
    status: str
    """done, failed, interrupted or pending."""
    exit_code: int | None
    wall_s: float
    error: str = ""
    scalars: dict[str, float] = field(default_factory=dict)


def state_folder(out: Path) -> Path:
    return out / STATE_FOLDER


def record_path(out: Path, name: str) -> Path:
    return state_folder(out) / "runs" / f"{name}.json"


def write_record(out: Path, record: RunRecord) -> None:
    path = record_path(out, record.run)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(asdict(record), indent=1, default=float)
    write_atomically(path, lambda temporary: temporary.write_text(text, encoding="utf-8"))


def read_record(out: Path, point: SweepPoint) -> RunRecord:
    """The point's record, or a pending one when it has none (never run, or unreadable)."""
    try:
        data = json.loads(record_path(out, point.name).read_text(encoding="utf-8"))
        return RunRecord(**data)
    except (OSError, ValueError, TypeError):
        return RunRecord(point.name, point.index, "pending", None, 0.0)


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the thread that started it dies (a Dask
    worker killed mid-sweep, a killed sweep), so that no orphan keeps the run folder; the run
    ends at a checkpoint (exit 130) and a retry resumes it."""
    if _LIBC is not None:
        _LIBC.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


class LiveRuns:
    """The run processes now running, so that a stopped sweep can stop them."""

    def __init__(self):
        self.lock = threading.Lock()
        self.processes: set[subprocess.Popen] = set()
        self.stopping = False

    def start(self, command: list[str], log, env: dict) -> subprocess.Popen | None:
        """Start a run process, its output into `log`; None once the sweep is stopping
        (checked under the lock that stop() takes, so no run escapes the stop)."""
        with self.lock:
            if self.stopping:
                return None
            log.write(f"$ {' '.join(command)}\n")
            log.flush()
            process = subprocess.Popen(
                command,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                env=env,
                preexec_fn=_die_with_parent,
            )
            self.processes.add(process)
            return process

    def ended(self, process: subprocess.Popen) -> None:
        with self.lock:
            self.processes.discard(process)

    def stop(self) -> None:
        """SIGTERM to every run: each ends at a checkpoint within about a second."""
        with self.lock:
            self.stopping = True
            for process in self.processes:
                if process.poll() is None:
                    process.send_signal(signal.SIGTERM)


def _wait_for_folder(folder: Path) -> None:
    """Wait while another process holds the run folder (CaseError after LOCK_WAIT)."""
    deadline = time.monotonic() + LOCK_WAIT
    while (running := holder(folder)) is not None:
        if time.monotonic() > deadline:
            raise CaseError(f"the run folder is still held by another edem run ({running})")
        time.sleep(0.2)


def _state(folder: Path) -> str:
    """'finished', 'stopped' or 'new' (absent, never checkpointed or not a readable run)."""
    if not folder.is_dir():
        return "new"
    try:
        state = run_status(folder).state
    except CaseError:
        return "new"
    return state if state in ("finished", "stopped") else "new"


def run_command(sweep: Sweep, point: SweepPoint, folder: Path, resume: bool) -> list[str]:
    """The `edem run` command of a point."""
    command = [sys.executable, "-m", "edem_cli", "run", str(sweep.case), "--out", str(folder)]
    command.append("--quiet")
    for override in point.overrides:
        command += ["--set", override]
    return [*command, "--resume"] if resume else command


def _error_line(log: Path, start: int) -> str:
    """The last `error: ...` line the run wrote to its log after byte `start`."""
    try:
        with open(log, encoding="utf-8", errors="replace") as handle:
            handle.seek(start)
            lines = [line.strip() for line in handle if line.startswith("error:")]
    except OSError:
        return ""
    return lines[-1][len("error:") :].strip() if lines else ""


def run_point(
    sweep: Sweep,
    point: SweepPoint,
    out: Path,
    threads_per_run: int = 1,
    live: LiveRuns | None = None,
) -> RunRecord:
    """Run one point to its end (or resume it, or see that it is done) and record it."""
    from edem_cli.sweep.summary import final_scalars

    folder = out / point.name
    started = time.perf_counter()
    logs = state_folder(out) / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    log = logs / f"{point.name}.txt"
    start = 0
    try:
        _wait_for_folder(folder)
    except CaseError as exc:
        record = RunRecord(point.name, point.index, "failed", None, 0.0, str(exc))
        write_record(out, record)
        return record
    state = _state(folder)
    if state == "finished":
        known = read_record(out, point)
        if known.status == "done":
            return known
        code = 0
    else:
        env = dict(os.environ, NUMBA_NUM_THREADS=str(threads_per_run))
        env.update(OMP_NUM_THREADS=str(threads_per_run), OPENBLAS_NUM_THREADS="1")
        command = run_command(sweep, point, folder, resume=state == "stopped")
        live = live if live is not None else LiveRuns()
        with open(log, "a", encoding="utf-8") as handle:
            start = handle.tell()  # this attempt's output begins here
            process = live.start(command, handle, env)
            if process is None:  # the sweep is stopping: no more runs
                return read_record(out, point)
            code = process.wait()
            live.ended(process)
    wall = time.perf_counter() - started
    if code == 0:
        record = RunRecord(point.name, point.index, "done", 0, wall)
        record.scalars = final_scalars(folder)
    elif code == 130:
        record = RunRecord(point.name, point.index, "interrupted", code, wall)
    else:
        reason = _error_line(log, start)
        if code < 0:
            reason = reason or f"killed by signal {signal.Signals(-code).name}"
        record = RunRecord(point.name, point.index, "failed", code, wall, reason)
    write_record(out, record)
    return record
