"""Benchmark A.1 (docs/physics.md section 7): a point charge at distance d from the surface of a
neutral dielectric sphere of radius R, against the corrected Legendre series of
edem_cli.validation.references (itself checked against image charges, quadrature and finite
differences in tests/unit/test_references.py), at the default 956 patches with local
refinement, for kappa_m = 1 and 2 (kt = 2.5), and for a sphere less polarisable than the
medium (kt = 0.4: repulsion).

Measured (pytest -s), patch counts with local refinement 1568, 1430, 1070, 956, 956:
  d/R              0.1      0.2      0.5      1        2
  kt = 2.5  dU/U  -9.4e-4  -3.7e-3  -5.3e-3  -8.5e-4  -9.1e-4   (kappa_m = 1 and 2 alike)
            dF/F  -6.9e-4  -3.2e-3  -5.6e-3  -8.5e-4  -8.8e-4
  kt = 0.4  dU/U  -2.4e-4  -2.7e-3  -3.6e-3  +9.3e-4  +8.9e-4
            dF/F  -1.6e-4  -2.3e-3  -3.9e-3  +9.0e-4  +9.1e-4
sideways force < 6e-4 F; action-reaction |F_sphere + F_charge| / |F_charge| < 1e-15.
"""

import numpy as np
import pytest
from electrostatics_helpers import MM, POINT_RADIUS, random_quaternions, report, solve

from edem_cli.validation import references as ref

R = 1.0 * MM
Q = 1.0e-12
CENTRE = np.array([0.2, -0.3, 0.1]) * MM
DIRECTION = np.array([1.0, 0.3, -0.5]) / np.linalg.norm([1.0, 0.3, -0.5])
DISTANCES = (0.1, 0.2, 0.5, 1.0, 2.0)  # d/R
ENERGY_TOLERANCE = {0.1: 0.03}  # else 0.01
FORCE_TOLERANCE = {0.1: 0.03}  # else 0.02
MEDIA = {  # name: (kappa_m, kappa_p)
    "km=1,kt=2.5": (1.0, 2.5),
    "km=2,kt=2.5": (2.0, 5.0),
    "km=2.5,kt=0.4": (2.5, 1.0),
}


def solve_a1(d_over_r, km, kp, **kw):
    """Sphere at CENTRE (turned), point charge at distance d from its surface along DIRECTION."""
    position = np.array([CENTRE, CENTRE + (R + d_over_r * R) * DIRECTION])
    quaternion = np.vstack([random_quaternions(1, 11), [0.0, 0.0, 0.0, 1.0]])
    return solve(
        [[R] * 3, [POINT_RADIUS] * 3],
        [0.0, Q],
        [kp, km],
        km,
        np.zeros(3),
        position,
        quaternion,
        **kw,
    )[1]


@pytest.fixture(scope="module")
def a1():
    return {(name, x): solve_a1(x, *MEDIA[name]) for name in MEDIA for x in DISTANCES}


@pytest.mark.parametrize("medium", sorted(MEDIA))
def test_energy_and_force_match_the_series(a1, medium):
    km, kp = MEDIA[medium]
    rows, failures = [], []
    for x in DISTANCES:
        sol = a1[medium, x]
        assert sol.report.converged
        u = ref.point_charge_sphere_energy(Q, x * R, R, kp, km)
        f = ref.point_charge_sphere_force(Q, x * R, R, kp, km)
        assert (u < 0 and f < 0) == (kp > km)  # attraction towards a more polarisable body
        du = sol.energy / u - 1
        radial = sol.force[1] @ DIRECTION
        df = radial / f - 1
        sideways = np.linalg.norm(sol.force[1] - radial * DIRECTION) / abs(f)
        rows.append(
            f"d/R = {x:3}: {sol.patches.count:5d} patches  dU/U = {du:+.2e}  "
            f"dF/F = {df:+.2e}  sideways/F = {sideways:.1e}"
        )
        if abs(du) > ENERGY_TOLERANCE.get(x, 0.01):
            failures.append(f"energy at d/R = {x}: {du:+.3e}")
        if abs(df) > FORCE_TOLERANCE.get(x, 0.02):
            failures.append(f"force at d/R = {x}: {df:+.3e}")
        if sideways > 2e-3:
            failures.append(f"force not radial at d/R = {x}: {sideways:.1e}")
    report(f"A.1 {medium}, U0 = q^2/(eps0 kappa_m R)", rows)
    assert not failures, failures


@pytest.mark.parametrize("medium", sorted(MEDIA))
def test_action_reaction_and_no_torque_on_the_sphere(a1, medium):
    for x in DISTANCES:
        sol = a1[medium, x]
        f = np.linalg.norm(sol.force[1])
        assert np.linalg.norm(sol.force[0] + sol.force[1]) <= 1e-10 * f
        # the only torque on the sphere is from a force along the line of centres: ~0
        assert np.linalg.norm(sol.torque[0]) <= 2e-3 * f * R
        assert np.all(sol.torque[1] == 0.0)  # a point charge carries no torque


def test_energy_error_falls_with_the_mesh_far_from_the_sphere():
    """At d/R = 2 no patch is refined. Measured dU/U: -1.6e-3, -9.1e-4, -6.0e-4 at 300, 956
    and 2500 patches. (Closer in, d/R = 0.5, the error depends on how the mesh sits relative to
    the charge: this orientation gives -3.0e-3, -1.2e-3, -3.8e-4 without local refinement but
    -6.4e-3, -5.3e-3, -3.8e-4 with it; the unturned sphere gives -1.1e-4, -6.8e-4, -7.3e-4
    without. Not monotone in general, so not asserted.)"""
    km, kp = MEDIA["km=1,kt=2.5"]
    u = ref.point_charge_sphere_energy(Q, 2 * R, R, kp, km)
    errors = [
        abs(solve_a1(2.0, km, kp, patches_per_unit_sphere=n).energy / u - 1)
        for n in (300, 956, 2500)
    ]
    report("A.1 d/R = 2, mesh refinement", [f"{e:.3e}" for e in errors])
    assert errors[0] > errors[1] > errors[2]
