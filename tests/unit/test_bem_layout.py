"""Patch layout: the solution does not depend on the order in which bodies of different shapes
are listed (refinement picks the same patches), and bodies with nothing to mesh are handled."""

import numpy as np
import pytest

from edem_cli.bem.induced_charge import InducedCharge

MICRON = 1e-6


def _solve(order):
    semi = np.array([[2, 1, 1], [1, 1, 1], [1.5, 1, 0.8]], float)[order] * MICRON
    position = np.array([[0, 0, 0], [3.8, 0, 0], [-1.5, 2.8, 0]], float)[order] * MICRON
    quaternion = np.tile([0.0, 0.0, 0.0, 1.0], (3, 1))
    solver = InducedCharge(
        semi,
        np.array([1e-17, -2e-17, 0.0])[order],
        np.array([3.0, 5.0, 2.0])[order],
        1.0,
        np.array([1e5, 0, 0]),
        patches_per_unit_sphere=300,
        backend="direct",
    )
    solution = solver.solve(position, quaternion)
    assert solution.patches.count > solver.bodies.coarse_count  # the close pair is refined
    inverse = np.argsort(order)
    return solution.force[inverse], solution.torque[inverse], solution.energy


@pytest.mark.slow
def test_body_order_does_not_change_the_solution():
    """Shapes sorted differently from the bodies (np.unique orders shapes) must not mix up
    which coarse patches are refined."""
    f0, m0, u0 = _solve(np.array([0, 1, 2]))
    for order in ([1, 0, 2], [2, 1, 0]):
        f, m, u = _solve(np.array(order))
        assert np.abs(f - f0).max() <= 1e-8 * np.abs(f0).max()
        assert np.abs(m - m0).max() <= 1e-8 * np.abs(m0).max()
        assert abs(u - u0) <= 1e-8 * abs(u0)


def test_only_point_charges():
    """Charged spheres of the medium's permittivity: exact Coulomb forces, nothing meshed."""
    semi = np.full((2, 3), 1e-4)
    position = np.array([[0.0, 0, 0], [1e-3, 0, 0]])
    solver = InducedCharge(semi, np.array([1e-12, 2e-12]), np.array([1.0, 1.0]), 1.0, np.zeros(3))
    solution = solver.solve(position, np.tile([0.0, 0.0, 0.0, 1.0], (2, 1)))
    coulomb = 1e-12 * 2e-12 / (4 * np.pi * 8.8541878128e-12 * 1e-6)
    assert solver.bodies.coarse_count == 0
    np.testing.assert_allclose(solution.force[1], [coulomb, 0, 0], rtol=1e-12)
    np.testing.assert_allclose(solution.force.sum(axis=0), 0.0, atol=1e-12 * coulomb)
