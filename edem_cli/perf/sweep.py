"""Sweep benchmark: what a run costs inside `edem sweep`, and the throughput of a sweep.

    python -m edem_cli.perf.sweep                    # 64 runs, 1 and 2 workers, 3 repeats
    python -m edem_cli.perf.sweep --runs 16 --repeats 1

Measured:
  0. once, a run of the benchmark case with an empty numba cache (NUMBA_CACHE_DIR in the
     scratch folder): what the first run after an install pays to compile the kernels, which
     every later process, a sweep's run processes included, loads from the cache instead;
then with that cache warm:
  1. start-up: `python -c "import edem_cli"` and the wall time of `edem run` of a two-particle
     case with 0 steps (imports, kernels loaded from the cache, build, step-0 files);
  2. one run of the benchmark case (two spinning ellipsoids colliding above a floor,
     STEPS steps) by `edem run`;
  3. a sweep of `--runs` points of that case (friction varied) with 1 and with 2 workers:
     wall time, runs per second, and the overhead per run over the case's own stepping.
Medians of `--repeats` repeats, in alternating order. The machine is shared: compare figures
of one invocation.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from edem_cli.perf.host import describe_host

STEPS = 2000
CASE = """name = "bench"
[time]
dt = 1.5e-6
steps = {steps}
output_every = 500
[field]
gravity = [0.0, 0.0, -9.81]
[contact]
restitution = 0.5
friction = 0.3
[[material]]
name = "glass"
density = 2500.0
youngs_modulus = 1e7
poisson_ratio = 0.25
[[wall]]
point = [0.0, 0.0, -0.75e-3]
normal = [0.0, 0.0, 1.0]
material = "glass"
[[particle]]
material = "glass"
semi_axes = [1.0e-3, 0.6e-3, 0.4e-3]
position = [-1.05e-3, 0.0, 0.1e-3]
velocity = [0.5, 0.05, 0.0]
angular_velocity = [20.0, -10.0, 30.0]
[[particle]]
material = "glass"
semi_axes = [0.9e-3, 0.7e-3, 0.5e-3]
position = [1.05e-3, 0.0, -0.1e-3]
velocity = [-0.5, -0.05, 0.0]
"""


def _timed(command: list[str], cwd: Path, env: dict | None = None) -> float:
    started = time.perf_counter()
    subprocess.run(command, cwd=cwd, check=True, capture_output=True, env=env)
    return time.perf_counter() - started


def _edem(*args: str) -> list[str]:
    return [sys.executable, "-m", "edem_cli", *args]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"edem sweep benchmark on {describe_host()}")
    with tempfile.TemporaryDirectory() as scratch:
        root = Path(scratch)
        (root / "case.toml").write_text(CASE.format(steps=STEPS), encoding="utf-8")
        (root / "empty.toml").write_text(CASE.format(steps=0), encoding="utf-8")
        frictions = [round(0.01 * (i + 1), 4) for i in range(args.runs)]
        (root / "s.toml").write_text(
            f'case = "case.toml"\n[grid]\n"contact.friction" = {frictions}\n', encoding="utf-8"
        )
        cache = dict(os.environ, NUMBA_CACHE_DIR=str(root / "numba-cache"))
        cold = _timed(_edem("run", "case.toml", "--out", "cold"), root, cache)
        times: dict[str, list[float]] = {}
        for repeat in range(args.repeats):
            order = ["import", "start", "run", "sweep1", "sweep2"]
            for name in order if repeat % 2 == 0 else order[::-1]:
                tag = f"{name}-{repeat}"
                command = {
                    "import": [sys.executable, "-c", "import edem_cli.runner"],
                    "start": _edem("run", "empty.toml", "--out", f"e-{tag}"),
                    "run": _edem("run", "case.toml", "--out", f"r-{tag}"),
                    "sweep1": _edem("sweep", "s.toml", "--workers", "1", "--out", f"s-{tag}"),
                    "sweep2": _edem("sweep", "s.toml", "--workers", "2", "--out", f"s-{tag}"),
                }[name]
                times.setdefault(name, []).append(_timed(command, root, cache))
    median = {name: statistics.median(values) for name, values in times.items()}
    run = median["run"]
    print(f"  edem run, {STEPS} steps, cold cache {cold:.2f} s (compiles the kernels)")
    print(f"  import edem_cli.runner           {median['import']:.2f} s")
    print(f"  edem run, 0 steps (start-up)     {median['start']:.2f} s")
    print(f"  edem run, {STEPS} steps            {run:.2f} s")
    for workers in (1, 2):
        wall = median[f"sweep{workers}"]
        per_run = wall * workers / args.runs
        print(
            f"  sweep of {args.runs} runs, {workers} worker{'s' if workers > 1 else ' '}    "
            f"{wall:.1f} s, {args.runs / wall:.2f} runs/s, {per_run:.2f} s per run per worker "
            f"({per_run - run:+.2f} s over a lone edem run)"
        )
    print(f"  (medians of {args.repeats} repeats)")


if __name__ == "__main__":
    main()
