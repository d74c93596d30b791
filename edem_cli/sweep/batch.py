"""`edem sweep --emit slurm|pbs`: a job-array script, one array task per run, for a batch
scheduler. Each task runs `edem sweep SWEEP --out DIR --index $TASK_ID`, which runs (or
resumes, or skips when done) that one point and updates DIR/sweep.csv."""

from __future__ import annotations

import os
import shlex
import sys
from pathlib import Path

from edem_cli.io.atomic import write_atomically
from edem_cli.sweep.spec import Sweep

SCHEDULERS = {
    "slurm": ("#SBATCH", "SLURM_ARRAY_TASK_ID"),
    "pbs": ("#PBS", "PBS_ARRAY_INDEX"),
}
"""Directive prefix and the array-index variable of each batch scheduler."""


def _directives(kind: str, sweep: Sweep, out: Path, threads: int) -> list[str]:
    last = len(sweep.points) - 1
    logs = out / ".sweep" / "logs"
    if kind == "slurm":
        return [
            f"--job-name=edem-{sweep.stem}",
            f"--array=0-{last}",
            "--ntasks=1",
            f"--cpus-per-task={threads}",
            f"--output={logs}/slurm-%A_%a.out",
        ]
    return [
        f"-N edem-{sweep.stem}"[:18],
        f"-J 0-{last}",
        f"-l select=1:ncpus={threads}",
        f"-o {logs}/",
        "-j oe",
    ]


def emit(kind: str, sweep: Sweep, out: Path, threads: int) -> Path:
    """Write DIR/sweep.<kind> and return its path. Paths in it are absolute: a batch job
    starts in another directory."""
    prefix, variable = SCHEDULERS[kind]
    out = out.resolve()
    (out / ".sweep" / "logs").mkdir(parents=True, exist_ok=True)
    lines = ["#!/bin/bash", f"# edem sweep {sweep.path.name}: {len(sweep.points)} runs"]
    lines += [f"{prefix} {d}" for d in _directives(kind, sweep, out, threads)]
    lines += [f"{prefix} {option}" for option in sweep.batch_options]
    command = [sys.executable, "-m", "edem_cli", "sweep", str(sweep.path), "--out", str(out)]
    command += ["--threads-per-run", str(threads)]
    lines += [
        "set -euo pipefail",
        f"cd {shlex.quote(os.getcwd())}",
        f"export NUMBA_NUM_THREADS={threads}",
        f'exec {shlex.join(command)} --index "${variable}"',
        "",
    ]
    path = out / f"sweep.{kind}"
    write_atomically(path, lambda temporary: temporary.write_text("\n".join(lines), "utf-8"))
    path.chmod(0o755)
    return path
