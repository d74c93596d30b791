"""Coupled-dynamics benchmark: a settled pile of charged dielectric ellipsoids, through `edem run`.

    python -m edem_cli.perf.coupled                          # 8 and 64 bodies
    python -m edem_cli.perf.coupled --bodies 8 --steps 200 --frames 4

For each body count N:
  1. a pour without electrostatics: N glass ellipsoids (aspect ratio 1 to 3, volume-equivalent
     radius 0.4-0.6 mm, kappa_p = 5) fall a few millimetres into a walled box and settle on
     its floor in contact with their neighbours;
  2. from the settled pile, two coupled runs with charges uniform in +-5 pC, a field of 1e5 V/m
     and gravity, dt = "auto" and every [electrostatics] setting at its default: "rest" (as
     settled) and "agitated" (every body given a random velocity of 0.05 m/s);
  3. for each: the time of the first solve, steps per second of the whole run (set-up and
     first solve included), solves and GMRES iterations (from the run log), the process's
     peak memory so far, and (after both runs, whose peak memory it would set) the error of
     the held electric force at `frames` frames against a reference re-solved at the frame's
     positions with a finer mesh (REFERENCE_PATCHES per unit sphere) and tolerance 1e-8,
     relative to the largest electric force of the frame.
Runs go to a temporary folder (or --keep DIR). The machine is shared: compare figures of one
invocation.
"""

from __future__ import annotations

import argparse
import re
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from edem_cli.bem.induced_charge import InducedCharge
from edem_cli.perf.host import describe_host, peak_memory_gb
from edem_cli.runner import run

REFERENCE_PATCHES = 2500
SPEED = 0.05
"""m/s, the agitation."""
MATERIAL = """
[[material]]
name = "glass"
density = 2500.0
youngs_modulus = 5e6
poisson_ratio = 0.25
permittivity = 5.0
"""


def _walls(half: float) -> str:
    walls = [((0.0, 0.0, 0.0), (0.0, 0.0, 1.0))]
    for axis in (0, 1):
        for sign in (-1.0, 1.0):
            point, normal = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
            point[axis], normal[axis] = sign * half, -sign
            walls.append((tuple(point), tuple(normal)))
    return "".join(
        f'\n[[wall]]\npoint = {list(p)}\nnormal = {list(n)}\nmaterial = "glass"\n' for p, n in walls
    )


MARGIN = 1e-5
"""Between the walls and the region the bodies start in (m)."""


def _half_width(count: int) -> float:
    """Half the box width (m): a pile of a few layers."""
    return max(2.5e-3, 1.6e-3 * (count / 8) ** (1 / 3))


def pour_case(count: int) -> str:
    half = _half_width(count)
    width = 2.0 * (half - MARGIN)
    height = 2e-2 * count / (width * 1e3) ** 2 + 3e-3  # 20 mm^3 of region per body
    return f"""
name = "pour_{count}"
[field]
gravity = [0.0, 0.0, -9.81]
[time]
duration = 0.25
output_every = 100000
checkpoint_every = 1000000
[contact]
restitution = 0.3
friction = 0.5
{MATERIAL}
[[population]]
count = {count}
material = "glass"
region = {{ min = [{-half + MARGIN}, {-half + MARGIN}, {MARGIN}], max = [{half - MARGIN},
           {half - MARGIN}, {height}] }}
radius = {{ distribution = "uniform", min = 4e-4, max = 6e-4 }}
aspect_ratio = {{ distribution = "uniform", min = 1.0, max = 3.0 }}
orientation = "random"
seed = 11
max_attempts = 100000
{_walls(half)}"""


def coupled_case(settled: dict, count: int, steps: int, frames: int, agitated: bool) -> str:
    rng = np.random.default_rng(12)
    charge = rng.uniform(-5e-12, 5e-12, count)
    velocity = np.zeros((count, 3))
    if agitated:
        direction = rng.standard_normal((count, 3))
        velocity = SPEED * direction / np.linalg.norm(direction, axis=1)[:, None]
    particles = "".join(
        f'\n[[particle]]\nmaterial = "glass"\nsemi_axes = {settled["semi_axes"][i].tolist()}\n'
        f"position = {settled['position'][i].tolist()}\n"
        f"orientation = {settled['quaternion'][i].tolist()}\n"
        f"velocity = {velocity[i].tolist()}\ncharge = {float(charge[i])!r}\n"
        for i in range(count)
    )
    return f"""
name = "coupled_{count}"
[field]
gravity = [0.0, 0.0, -9.81]
external = [0.0, 0.0, 1.0e5]
[time]
steps = {steps}
output_every = {max(1, steps // frames)}
checkpoint_every = 1000000
[contact]
restitution = 0.3
friction = 0.5
allow_initial_overlap = true
impact_velocity = {2 * SPEED}
[electrostatics]
enabled = true
{MATERIAL}{particles}{_walls(_half_width(count))}"""


