"""Electrostatic-stage timings: time per solve (mesh build excluded), GMRES iterations, memory.

    python -m edem_cli.perf.electrostatics                  # cases 1, 2 and 3
    python -m edem_cli.perf.electrostatics --cases 1 --repeats 9
    python -m edem_cli.perf.electrostatics --cases 2 --backends proxy,fmm

Cases (relative permittivity 2.5 in vacuum, 956 patches per sphere, tolerance 1e-6):
  1. one sphere (R = 1 mm, 956 patches) with a point charge at d/R = 0.5 and 2 from its
     surface; the charge moves by 1e-4 R per step (warm start), `repeats` steps;
  2. 100 charged ellipsoids of semi-axes (1.0, 0.5, 0.5) mm (1594 patches each, M = 159,400)
     at random orientations and non-overlapping random positions, volume fraction 0.02, in
     a field of 1e5 V/m: a cold solve (zero initial guess) and warm solves after every body
     moved by 1e-3 of its size;
  3. the same arrangement at 32, 63, 94 and 126 bodies (M = 51k to 201k) at the same number
     density: warm time against M.
Each figure is the median of `repeats` solves; the machine is shared, so compare figures from
one invocation. Peak memory is the process's maximum resident set size.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics

import numpy as np

from edem_cli.bem.induced_charge import InducedCharge
from edem_cli.kernels.quaternion import from_euler
from edem_cli.perf.host import describe_host

SIZE = np.array([1e-3, 5e-4, 5e-4])


def _peak_gb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6


def _median_solves(
    solver: InducedCharge, position, quaternion, repeats: int, step: float, rng
) -> tuple[float, float, float]:
    """Median time (s), median and max GMRES iterations of `repeats` warm solves, moving
    every particle by `step` (m) in a random direction before each."""
    times, iterations = [], []
    for _ in range(repeats):
        position = position + step * rng.standard_normal(position.shape)
        solution = solver.solve(position, quaternion)
        times.append(solution.seconds)
        iterations.append(solution.report.iterations)
    return statistics.median(times), statistics.median(iterations), max(iterations)


def case_point_charge(repeats: int) -> None:
    radius, charge = 1e-3, 1e-12
    rng = np.random.default_rng(1)
    for gap in (0.5, 2.0):
        semi = np.array([[radius] * 3, [1e-9] * 3])
        position = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, radius * (1.0 + gap)]])
        quaternion = np.tile([0.0, 0.0, 0.0, 1.0], (2, 1))
        solver = InducedCharge(
            semi, np.array([0.0, charge]), np.array([2.5, 1.0]), 1.0, np.zeros(3), backend="direct"
        )
        first = solver.solve(position, quaternion)
        t, it, worst = _median_solves(solver, position, quaternion, repeats, 1e-4 * radius, rng)
        print(
            f"  1. d/R = {gap:<4}: {first.patches.count} patches, {t * 1e3:7.2f} ms per step "
            f"(median of {repeats}), GMRES iterations median {it:g}, max {worst}"
        )


def dilute_ellipsoids(count: int, volume_fraction: float, seed: int = 3):
    """Positions (count, 3) m without overlapping bounding spheres and random orientations,
    in a cube sized for the volume fraction of the ellipsoids."""
    rng = np.random.default_rng(seed)
    volume = 4.0 / 3.0 * np.pi * np.prod(SIZE)
    side = (count * volume / volume_fraction) ** (1.0 / 3.0)
    reach = 2.0 * SIZE.max() * 1.05
    position = np.empty((0, 3))
    while position.shape[0] < count:
        trial = rng.uniform(0.0, side, 3)
        if position.shape[0] == 0 or np.min(np.linalg.norm(position - trial, axis=1)) > reach:
            position = np.vstack((position, trial))
    quaternion = np.array([from_euler(*rng.uniform(0.0, 2.0 * np.pi, 3)) for _ in range(count)])
    return position, quaternion


def _many_bodies(count: int, backend: str, repeats: int, cold: bool) -> tuple:
    rng = np.random.default_rng(5)
    position, quaternion = dilute_ellipsoids(count, 0.02)
    charge = rng.uniform(-1.0, 1.0, count) * 1e-12
    solver = InducedCharge(
        np.tile(SIZE, (count, 1)),
        charge,
        np.full(count, 2.5),
        1.0,
        np.array([1e5, 0.0, 0.0]),
        backend=backend,
    )
    cold_solution = solver.solve(position, quaternion)
    warm = _median_solves(solver, position, quaternion, repeats, 1e-3 * SIZE[1], rng)
    return solver.bodies.coarse_count, cold_solution, warm


def case_hundred(backends: list[str], repeats: int) -> None:
    for backend in backends:
        patches, cold, (t, it, worst) = _many_bodies(100, backend, repeats, True)
        print(
            f"  2. {backend:6}: M = {patches}, cold {cold.seconds:6.2f} s "
            f"({cold.report.iterations} iterations), warm {t:6.2f} s (iterations median "
            f"{it:g}, max {worst}); peak memory {_peak_gb():.2f} GB"
        )


def case_scaling(backend: str, repeats: int) -> None:
    previous = None
    for count in (32, 63, 94, 126):
        patches, _, (t, it, _) = _many_bodies(count, backend, repeats, False)
        ratio = (
            ""
            if previous is None
            else f", x{t / previous[1]:.2f} for x{patches / previous[0]:.2f} M"
        )
        print(
            f"  3. {backend:6}: {count:4} bodies, M = {patches:6}: warm {t:6.2f} s "
            f"({it:g} iterations){ratio}"
        )
        previous = (patches, t)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cases", default="1,2,3")
    parser.add_argument("--backends", default="proxy", help="for case 2: proxy,fmm,direct")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(
        f"edem electrostatics benchmark on {describe_host()}, numba threads "
        f"{os.environ.get('NUMBA_NUM_THREADS', 'default')}"
    )
    cases = args.cases.split(",")
    if "1" in cases:
        case_point_charge(max(args.repeats, 5) * 4)
    if "2" in cases:
        case_hundred(args.backends.split(","), args.repeats)
    if "3" in cases:
        case_scaling("proxy", args.repeats)


if __name__ == "__main__":
    main()
