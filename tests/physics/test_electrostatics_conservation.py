"""Conservation laws and energy consistency of edem_cli.bem.

- An isolated charged system (no external field) feels no net force and no net torque about
  the origin (sum of x_b x F_b + M_b), to round-off: the forces are sums of pairwise Coulomb
  forces along the lines joining charges. In a uniform field the net force is Q_total E.
  Measured (direct backend, 5 bodies and a point charge, ~1750 patches): 5e-16 and 7e-16 of
  the largest term; with a field |sum F - Q E| = 1e-14 of the largest force.
- The force (torque) on a body is minus the gradient of sol.energy with respect to its
  position (orientation), by central finite differences on a fixed patch set (refine=False).
  Measured (GMRES tolerance 1e-10): 2.5e-6 for two charged dielectric spheres; 5.4e-5 (force)
  and 3.0e-4 (torque) for two charged dielectric ellipsoids in a field, kappa_m = 1.5.
"""

import numpy as np
import pytest
from electrostatics_helpers import (
    EPS0,
    MM,
    random_quaternions,
    report,
    separated_ellipsoids,
    solve,
    turned,
)

KM = 1.5


def isolated_case():
    rng = np.random.default_rng(23)
    semi, centres = separated_ellipsoids(6, seed=29)
    semi[5] = 1e-7  # a point charge
    charge = rng.uniform(-1.0, 1.0, 6) * 1e-12
    perm = rng.uniform(2.0, 6.0, 6)
    perm[5] = KM
    return semi, charge, perm, centres, random_quaternions(6, 31)


@pytest.mark.parametrize(
    "field", [np.zeros(3), np.array([2.0e5, -1.0e5, 3.0e5])], ids=["isolated", "uniform-field"]
)
def test_net_force_and_torque_of_a_charged_system(field):
    semi, charge, perm, centres, quats = isolated_case()
    _, sol = solve(
        semi, charge, perm, KM, field, centres, quats, backend="direct", patches_per_unit_sphere=150
    )
    assert sol.report.converged
    force, torque = sol.force, sol.torque
    moment = np.cross(centres, force)
    net_force = np.linalg.norm(force.sum(axis=0) - charge.sum() * field)
    force_scale = np.abs(force).max()
    net_torque = np.linalg.norm((moment + torque).sum(axis=0))
    torque_scale = max(np.abs(moment).max(), np.abs(torque).max())
    report(
        f"net force and torque, field {field}, {sol.patches.count} patches",
        [
            f"|sum F - Q E| / max |F| = {net_force / force_scale:.1e}",
            f"|sum (x x F + M)| / max = {net_torque / torque_scale:.1e}",
        ],
    )
    assert net_force <= 1e-12 * force_scale
    if not field.any():  # (in a field the net torque is p_total x E)
        assert net_torque <= 1e-12 * torque_scale


def _gradient(energy, h):
    """Central differences of energy(k, sign) over k = 0, 1, 2."""
    return np.array([(energy(k, +1) - energy(k, -1)) / (2 * h) for k in range(3)])


def test_force_is_minus_the_energy_gradient_for_two_spheres():
    semi = np.array([[1.0, 1.0, 1.0], [0.8, 0.8, 0.8]]) * MM
    centres = np.array([[0.0, 0.0, 0.0], [2.6, 0.4, -0.3]]) * MM
    solver, sol = solve(
        semi, [2e-12, 1e-12], [3.0, 5.0], 1.0, np.zeros(3), centres, refine=False, tolerance=1e-10
    )
    quats = np.tile([0.0, 0.0, 0.0, 1.0], (2, 1))
    h = 1e-3 * MM

    def energy(k, sign):
        moved = centres.copy()
        moved[1, k] += sign * h
        return solver.solve(moved, quats).energy

    gradient = -_gradient(energy, h)
    error = np.linalg.norm(sol.force[1] - gradient) / np.linalg.norm(sol.force[1])
    report(
        "two dielectric spheres: F vs -dU/dx",
        [f"F = {sol.force[1]}", f"-dU/dx = {gradient}", f"rel {error:.1e}"],
    )
    assert error < 0.02
    # like charges: Coulomb repulsion, reduced (not reversed, at this range) by the
    # attraction of the charges they induce on each other
    u = (centres[1] - centres[0]) / np.linalg.norm(centres[1] - centres[0])
    coulomb = 2e-12 * 1e-12 / (4 * np.pi * EPS0 * np.linalg.norm(centres[1] - centres[0]) ** 2)
    assert 0.5 * coulomb < sol.force[1] @ u < coulomb


def test_force_and_torque_are_minus_the_energy_gradients_for_ellipsoids_in_a_field():
    semi = np.array([[1.2, 1.0, 0.7], [1.0, 0.8, 0.6]]) * MM
    centres = np.array([[0.0, 0.0, 0.0], [2.8, 0.5, 0.2]]) * MM
    quats = random_quaternions(2, 3)
    field = np.array([1.0e5, 2.0e5, -1.0e5])
    solver, sol = solve(
        semi,
        [1e-12, -0.5e-12],
        [3.0, 5.0],
        KM,
        field,
        centres,
        quats,
        patches_per_unit_sphere=400,
        refine=False,
        tolerance=1e-10,
    )
    h, angle = 1e-3 * MM, 1e-4

    def energy_moved(k, sign):
        moved = centres.copy()
        moved[1, k] += sign * h
        return solver.solve(moved, quats).energy

    def energy_turned(k, sign):
        q = quats.copy()
        q[1] = turned(quats[1], sign * angle * np.eye(3)[k])
        return solver.solve(centres, q).energy

    force = -_gradient(energy_moved, h)
    torque = -_gradient(energy_turned, angle)
    errors = (
        np.linalg.norm(sol.force[1] - force) / np.linalg.norm(force),
        np.linalg.norm(sol.torque[1] - torque) / np.linalg.norm(torque),
    )
    report(
        "two dielectric ellipsoids in a field",
        [
            f"F = {sol.force[1]}",
            f"-dU/dx = {force}",
            f"M = {sol.torque[1]}",
            f"-dU/dtheta = {torque}",
            "rel: force {:.1e}, torque {:.1e}".format(*errors),
        ],
    )
    assert errors[0] < 0.02
    assert errors[1] < 0.03
