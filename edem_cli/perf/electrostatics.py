"""Electrostatic-stage timings: time per solve (mesh build excluded), GMRES iterations, memory.

    python -m edem_cli.perf.electrostatics                  # cases 1, 2 and 3
    python -m edem_cli.perf.electrostatics --cases 1 --repeats 9
    python -m edem_cli.perf.electrostatics --cases 2 --backends proxy,fmm
    python -m edem_cli.perf.electrostatics --cases 4 --repeats 3

Cases 1-3: relative permittivity 2.5 in vacuum, 956 patches per sphere, tolerance 1e-6 (the
figures of record were taken so; the case-file default is 1e-4):
  1. one sphere (R = 1 mm, 956 patches) with a point charge at d/R = 0.5 and 2 from its
     surface; the charge moves by 1e-4 R per step (warm start), `repeats` steps;
  2. 100 charged ellipsoids of semi-axes (1.0, 0.5, 0.5) mm (1594 patches each, M = 159,400)
     at random orientations and non-overlapping random positions, volume fraction 0.02, in
     a field of 1e5 V/m: a cold solve (zero initial guess) and warm solves after every body
     moved by 1e-3 of its size;
  3. the same arrangement at 32, 63, 94 and 126 bodies (M = 51k to 201k) at the same number
     density: warm time against M;
  4. (--cases 4) 64 dielectric spheres (R = 0.5 mm, kappa_p = 5, charges uniform in +-5 pC,
     no field), each placed at a surface gap of 0.1 to 1 R from another, none touching, at
     the default settings: cold and warm solve times, and the largest force error against a
     reference at 2500 patches per sphere and tolerance 1e-8 (relative to the largest
     force). The case that LAMMPS's fix polarize/bem/gmres was timed on.
Each figure is the median of `repeats` solves; the machine is shared, so compare figures from
one invocation. Peak memory is the process's maximum resident set size.
"""

from __future__ import annotations

import argparse
import os
import statistics

import numpy as np

from edem_cli.bem.induced_charge import TOLERANCE, InducedCharge
from edem_cli.kernels.quaternion import from_euler
from edem_cli.perf.host import describe_host, peak_memory_gb

SIZE = np.array([1e-3, 5e-4, 5e-4])
CASE_TOLERANCE = 1e-6
"""GMRES tolerance of cases 1-3 (case 4 takes the default)."""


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
            semi,
            np.array([0.0, charge]),
            np.array([2.5, 1.0]),
            1.0,
            np.zeros(3),
            tolerance=CASE_TOLERANCE,
            backend="direct",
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
        tolerance=CASE_TOLERANCE,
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
            f"{it:g}, max {worst}); peak memory {peak_memory_gb():.2f} GB"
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


def spheres_with_gaps(count: int, radius: float, seed: int = 9) -> np.ndarray:
    """Centres (count, 3) m of spheres placed one by one, each at a surface gap of 0.1 to 1
    radius from a random earlier one and at least 0.1 radius from all."""
    rng = np.random.default_rng(seed)
    centre = np.zeros((1, 3))
    while centre.shape[0] < count:
        direction = rng.standard_normal(3)
        gap = rng.uniform(0.1, 1.0) * radius
        trial = centre[rng.integers(centre.shape[0])] + (2 * radius + gap) * direction / (
            np.linalg.norm(direction)
        )
        if np.min(np.linalg.norm(centre - trial, axis=1)) >= 2.1 * radius:
            centre = np.vstack((centre, trial))
    return centre


def case_lammps(repeats: int) -> None:
    """Case 4 of the module docstring."""
    count, radius = 64, 5e-4
    rng = np.random.default_rng(10)
    centre = spheres_with_gaps(count, radius)
    charge = rng.uniform(-5e-12, 5e-12, count)
    quaternion = np.tile([0.0, 0.0, 0.0, 1.0], (count, 1))
    semi = np.full((count, 3), radius)
    results = {}
    for label, patches, tolerance in (("default", 956, TOLERANCE), ("reference", 2500, 1e-8)):
        solver = InducedCharge(
            semi, charge, np.full(count, 5.0), 1.0, np.zeros(3), patches, tolerance
        )
        cold = solver.solve(centre, quaternion)
        results[label] = cold
        if label == "default":
            t, it, _ = _median_solves(solver, centre, quaternion, repeats, 1e-4 * radius, rng)
            print(
                f"  4. 64 spheres, gaps 0.1-1 R: {cold.patches.count} patches, cold "
                f"{cold.seconds:.2f} s ({cold.report.iterations} iterations), warm {t:.2f} s "
                f"({it:g} iterations, median of {repeats}); peak memory {peak_memory_gb():.2f} GB"
            )
    force, reference = results["default"].force, results["reference"].force
    error = (
        np.linalg.norm(force - reference, axis=1).max() / np.linalg.norm(reference, axis=1).max()
    )
    print(f"     force error against {results['reference'].patches.count} patches: {error:.2%}")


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
    if "4" in cases:
        case_lammps(args.repeats)


if __name__ == "__main__":
    main()
