"""Command line: `edem run`, `edem validate`, `edem check`, `edem info` (thin; no physics here).

Exit codes come from the exception classes of edem_cli.errors. Heavy modules (numpy, numba,
h5py, pydantic) are imported inside the commands so that `edem --help` answers at once.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import typer

from edem_cli.run_export import FORMATS as EXPORT_FORMATS

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    rich_markup_mode=None,
    help="edem: discrete element simulation of charged, polarisable ellipsoids.",
)


def _show_version(value: bool) -> None:
    if value:
        from edem_cli import __version__

        typer.echo(f"edem {__version__}")
        raise typer.Exit()


@app.callback()
def _options(
    version: bool = typer.Option(
        False,
        "--version",
        callback=_show_version,
        is_eager=True,
        help="Print the version and exit.",
    ),
) -> None:
    """edem: discrete element simulation of charged, polarisable ellipsoids."""


def _fail(message: str, code: int) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


def _end(exc) -> None:
    """Report an edem_cli.errors.EdemError and exit with its code."""
    _fail(str(exc), exc.exit_code)


class _ProgressBar:
    """A rich progress bar on stderr (steps, steps/s, ETA)."""

    def __init__(self):
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeRemainingColumn,
        )

        self.progress = Progress(
            TextColumn("stepping"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[rate]} steps/s"),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            transient=True,
        )
        self.task = None
        self.started = None

    def __call__(self, done: int, total: int) -> None:
        import time

        if self.task is None:
            self.progress.start()
            self.task = self.progress.add_task("run", total=total, rate="-")
            self.started = (time.perf_counter(), done)
        elapsed = time.perf_counter() - self.started[0]
        rate = (done - self.started[1]) / elapsed if elapsed > 0 else 0.0
        self.progress.update(self.task, completed=done, rate=f"{rate:.4g}")

    def close(self) -> None:
        if self.task is not None:
            self.progress.stop()


def _kernels_cached() -> bool:
    """Whether numba's cache holds the step kernel (kernels/step.py): beside the module, or
    anywhere under NUMBA_CACHE_DIR when that is set."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return any(Path(os.environ["NUMBA_CACHE_DIR"]).glob("**/step.*.nbi"))
    return any((Path(__file__).parent / "kernels" / "__pycache__").glob("step.*.nbi"))


@app.command()
def run(
    case: Path = typer.Argument(..., help="Case file (TOML)."),
    out: Path | None = typer.Option(None, "--out", help="Run folder (default runs/<name>)."),
    set_: list[str] | None = typer.Option(
        None,
        "--set",
        metavar="KEY=VALUE",
        help="Override a case key, value parsed as "
        "TOML: --set time.steps=500 --set "
        "particle.0.charge=1e-15. Repeatable.",
    ),
    resume: bool = typer.Option(
        False,
        "--resume",
        help="Continue the run in the folder from its checkpoint, to the case's step count.",
    ),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing run folder."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
) -> None:
    """Simulate a case; write case.toml, trajectory.h5, checkpoint.h5 and log.txt."""
    from edem_cli.errors import EdemError, OutputError
    from edem_cli.runner import run as run_case

    bar = _ProgressBar() if (sys.stderr.isatty() and not quiet) else None
    if bar is not None and not _kernels_cached():
        typer.echo(
            "compiling the numba kernels: the first run after an install takes a minute or "
            "more before it steps; later runs load them from the cache",
            err=True,
        )
    try:
        summary = run_case(
            case,
            out=out,
            overrides=set_ or [],
            resume=resume,
            overwrite=overwrite,
            progress=bar,
            warn=lambda text: typer.echo(f"warning: {text}", err=True),
        )
    except EdemError as exc:
        if bar is not None:
            bar.close()
        if isinstance(exc, OutputError):
            # The files of the failed write are still open: closing them, or the clean-up of
            # a normal exit, would write again. Leave at once.
            # HDF5 objects freed after a failed write would report the failure again.
            sys.unraisablehook = lambda unraisable: None
            typer.echo(f"error: {exc}", err=True)
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(exc.exit_code)
        _end(exc)
    finally:
        if bar is not None:
            bar.close()
    typer.echo(summary.line())


@app.command()
def validate(
    names: list[str] | None = typer.Argument(
        None, metavar="NAME", help="Benchmarks to run: a1, a2, b, dem (default: all)."
    ),
    out: Path = typer.Option(
        Path("runs/validate"),
        "--out",
        help="Output folder for report.json, figures and CSVs "
        "(files of an earlier validate run there are replaced).",
    ),
    quick: bool = typer.Option(
        False,
        "--quick",
        help="Coarse versions for CI (fewer points, no convergence series, a <= 4).",
    ),
) -> None:
    """Reproduce the draft's benchmarks A.1, A.2, B and the DEM impact tests; exit 1 on a fail."""
    import time

    from edem_cli.errors import EXIT_DONE, CaseError, ValidationFailed

    try:
        chosen = _validation_names(names)
        _validation_folder(out)
    except CaseError as exc:
        _end(exc)
    from edem_cli.validation.report import run_all, table, write_report

    started = time.perf_counter()
    results = run_all(
        chosen,
        out,
        quick,
        done=lambda r: typer.echo(
            f"{r.name}: {'pass' if r.passed else 'FAIL'} in {r.seconds:.1f} s", err=True
        ),
    )
    report = write_report(out, results, quick, time.perf_counter() - started)
    typer.echo(table(results))
    passed = all(r.passed for r in results)
    typer.echo(
        f"{'all passed' if passed else 'FAILED'}{' (quick)' if quick else ''}; report: {report}"
    )
    raise typer.Exit(EXIT_DONE if passed else ValidationFailed.exit_code)


