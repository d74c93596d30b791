"""bem/resolve.py pieces against closed forms: gaps of spheres, turned angles, the limit."""

from __future__ import annotations

import numpy as np

from edem_cli.bem.resolve import FIRST_LIMIT, ResolveRule, nearest_gaps, turned_angle
from edem_cli.kernels.quaternion import from_euler


def test_nearest_gaps_of_spheres_are_centre_distance_minus_radii():
    rng = np.random.default_rng(4)
    radius = rng.uniform(0.5, 1.0, 12)
    position = rng.uniform(0.0, 6.0, (12, 3))
    quaternion = np.tile([0.0, 0.0, 0.0, 1.0], (12, 1))
    gap = nearest_gaps(position, quaternion, np.repeat(radius[:, None], 3, axis=1), radius)
    distance = np.linalg.norm(position[:, None] - position[None], axis=2)
    brute = distance - radius[:, None] - radius[None, :]
    np.fill_diagonal(brute, np.inf)
    # exact where bounding spheres overlap, a lower bound (here exact: spheres) elsewhere
    np.testing.assert_allclose(gap, brute.min(axis=1), rtol=1e-7, atol=1e-9)


def test_turned_angle_is_the_rotation_angle():
    reference = np.array([from_euler(0.3, 0.2, -0.1)])
    for angle in (0.0, 1e-3, 0.5, 2.0):
        # a turn about the z axis composed with the reference
        turn = np.array([0.0, 0.0, np.sin(angle / 2), np.cos(angle / 2)])
        x1, y1, z1, w1 = turn
        x2, y2, z2, w2 = reference[0]
        product = np.array(
            [
                w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
                w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            ]
        )
        np.testing.assert_allclose(turned_angle(product[None], reference), angle, atol=1e-7)
        np.testing.assert_allclose(turned_angle(-product[None], reference), angle, atol=1e-7)


def test_the_limit_follows_the_measured_change_and_events_reset_it():
    semi = np.full((2, 3), 1.0)
    rule = ResolveRule(0.01, np.array([0, 1]), semi, 1e-3)
    position = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
    quaternion = np.tile([0.0, 0.0, 0.0, 1.0], (2, 1))
    force = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    zero = np.zeros((2, 3))
    assert rule.due(position, quaternion)  # never solved
    rule.solved(position, quaternion, (zero, zero), (force, zero))
    assert not rule.due(position, quaternion)  # at rest: never again
    # L = min(gap + 0.1 s, R) = 1: a move of 0.1 is motion 0.1
    moved = position + np.array([[0.1, 0.0, 0.0], [0.0, 0.0, 0.0]])
    assert rule.due(moved, quaternion)
    rule.solved(moved, quaternion, (force, zero), (force * 1.02, zero))  # e = 0.02 / 1.02
    np.testing.assert_allclose(rule.limit, 0.1 * 0.5 * 0.01 * 1.02 / 0.02)  # m SAFETY tol / e
    # two bodies in contact (gap below g_min) that part: an event resets the limit
    touching = np.array([[0.0, 0.0, 0.0], [2.0 - 1e-4, 0.0, 0.0]])
    rule.solved(touching, quaternion, (force, zero), (force, zero))
    apart = touching + np.array([[0.0, 0.0, 0.0], [2e-3, 0.0, 0.0]])
    assert rule.contact_event(apart) and rule.due(apart, quaternion)
    rule.solved(apart, quaternion, (force, zero), (force, zero))
    assert rule.limit == FIRST_LIMIT


def test_a_near_neighbour_outside_the_bounding_sphere_counts_for_an_ellipsoid():
    """Two 3:1 prolates side by side (bounding spheres overlap, true gap 1 s) and a sphere
    0.1 s beyond the first one's tip: the first body's nearest gap is 0.1 s, not 1 s."""
    semi = np.array([[3.0, 1.0, 1.0], [3.0, 1.0, 1.0], [1.0, 1.0, 1.0]])
    position = np.array([[0.0, 0.0, 0.0], [0.0, 3.0, 0.0], [4.1 + 1e-9, 0.0, 0.0]])
    quaternion = np.tile([0.0, 0.0, 0.0, 1.0], (3, 1))
    gap = nearest_gaps(position, quaternion, semi, semi.max(axis=1))
    np.testing.assert_allclose(gap[:2], [0.1, 1.0], atol=1e-6)
