"""Benchmark A.2 (docs/physics.md section 7): the torque on a neutral dielectric prolate spheroid
(a, 1, 1) mm in a uniform field E0 (1, 1, 1), kappa_p = 2.5, kappa_m = 1, at the default
resolution (the Table 1 patch counts), against Jones' closed form
(edem_cli.validation.references.ellipsoid_torque, checked in tests/unit/test_references.py
against docs/physics.md's tabulated values).

Measured (pytest -s): |M - M_ref| / |M_ref| = 5.07e-3 (a = 2, 1594 patches), 5.65e-3 (3, 2230),
5.94e-3 (4, 2868), 6.52e-3 (5, 3506), 6.66e-3 (6, 4142), 7.13e-3 (7, 4780), 7.34e-3 (8, 5418);
identical for kappa_m = 2, kappa_p = 5 and for a turned body. The patch counts are within 2% of
Table 1. The set-up (inverting the body's own block) grows as P^3: a = 2, 3, 4 take about 1,
2.5 and 4 s; a = 5, 6, 7, 8 take 7, 11, 15 and 22 s (on a loaded 2-core machine): slow.
"""

import numpy as np
import pytest
from electrostatics_helpers import MM, passive_matrix, random_quaternions, report, solve

from edem_cli.validation import references as ref

E0 = 1.0e5
FIELD = E0 * np.ones(3)
TABLE_1 = {1: 956, 2: 1564, 3: 2204, 4: 2812, 5: 3516, 6: 4092, 7: 4732, 8: 5340}
"""Patch counts of the draft's Table 1 (docs/physics.md section 6)."""


def check_torque(a, km, kp, quaternion=None):
    """Solve spheroid (a, 1, 1) mm with the given orientation in FIELD (inertial); return the
    relative torque error against the closed form evaluated in the particle frame."""
    semi = np.array([a, 1.0, 1.0]) * MM
    q = np.array([0.0, 0.0, 0.0, 1.0]) if quaternion is None else quaternion
    rot = passive_matrix(q)
    field = rot.T @ FIELD  # inertial field whose particle-frame components are E0 (1, 1, 1)
    _, sol = solve(semi, [0.0], [kp], km, field, [0.0, 0.0, 0.0], q)
    expected = rot.T @ ref.ellipsoid_torque(semi, kp, km, rot @ field)
    error = np.linalg.norm(sol.torque[0] - expected) / np.linalg.norm(expected)
    count = sol.patches.count
    report(
        f"A.2 a = {a}, kappa_m = {km}, kappa_p = {kp}, {count} patches (Table 1: {TABLE_1[a]})",
        [
            f"M = {sol.torque[0]}",
            f"M_ref = {expected}",
            f"|M - M_ref| / |M_ref| = {error:.3e}",
            f"{sol.seconds:.2f} s solve",
        ],
    )
    assert sol.report.converged
    assert abs(count / TABLE_1[a] - 1) < 0.03, "patch count far from Table 1"
    # a neutral body in a uniform field: no force
    assert np.linalg.norm(sol.force[0]) < 1e-9 * np.linalg.norm(expected) / (a * MM)
    return error


@pytest.mark.parametrize("a", [2, 3, 4])
def test_torque_on_a_spheroid_matches_jones(a):
    assert check_torque(a, 1.0, 2.5) < 0.01


@pytest.mark.slow
@pytest.mark.parametrize("a", [5, 6, 7, 8])
def test_torque_on_a_long_spheroid_matches_jones(a):
    assert check_torque(a, 1.0, 2.5) < 0.01


@pytest.mark.parametrize("a", [2, pytest.param(4, marks=pytest.mark.slow)])
def test_torque_with_a_denser_medium(a):
    assert check_torque(a, 2.0, 5.0) < 0.01


def test_torque_of_a_turned_spheroid_turns_with_it():
    q = random_quaternions(1, 5)[0]
    assert check_torque(2, 1.0, 2.5, q) < 0.01


def test_a_sphere_feels_no_torque():
    _, sol = solve(
        np.ones(3) * MM, [0.0], [2.5], 1.0, FIELD, [0.0, 0.0, 0.0], random_quaternions(1, 6)
    )
    # scale: what a = 2 feels, 2.2 eps0 E0^2 mm^3
    scale = 2.2 * 8.85e-12 * E0**2 * MM**3
    report(
        "A.2 a = 1", [f"|M| = {np.linalg.norm(sol.torque[0]):.2e} N m (a = 2 feels {scale:.2e})"]
    )
    assert np.linalg.norm(sol.torque[0]) < 1e-3 * scale