def _validation_names(names: list[str] | None) -> list[str]:
    """The benchmarks to run, in order, without repeats; CaseError for an unknown name."""
    from edem_cli.errors import CaseError
    from edem_cli.validation import NAMES

    chosen = list(dict.fromkeys(names or NAMES))
    unknown = [n for n in chosen if n not in NAMES]
    if unknown:
        raise CaseError(
            f"unknown benchmark{'s' if len(unknown) > 1 else ''} "
            f"{', '.join(repr(n) for n in unknown)}; the allowed values are "
            f"{', '.join(NAMES)} (all of them when no name is given), for example "
            "`edem validate a1 b`."
        )
    return chosen


def _validation_folder(out: Path) -> None:
    """Create the report folder; CaseError if it is a file or cannot be made."""
    from edem_cli.errors import CaseError

    if out.exists() and not out.is_dir():
        raise CaseError(
            f"--out {str(out)!r} is a file, not a folder; give a folder for the report."
        )
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CaseError(f"--out {str(out)!r} cannot be created: {exc.strerror or exc}.") from None


@app.command()
def check(
    cases: list[Path] = typer.Argument(..., metavar="CASE...", help="Case files (TOML)."),
    set_: list[str] | None = typer.Option(
        None, "--set", metavar="KEY=VALUE", help="Override a case key (as for run), in every case."
    ),
) -> None:
    """Validate cases; print each resolved case and its derived quantities. Runs nothing.
    Every file is checked; exit 2 if any is bad."""
    from edem_cli.errors import CaseError
    from edem_cli.report import check_report

    failed = 0
    for case in cases:
        try:
            report = check_report(case, set_ or [])
        except CaseError as exc:
            failed += 1
            typer.echo(f"error: {exc}", err=True)
            continue
        typer.echo(f"# {case}\n{report}" if len(cases) > 1 else report)
    if failed:
        if len(cases) > 1:
            typer.echo(f"error: {failed} of {len(cases)} case files are bad", err=True)
        raise typer.Exit(CaseError.exit_code)


@app.command()
def info(
    runs: list[Path] = typer.Argument(
        ..., metavar="RUN...", help="Run folders, trajectory.h5 or checkpoint.h5 files."
    ),
) -> None:
    """Summarise a run (folder, trajectory or checkpoint); several runs give a table, one
    row each. A running run shows its progress."""
    from edem_cli.errors import CaseError
    from edem_cli.run_info import info_report, info_table

    if len(runs) > 1:
        table, bad = info_table(runs)
        typer.echo(table)
        if bad:
            raise typer.Exit(CaseError.exit_code)
        return
    try:
        typer.echo(info_report(runs[0]))
    except CaseError as exc:
        _end(exc)


@app.command()
def export(
    run_path: Path = typer.Argument(..., metavar="RUN", help="Run folder or trajectory.h5."),
    form: str = typer.Option(
        "xdmf", "--format", help=f"Output format: {', '.join(EXPORT_FORMATS)}."
    ),
    out: Path | None = typer.Option(
        None, "--out", help="File to write (default: beside the trajectory)."
    ),
) -> None:
    """Write a run for a viewer: xdmf (ParaView: trajectory.xdmf, pointing into the HDF5
    file) or lammps-dump (OVITO: trajectory.dump, oriented ellipsoids)."""
    from edem_cli.errors import CaseError
    from edem_cli.run_export import export_run

    try:
        typer.echo(f"wrote {export_run(run_path, form, out)}")
    except CaseError as exc:
        _end(exc)


@app.command()
def plot(
    run_path: Path = typer.Argument(..., metavar="RUN", help="Run folder or trajectory.h5."),
    out: Path | None = typer.Option(None, "--out", help="Folder for the PNGs (default: RUN)."),
) -> None:
    """PNGs against time: energies, contacts and the largest overlap, and the induced-charge
    solves (with electrostatics)."""
    from edem_cli.errors import CaseError
    from edem_cli.plot import plot_run

    try:
        for path in plot_run(run_path, out):
            typer.echo(f"wrote {path}")
    except CaseError as exc:
        _end(exc)


