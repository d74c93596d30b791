"""What `edem sweep` does with its options (cli.py only declares them)."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from pathlib import Path

from edem_cli.errors import CaseError, Interrupted, SweepIncomplete
from edem_cli.sweep import batch
from edem_cli.sweep.execute import RunRecord
from edem_cli.sweep.figure import plot_sweep
from edem_cli.sweep.run import (
    check_folder,
    default_out,
    lock_sweep,
    run_dask,
    run_index,
    run_local,
)
from edem_cli.sweep.spec import Sweep, load_sweep, validate_points
from edem_cli.sweep.summary import columns


def _listing(sweep: Sweep) -> str:
    lines = [f"{len(sweep.points)} runs of {sweep.case}:"]
    for point in sweep.points:
        lines.append(f"  {point.index:>4}  {point.name}  {' '.join(point.overrides)}")
    return "\n".join(lines)


class _RunProgress:
    """A line per finished run, and a rich progress bar over runs on a terminal."""

    def __init__(self, echo: Callable[[str], None], total: int):
        self.echo, self.bar, self.task = echo, None, None
        if sys.stderr.isatty():
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

            self.bar = Progress(TextColumn("sweep"), BarColumn(), MofNCompleteColumn())
            self.bar.start()
            self.task = self.bar.add_task("runs", total=total)

    def __call__(self, record: RunRecord, done: int, total: int) -> None:
        why = f": {record.error}" if record.error else ""
        text = f"run {done}/{total} {record.run}: {record.status} (exit {record.exit_code}"
        self.echo(f"{text}, {record.wall_s:.1f} s){why}")
        if self.bar is not None:
            self.bar.update(self.task, completed=done)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


def _check_plot(sweep: Sweep, column: str | None, against: str | None) -> None:
    """Refuse a --plot column or --plot-against key that sweep.csv will not have, before
    any run (a typo found after a long sweep costs the whole sweep)."""
    header = [c for c in columns(sweep.swept_keys) if c not in ("run", "status", "error")]
    for name, option in ((column, "--plot"), (against, "--plot-against")):
        if name is not None and name not in header:
            raise CaseError(
                f"{option} {name!r}: not a column of the sweep's summary; the allowed values "
                f"are {', '.join(header)} (sweep-collect --plot draws collected columns)"
            )


def sweep(
    sweep_file: Path,
    out: Path | None,
    workers: int | None,
    threads_per_run: int,
    scheduler: str | None,
    emit: str | None,
    resume: bool,
    dry_run: bool,
    index: int | None,
    plot: tuple[str | None, str | None],
    echo: Callable[[str], None],
) -> int:
    """Run the command; returns the exit code (CaseError for bad input)."""
    loaded = load_sweep(sweep_file)
    out = out if out is not None else default_out(sweep_file)
    if threads_per_run < 1:
        raise CaseError(f"--threads-per-run {threads_per_run}: give 1 or more threads")
    if emit is not None and emit not in batch.SCHEDULERS:
        raise CaseError(f"--emit {emit!r}: the allowed values are {', '.join(batch.SCHEDULERS)}")
    _check_plot(loaded, *plot)
    problems = validate_points(loaded) if index is None else []
    if problems:
        shown = "\n".join(problems[:10])
        more = f"\n... and {len(problems) - 10} more" if len(problems) > 10 else ""
        raise CaseError(
            f"{len(problems)} of the sweep's {len(loaded.points)} runs have a bad case; "
            f"nothing was run:\n{shown}{more}"
        )
    if dry_run:
        echo(_listing(loaded))
        echo(f"all {len(loaded.points)} cases are valid; the runs would go to {out}")
        return 0
    if emit is not None:
        echo(f"wrote {batch.emit(emit, loaded, out, threads_per_run)}")
        return 0
    if index is not None:
        record = run_index(loaded, out, index, threads_per_run)
        echo(f"{record.run}: {record.status} (exit {record.exit_code})")
        return {"done": 0, "interrupted": Interrupted.exit_code}.get(
            record.status, SweepIncomplete.exit_code
        )
    check_folder(out, loaded, resume)
    with lock_sweep(out):
        progress = _RunProgress(echo, len(loaded.points))
        try:
            address = scheduler or loaded.scheduler
            if address is not None:
                records = run_dask(loaded, out, address, threads_per_run, resume, progress)
            else:
                count = workers or max(1, (os.cpu_count() or 1) // threads_per_run)
                records = run_local(loaded, out, count, threads_per_run, resume, progress)
        finally:
            progress.close()
    if plot[0] is not None:
        echo(f"wrote {plot_sweep(out, plot[0], plot[1], loaded.swept_keys)}")
    statuses = [r.status for r in records]
    failed = statuses.count("failed")
    echo(
        f"sweep: {statuses.count('done')} done, {failed} failed, "
        f"{statuses.count('interrupted') + statuses.count('pending')} not finished; "
        f"summary: {out / 'sweep.csv'}"
    )
    if "interrupted" in statuses or "pending" in statuses:
        return Interrupted.exit_code
    return SweepIncomplete.exit_code if failed else 0
