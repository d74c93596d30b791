"""Benchmark "dem": the eight particle-impact tests of Chung & Ooi (Granular Matter 13, 2011,
643-656) run through edem's builder and stepper at dt = "auto" (docs/physics.md section 7.4).

    1  elastic normal impact of two equal spheres          Hertz theory
    2  elastic normal impact of a sphere on a rigid plane   Hertz theory
    3  normal impacts, restitution 0.05 to 1                the configured restitution
    4  oblique impacts at 5-85 degrees, constant |v|        Coulomb and microslip theory
    5  constant v_n, tangential speeds                      Coulomb and microslip theory
    6  spinning sphere on a rigid plane                     Coulomb theory
    7  two equal spinning spheres, counter- and co-rotating no slip / Coulomb theory
    8  spinning sphere on a fixed sphere 5 times larger     Coulomb theory

Grading (TOLERANCE = 0.5%): tests 1 and 2, the largest overlap and force, the contact
duration and the restitution relative to Hertz theory, and the force history's largest
deviation from the integrated Hertz impact over F_max; test 3, |e_realised / e - 1|;
tests 4-8, where the incident slip is 10% or more above rigid-body theory's threshold of
sliding throughout, the changes of tangential velocity, spin and contact-point velocity
relative to Coulomb theory's (spin and contact velocity less the lever allowance, see
dem_tests._oblique_point); test 7 counter-rotating, any change at all over mu (1 + e) v.
Below the sliding threshold tangential compliance decides, rigid-body theory does not
apply, and the elastic microslip theory (tests 4 and 5) is shown but not graded: edem's
tangential spring has no microslip (docs/physics.md section 4.3).
"""

from __future__ import annotations

import time
from pathlib import Path

from edem_cli.validation import dem_figures, dem_tests
from edem_cli.validation.common import Result, write_csv

TOLERANCE = 0.005


def _scalars(point: dict) -> dict:
    return {k: v for k, v in point.items() if k != "series"}


def _write_points(out: Path, test: int, points: list[dict]) -> str:
    rows = [_scalars(p) for p in points]
    header = list(dict.fromkeys(k for row in rows for k in row))
    return write_csv(
        out / f"dem_test{test}.csv", header, [[row.get(k) for k in header] for row in rows]
    )


def run(out: Path, quick: bool = False) -> Result:
    start = time.perf_counter()
    tests = {
        1: dem_tests.normal_impact(1, quick),
        2: dem_tests.normal_impact(2, quick),
        3: dem_tests.restitution_sweep(quick),
        4: dem_tests.incident_angle_sweep(quick),
        5: dem_tests.tangential_speed_sweep(quick),
        6: dem_tests.spin_sweep(6, quick),
        7: dem_tests.sphere_pair_spin_sweep(quick),
        8: dem_tests.spin_sweep(8, quick),
    }
    files = [_write_points(out, n, points) for n, points in tests.items()]
    files += [
        dem_figures.normal_impact(out, 1, tests[1]),
        dem_figures.normal_impact(out, 2, tests[2]),
        dem_figures.restitution(out, tests[3]),
        dem_figures.incident_angle(out, tests[4]),
        dem_figures.tangential_speed(out, tests[5]),
        dem_figures.spin(out, 6, tests[6]),
        dem_figures.spin(out, 7, tests[7]),
        dem_figures.spin(out, 8, tests[8]),
    ]
    rows = [_scalars(p) for points in tests.values() for p in points if p["graded"]]
    worst = {n: max(p["error"] for p in points if p["graded"]) for n, points in tests.items()}
    max_error = max(worst.values())
    microslip = {
        n: max(abs(p[f"{key}_computed"] - p[f"{key}_microslip"]) for p in tests[n]
               if not p["graded"])
        for n, key in ((4, "e_t"), (5, "recoil"))
        if any(not p["graded"] for p in tests[n])
    }  # fmt: skip
    details = {
        "grading": f"every graded point within {TOLERANCE:g} (see edem_cli/validation/dem.py)",
        "worst_error_by_test": worst,
        "graded_points_by_test": {n: sum(p["graded"] for p in pts) for n, pts in tests.items()},
        "points_by_test": {n: len(pts) for n, pts in tests.items()},
        "ungraded_deviation_from_microslip_theory": microslip,
    }
    headline = (
        f"{len(rows)} graded points in 8 tests within {100 * max_error:.2g}% "
        f"(worst: test {max(worst, key=worst.get)})"
    )
    return Result(
        "dem", "DEM impact tests of Chung & Ooi (2011)", max_error <= TOLERANCE, TOLERANCE,
        max_error, rows, headline, details, files, time.perf_counter() - start,
    )  # fmt: skip