@app.command()
def render(
    run_path: Path = typer.Argument(..., metavar="RUN", help="Run folder or trajectory.h5."),
    frame: int = typer.Option(-1, "--frame", help="Frame index; negative counts from the end."),
    colour_by: str = typer.Option(
        "speed",
        "--color-by",
        help="speed, height, charge, material, contact_force or angular_speed.",
    ),
    view: str = typer.Option("iso", "--view", help="iso, front, side or top."),
    pixels: int = typer.Option(
        800, "--pixels", min=100, max=8000, help="Pixels across the longer side of the scene."
    ),
    out: Path | None = typer.Option(
        None, "--out", help="PNG file or folder (default: RUN/render_<frame>.png)."
    ),
) -> None:
    """A PNG of one frame: the particles as shaded ellipsoids, from a camera that shows the
    whole system."""
    from edem_cli.errors import CaseError
    from edem_cli.render import render_run

    try:
        typer.echo(f"wrote {render_run(run_path, frame, colour_by, view, out, pixels)}")
    except CaseError as exc:
        _end(exc)


@app.command()
def sweep(
    sweep_file: Path = typer.Argument(..., metavar="SWEEP", help="Sweep file (TOML)."),
    out: Path | None = typer.Option(
        None, "--out", help="Folder of the runs and sweep.csv (default runs/<sweep stem>)."
    ),
    workers: int | None = typer.Option(
        None, "--workers", min=1, help="Runs at once (default: cores / threads per run)."
    ),
    threads_per_run: int = typer.Option(1, "--threads-per-run", help="Numba threads of each run."),
    scheduler: str | None = typer.Option(
        None, "--scheduler", metavar="ADDRESS", help="Run on a Dask cluster (tcp://HOST:PORT)."
    ),
    emit: str | None = typer.Option(
        None, "--emit", help="Write a job-array script instead: slurm or pbs."
    ),
    resume: bool = typer.Option(
        False, "--resume", help="Continue: skip finished runs, resume stopped ones."
    ),
    dry_run: bool = typer.Option(
        False, "--dry-run", help="List the runs and validate every case; run nothing."
    ),
    index: int | None = typer.Option(
        None, "--index", metavar="K", help="Run point K only (a batch array task)."
    ),
    plot: str | None = typer.Option(
        None, "--plot", metavar="COLUMN", help="Figure of a sweep.csv column at the end."
    ),
    plot_against: str | None = typer.Option(
        None, "--plot-against", metavar="KEY", help="The --plot x axis (default: first key)."
    ),
) -> None:
    """Run a parameter sweep: one `edem run` per point of the sweep file, locally, on Dask
    or as a batch array; one row per run in DIR/sweep.csv. Exit 5 if a run failed."""
    from edem_cli.errors import CaseError
    from edem_cli.sweep.command import sweep as sweep_command

    try:
        code = sweep_command(
            sweep_file,
            out,
            workers,
            threads_per_run,
            scheduler,
            emit,
            resume,
            dry_run,
            index,
            (plot, plot_against),
            echo=lambda text: typer.echo(text, err=True),
        )
    except CaseError as exc:
        _end(exc)
    except OSError as exc:
        from edem_cli.errors import OutputError
        from edem_cli.runner import os_reason

        _fail(f"writing the sweep folder failed: {os_reason(exc)}", OutputError.exit_code)
    raise typer.Exit(code)


@app.command("sweep-collect")
def sweep_collect(
    folder: Path = typer.Argument(..., metavar="DIR", help="Sweep folder (holds sweep.csv)."),
    column: list[str] | None = typer.Option(
        None, "--column", metavar="NAME=PATH[:REDUCTION]", help="A trajectory dataset."
    ),
    hook: list[str] | None = typer.Option(
        None, "--hook", metavar="FILE.py:FUNCTION", help="f(run_folder) -> {name: value}."
    ),
    plot: str | None = typer.Option(None, "--plot", metavar="COLUMN", help="Figure of it."),
    plot_against: str | None = typer.Option(
        None, "--plot-against", metavar="KEY", help="The --plot x axis (default: first key)."
    ),
) -> None:
    """Add quantities of every finished run to sweep.csv: a trajectory dataset by dotted
    path (frames.* at the last frame, reduced by mean, max, min, sum, absmax or norm_max),
    or what a Python hook returns."""
    from edem_cli.errors import CaseError
    from edem_cli.sweep.collect import add_columns, swept_keys
    from edem_cli.sweep.figure import plot_sweep
    from edem_cli.sweep.summary import read_summary

    try:
        if column or hook:
            path, names = add_columns(folder, column or [], hook or [])
            typer.echo(f"added {', '.join(names) or 'no columns'} to {path}")
        if plot is not None:
            keys = swept_keys(read_summary(folder)[0])
            typer.echo(f"wrote {plot_sweep(folder, plot, plot_against, keys)}")
    except CaseError as exc:
        _end(exc)


@app.command()
def schema() -> None:
    """Print the JSON schema of the case file (for completion and checks in editors)."""
    from edem_cli.config.schema import case_schema

    typer.echo(case_schema())


def main() -> None:
    """The command line (the console entry point, edem_cli/entry.py, has set the signal
    handlers: Ctrl-C and SIGTERM outside the run's loop exit 130 with one line)."""
    try:
        app()
    except KeyboardInterrupt:
        from edem_cli.errors import Interrupted

        sys.exit(Interrupted.exit_code)