def _final_state(folder: Path) -> dict:
    with h5py.File(folder / "checkpoint.h5", "r") as file:
        return {k: file[f"state/{k}"][()] for k in ("position", "quaternion", "semi_axes")}


def _log_figures(folder: Path) -> tuple[float, int, int]:
    """First-solve seconds, solves and GMRES iterations from the run log."""
    lines = [line for line in (folder / "log.txt").read_text().splitlines() if "solving" in line]
    numbers = [re.search(r"(\d+) solves, (\d+) GMRES iterations.*?([\d.e+-]+) s solving", x)
               for x in lines]  # fmt: skip
    first = float(numbers[0].group(3))
    return first, sum(int(m.group(1)) for m in numbers), sum(int(m.group(2)) for m in numbers)


def force_errors(folder: Path) -> list[float]:
    """Per frame: max |F_held - F_ref| / max |F_ref| (reference: module docstring)."""
    with h5py.File(folder / "trajectory.h5", "r") as file:
        semi = file["particles/semi_axes"][()]
        charge = file["particles/charge"][()]
        position = file["frames/position"][()]
        quaternion = file["frames/quaternion"][()]
        force = file["frames/force_electric"][()]
    solver = InducedCharge(
        semi, charge, np.full(charge.size, 5.0), 1.0, np.array([0.0, 0.0, 1e5]),
        REFERENCE_PATCHES, tolerance=1e-8,
    )  # fmt: skip
    errors = []
    for n in range(position.shape[0]):
        reference = solver.solve(position[n], quaternion[n]).force
        scale = np.linalg.norm(reference, axis=1).max()
        errors.append(float(np.linalg.norm(force[n] - reference, axis=1).max() / scale))
    return errors


def benchmark(count: int, steps: int, frames: int, root: Path, reference: bool) -> None:
    work = root / f"n{count}"
    work.mkdir(parents=True, exist_ok=True)
    (work / "pour.toml").write_text(pour_case(count), encoding="utf-8")
    started = time.perf_counter()
    run(work / "pour.toml", work / "pour", overwrite=True)
    print(f"  N = {count}: pile settled in {time.perf_counter() - started:.0f} s (contact only)")
    settled = _final_state(work / "pour")
    labels = ("rest", "agitated")
    for label in labels:
        case = work / f"{label}.toml"
        agitated = label == "agitated"
        case.write_text(coupled_case(settled, count, steps, frames, agitated), encoding="utf-8")
        started = time.perf_counter()
        run(case, work / label, overwrite=True)
        wall = time.perf_counter() - started
        first, solves, iterations = _log_figures(work / label)
        print(
            f"    {label:8}: first solve {first:7.1f} s; {steps} steps in "
            f"{wall:7.1f} s = {steps / wall:6.2f} steps/s; "
            f"{solves} solves, {iterations} GMRES iterations; "
            f"peak memory so far {peak_memory_gb():.2f} GB",
            flush=True,
        )
    if not reference:
        return
    for label in labels:  # the references last: their finer meshes would set the peak memory
        errors = force_errors(work / label)
        print(f"    {label:8}: force error max {max(errors):.2%} over {len(errors)} frames")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--bodies", default="8,64")
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--frames", type=int, default=4)
    parser.add_argument("--no-reference", action="store_true", help="skip the force errors")
    parser.add_argument("--keep", type=Path, help="write the runs here (else a temp folder)")
    args = parser.parse_args()
    print(f"edem coupled-dynamics benchmark on {describe_host()}")
    with tempfile.TemporaryDirectory() as scratch:
        root = args.keep or Path(scratch)
        for count in (int(c) for c in args.bodies.split(",")):
            benchmark(count, args.steps, args.frames, root, not args.no_reference)


if __name__ == "__main__":
    main()
