"""Perram-Wertheim contact function and wall penetration of kernels/overlap.py against
brute-force geometry: point sampling of the intersection of two ellipsoids, and sampling of
an ellipsoid's surface against a plane.

An ellipsoid with semi-axes d = (a, b, c) and passive rotation R about centre x_c is the set
{x : |D^-1 R (x - x_c)| <= 1}; its surface is x_c + R^T D u for unit vectors u. R here comes
from the test's own vector-form matrix, not from the code.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from edem_cli.kernels.overlap import (
    contact_function,
    inverse_shape_matrix,
    overlapping_pairs,
)
from edem_cli.kernels.quaternion import multiply
from edem_cli.kernels.walls import wall_penetration


def skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def passive(q):
    e, eta = np.asarray(q[:3], float), float(q[3])
    return (eta * eta - e @ e) * np.eye(3) + 2.0 * np.outer(e, e) - 2.0 * eta * skew(e)


def random_quaternion(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def inside(points, centre, semi_axes, q):
    """Membership of (M, 3) points in an ellipsoid (brute force)."""
    local = (points - centre) @ passive(q).T / semi_axes
    return np.einsum("ij,ij->i", local, local) <= 1.0


def aabb_half_width(semi_axes, q):
    """Half widths of the axis-aligned bounding box: support function along e_k,
    h_k = |D R e_k| = sqrt(sum_j (d_j R_jk)^2)."""
    r = passive(q)
    return np.sqrt(((semi_axes[:, None] * r) ** 2).sum(axis=0))


def sampled_overlap(rng, semi_a, q_a, semi_b, q_b, r, samples=20000):
    """Ground truth by sampling: draw points uniformly in the intersection of the two
    bounding boxes and report whether any lies inside both ellipsoids (A at the origin)."""
    ha, hb = aabb_half_width(semi_a, q_a), aabb_half_width(semi_b, q_b)
    lo = np.maximum(-ha, r - hb)
    hi = np.minimum(ha, r + hb)
    if np.any(lo >= hi):
        return False
    points = lo + (hi - lo) * rng.random((samples, 3))
    both = inside(points, np.zeros(3), semi_a, q_a) & inside(points, r, semi_b, q_b)
    return bool(both.any())


# ---------------------------------------------------------------------------------------------
# Shape matrix
# ---------------------------------------------------------------------------------------------


def test_inverse_shape_matrix_is_R_T_D2_R():
    rng = np.random.default_rng(0)
    for _ in range(20):
        d = rng.uniform(0.5, 3.0, 3)
        q = random_quaternion(rng)
        r = passive(q)
        np.testing.assert_allclose(inverse_shape_matrix(d, q), r.T @ np.diag(d**2) @ r, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# Spheres: closed form
# ---------------------------------------------------------------------------------------------


@settings(max_examples=150, deadline=None)
@given(
    st.floats(1e-4, 10.0),
    st.floats(1e-4, 10.0),
    st.lists(st.floats(-20.0, 20.0, allow_nan=False), min_size=3, max_size=3),
)
def test_sphere_contact_function_closed_form(ra, rb, r):
    r = np.array(r)
    if np.linalg.norm(r) < 1e-6:
        r = np.array([1e-3, 0.0, 0.0])
    rng = np.random.default_rng(1)
    f = contact_function(
        np.full(3, ra), random_quaternion(rng), np.full(3, rb), random_quaternion(rng), r
    )
    expected = (r @ r) / (ra + rb) ** 2
    assert f == pytest.approx(expected, rel=1e-10)


def test_sphere_touching_threshold():
    one = np.array([0.0, 0.0, 0.0, 1.0])
    d = np.array([1.0, 1.0, 1.0])
    assert contact_function(d, one, 2 * d, one, np.array([2.999, 0.0, 0.0])) < 1.0
    assert contact_function(d, one, 2 * d, one, np.array([3.001, 0.0, 0.0])) > 1.0


def test_aligned_ellipsoids_along_their_axes_closed_form():
    """Two identical aligned ellipsoids displaced along a principal axis touch at a
    separation of twice that semi-axis: F = (s / 2a)^2."""
    one = np.array([0.0, 0.0, 0.0, 1.0])
    d = np.array([3.0, 2.0, 1.0])
    for axis in range(3):
        for s in (0.5, 1.7, 5.0, 9.0):
            r = np.zeros(3)
            r[axis] = s
            assert contact_function(d, one, d, one, r) == pytest.approx(
                (s / (2 * d[axis])) ** 2, rel=1e-10
            )


# ---------------------------------------------------------------------------------------------
# Symmetry and scaling
# ---------------------------------------------------------------------------------------------


def test_contact_function_is_symmetric_under_swap():
    rng = np.random.default_rng(2)
    for _ in range(200):
        da, db = rng.uniform(0.3, 3.0, 3), rng.uniform(0.3, 3.0, 3)
        qa, qb = random_quaternion(rng), random_quaternion(rng)
        r = rng.normal(size=3) * 3
        fab = contact_function(da, qa, db, qb, r)
        fba = contact_function(db, qb, da, qa, -r)
        assert fab == pytest.approx(fba, rel=1e-9)


def test_contact_function_scales_quadratically_with_separation():
    rng = np.random.default_rng(3)
    for _ in range(200):
        da, db = rng.uniform(0.3, 3.0, 3), rng.uniform(0.3, 3.0, 3)
        qa, qb = random_quaternion(rng), random_quaternion(rng)
        r = rng.normal(size=3) * 3
        s = rng.uniform(0.1, 10.0)
        f = contact_function(da, qa, db, qb, r)
        assert contact_function(da, qa, db, qb, s * r) == pytest.approx(s * s * f, rel=1e-9)
        # Scaling both shapes by mu divides F by mu^2 (same centres).
        mu = rng.uniform(0.2, 5.0)
        assert contact_function(mu * da, qa, mu * db, qb, r) == pytest.approx(f / mu**2, rel=1e-9)


def test_contact_function_invariant_under_common_rotation():
    rng = np.random.default_rng(4)
    for _ in range(100):
        da, db = rng.uniform(0.3, 3.0, 3), rng.uniform(0.3, 3.0, 3)
        qa, qb = random_quaternion(rng), random_quaternion(rng)
        r = rng.normal(size=3) * 3
        g = random_quaternion(rng)
        # Rotating the whole scene actively by G: R_new = R_old G^T, r_new = G r with
        # G = passive(g)^T. A passive matrix product R(qa) R(g) corresponds to g * qa.
        gmat = passive(g).T
        qa2, qb2 = multiply(g, qa), multiply(g, qb)
        np.testing.assert_allclose(passive(qa2), passive(qa) @ passive(g), atol=1e-13)
        f = contact_function(da, qa, db, qb, r)
        assert contact_function(da, qa2, db, qb2, gmat @ r) == pytest.approx(f, rel=1e-9)


# ---------------------------------------------------------------------------------------------
# Random ellipsoid pairs against sampling
# ---------------------------------------------------------------------------------------------


def test_contact_function_against_sampled_intersection():
    """At least 300 random pairs, each clearly overlapping (F < 0.9) or clearly separated
    (F > 1.1); overlap by sampling points in the intersection of the bounding boxes."""
    rng = np.random.default_rng(2024)
    checked = overlapping = 0
    mismatches = []
    while checked < 320:
        da, db = rng.uniform(0.4, 2.5, 3), rng.uniform(0.4, 2.5, 3)
        qa, qb = random_quaternion(rng), random_quaternion(rng)
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        r = direction * rng.uniform(0.2, 1.3) * (da.max() + db.max())
        f = contact_function(da, qa, db, qb, r)
        if 0.9 <= f <= 1.1:
            continue
        truth = sampled_overlap(rng, da, qa, db, qb, r)
        if truth != (f < 1.0):
            mismatches.append((f, truth))
        checked += 1
        overlapping += truth
    assert not mismatches, mismatches
    # Both classes are well represented.
    assert 80 < overlapping < 240


def test_contact_function_is_the_squared_touching_scale():
    """PW: scaling both ellipsoids by sqrt(F) about their centres makes them touch. By
    sampling: scaled by 1.03 sqrt(F) they overlap, scaled by 0.97 sqrt(F) they do not."""
    rng = np.random.default_rng(77)
    for _ in range(60):
        da, db = rng.uniform(0.4, 2.5, 3), rng.uniform(0.4, 2.5, 3)
        qa, qb = random_quaternion(rng), random_quaternion(rng)
        r = rng.normal(size=3) * 2
        mu = math.sqrt(contact_function(da, qa, db, qb, r))
        assert sampled_overlap(rng, 1.03 * mu * da, qa, 1.03 * mu * db, qb, r, 50000)
        assert not sampled_overlap(rng, 0.97 * mu * da, qa, 0.97 * mu * db, qb, r, 50000)


def test_overlapping_pairs_mask():
    rng = np.random.default_rng(8)
    semi = rng.uniform(0.5, 1.5, (6, 3))
    quat = np.array([random_quaternion(rng) for _ in range(6)])
    pairs = np.array([[0, 1], [2, 3], [4, 5], [1, 4]])
    seps = rng.normal(size=(4, 3)) * 2
    mask = overlapping_pairs(pairs, seps, semi, quat)
    for p, (i, j) in enumerate(pairs):
        assert mask[p] == (contact_function(semi[i], quat[i], semi[j], quat[j], seps[p]) < 1)


# ---------------------------------------------------------------------------------------------
# Wall penetration
# ---------------------------------------------------------------------------------------------


def surface_points(centre, semi_axes, q, n_theta=301, n_phi=600):
    theta = np.linspace(0.0, math.pi, n_theta)
    phi = np.linspace(0.0, 2 * math.pi, n_phi, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    u = np.stack((np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)), axis=-1)
    u = u.reshape(-1, 3)
    return centre + (u * semi_axes) @ passive(q)  # x = x_c + R^T D u


def test_wall_penetration_against_surface_sampling():
    rng = np.random.default_rng(11)
    n = 12
    semi = rng.uniform(0.5e-3, 3e-3, (n, 3))
    quat = np.array([random_quaternion(rng) for _ in range(n)])
    pos = rng.normal(size=(n, 3)) * 2e-3
    walls = []
    for _ in range(4):
        normal = rng.normal(size=3)
        walls.append((rng.normal(size=3) * 1e-3, normal / np.linalg.norm(normal)))
    depths = [wall_penetration(semi, quat, pos, point, normal) for point, normal in walls]
    for k in range(n):
        pts = surface_points(pos[k], semi[k], quat[k])
        for (point, normal), depth in zip(walls, depths):
            # Deepest surface point on the forbidden side: max of n.(p - x).
            brute = np.max((point - pts) @ normal)
            # The sampled max is a lower bound, within grid resolution of the truth.
            assert depth[k] >= brute - 1e-15
            assert depth[k] - brute < 1e-4 * semi[k].max()
    # Both signs occur (some cross their wall, some do not).
    assert min(d.min() for d in depths) < 0 < max(d.max() for d in depths)


def test_wall_penetration_sign_and_axis_aligned_values():
    one = np.array([[0.0, 0.0, 0.0, 1.0]])
    semi = np.array([[3.0, 2.0, 1.0]])
    floor = np.array([0.0, 0.0, 1.0])
    # Centre 1.5 above the floor: lowest point at z = 0.5 (c = 1), depth -0.5.
    d = wall_penetration(semi, one, np.array([[0.0, 0.0, 1.5]]), np.zeros(3), floor)
    assert d[0] == pytest.approx(-0.5, abs=1e-15)
    # Turned by 90 degrees about x (body y-axis along inertial z): lowest point z = 1.5 - 2.
    a = math.pi / 2
    qx = np.array([[math.sin(a / 2), 0.0, 0.0, math.cos(a / 2)]])
    d = wall_penetration(semi, qx, np.array([[0.0, 0.0, 1.5]]), np.zeros(3), floor)
    assert d[0] == pytest.approx(0.5, abs=1e-14)
