"""`edem sweep`: every point of a sweep run locally (a pool of run processes), on a Dask
distributed cluster, or one point of a batch array (`--index`); sweep.csv kept up to date.

One sweep per output folder: a full sweep holds DIR/sweep.lock exclusively, the array tasks
of a batch sweep hold it shared (they run at once, each on its own run folder, whose own
lock keeps one writer per run), so that any two sweeps into one folder are refused.
"""

from __future__ import annotations

import fcntl
import os
import signal
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from pathlib import Path

from edem_cli.errors import CaseError
from edem_cli.io.lock import RunLock
from edem_cli.sweep.execute import (
    LiveRuns,
    RunRecord,
    read_record,
    run_point,
    state_folder,
    write_record,
)
from edem_cli.sweep.spec import Sweep, load_sweep
from edem_cli.sweep.summary import write_summary

SWEEP_LOCK = "sweep.lock"
SUMMARY_EVERY = 5.0
"""Seconds between rewrites of sweep.csv while runs finish (and at the end)."""

Progress = Callable[[RunRecord, int, int], None]
"""Told of each finished run, with the count done so far and the total."""


def default_out(sweep_path: Path) -> Path:
    return Path("runs") / sweep_path.stem


def check_folder(out: Path, sweep: Sweep, resume: bool) -> None:
    """Refuse to start a sweep over the runs of an earlier one unless --resume."""
    if out.exists() and not out.is_dir():
        raise CaseError(f"--out {str(out)!r} is a file, not a folder")
    if resume:
        return
    earlier = [p.name for p in sweep.points if (out / p.name).exists()]
    if (out / "sweep.csv").exists() or earlier:
        raise CaseError(
            f"sweep folder {str(out)!r} already holds a sweep"
            + (
                f" (runs {', '.join(earlier[:3])}{', ...' if len(earlier) > 3 else ''})"
                if earlier
                else ""
            )
            + "; add --resume to continue it, or choose another folder with --out"
        )


def records(out: Path, sweep: Sweep) -> list[RunRecord]:
    return [read_record(out, point) for point in sweep.points]


class _Summary:
    """Rewrites sweep.csv now and then as runs finish, and at the end."""

    def __init__(self, out: Path, sweep: Sweep):
        self.out, self.sweep, self.written = out, sweep, 0.0
        state_folder(out).mkdir(parents=True, exist_ok=True)

    def __call__(self, force: bool = False) -> None:
        if force or time.monotonic() - self.written > SUMMARY_EVERY:
            with open(state_folder(self.out) / "summary.lock", "a") as handle:
                fcntl.flock(handle.fileno(), fcntl.LOCK_EX)  # array tasks write it too
                write_summary(self.out, self.sweep, records(self.out, self.sweep))
            self.written = time.monotonic()


def _start(out: Path, sweep: Sweep, resume: bool) -> tuple[_Summary, list, int]:
    """The summary writer (sweep.csv written once now), the points still to run (all of
    them, or with --resume those not done) and how many are done already."""
    summary = _Summary(out, sweep)
    todo = [p for p in sweep.points if not resume or read_record(out, p).status != "done"]
    summary(force=True)
    return summary, todo, len(sweep.points) - len(todo)


def run_local(
    sweep: Sweep,
    out: Path,
    workers: int,
    threads_per_run: int,
    resume: bool,
    progress: Progress | None = None,
) -> list[RunRecord]:
    """Every point through a pool of `workers` run processes. SIGINT or SIGTERM stops the
    runs at their checkpoints (they end 'interrupted') and starts no more."""
    summary, todo, done = _start(out, sweep, resume)
    live = LiveRuns()
    previous = {}

    def stop(signum, frame):
        live.stop()

    for sig in (signal.SIGINT, signal.SIGTERM):
        previous[sig] = signal.signal(sig, stop)
    try:
        with ThreadPoolExecutor(max_workers=workers) as pool:
            pending = {pool.submit(run_point, sweep, p, out, threads_per_run, live) for p in todo}
            while pending:
                finished, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
                for future in finished:
                    done += 1
                    if progress is not None:
                        progress(future.result(), done, len(sweep.points))
                summary()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        summary(force=True)
    return records(out, sweep)


def _dask_task(sweep_path: str, out: str, index: int, threads_per_run: int) -> dict:
    """One point as a Dask task: the sweep file is read again on the worker (a shared file
    system holds it and the run folders). Re-run after a lost worker, it resumes the run."""
    from dataclasses import asdict

    sweep = load_sweep(Path(sweep_path))
    return asdict(run_point(sweep, sweep.points[index], Path(out), threads_per_run))


def run_dask(
    sweep: Sweep,
    out: Path,
    address: str,
    threads_per_run: int,
    resume: bool,
    progress: Progress | None = None,
) -> list[RunRecord]:
    """Every point as a task on the Dask distributed scheduler at `address`; a worker lost
    mid-run is the scheduler's to recover from (the task runs again elsewhere)."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise CaseError(
            "--scheduler needs Dask distributed, an optional extra: pip install 'edem[dask]'"
        ) from None
    summary, todo, done = _start(out, sweep, resume)
    try:
        client = Client(address, timeout=30)
    except (OSError, TimeoutError) as exc:
        raise CaseError(f"--scheduler {address!r}: cannot connect ({exc})") from None
    try:
        futures = [
            client.submit(
                _dask_task,
                str(sweep.path),
                str(out.resolve()),
                point.index,
                threads_per_run,
                key=f"edem-{sweep.stem}-{point.name}-{os.getpid()}",
                pure=False,
            )
            for point in todo
        ]
        for future in as_completed(futures):
            done += 1
            try:
                record = RunRecord(**future.result())
            except Exception as exc:
                point = todo[futures.index(future)]
                record = RunRecord(point.name, point.index, "failed", None, 0.0, str(exc))
                write_record(out, record)
            if progress is not None:
                progress(record, done, len(sweep.points))
            summary()
    finally:
        client.close()
        summary(force=True)
    return records(out, sweep)


def run_index(sweep: Sweep, out: Path, index: int, threads_per_run: int) -> RunRecord:
    """One point of a batch array task (`--index K`): resumes it if it was stopped, skips
    it if done, and updates sweep.csv."""
    if not 0 <= index < len(sweep.points):
        raise CaseError(f"--index {index}: the sweep has runs 0 to {len(sweep.points) - 1}")
    with RunLock.take(out, SWEEP_LOCK, "sweep", shared=True):
        record = run_point(sweep, sweep.points[index], out, threads_per_run)
        _Summary(out, sweep)(force=True)
    return record


def lock_sweep(out: Path) -> RunLock:
    """The exclusive lock of a full sweep (CaseError naming the holder when held)."""
    return RunLock.take(out, SWEEP_LOCK, "sweep")
