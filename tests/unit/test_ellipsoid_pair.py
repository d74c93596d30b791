"""Narrow phase against independent references: dense sampling, brute-force minimisation."""

import numpy as np
import pytest
from numba import njit

from edem_cli.kernels.ellipsoid_pair import (
    OVERLAPPING,
    PATHOLOGICAL,
    SEPARATED,
    _scaled_quadric,
    _scaled_quadric_spheroid,
    deepest_point,
    mean_curvature,
    pair_contact,
    symmetry_axis,
)
from edem_cli.kernels.overlap import contact_function
from edem_cli.kernels.quaternion import rotation_matrix, rotation_rows


def _random_quaternion(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def _spheroid(rng, s):
    """s with one semi-axis made equal to another (a random pair): a spheroid whose
    symmetry axis is any of the three."""
    s = s.copy()
    copy_from, copy_to = rng.permutation(3)[:2]
    s[copy_to] = s[copy_from]
    return s


def _random_pair(rng, reach, near_touching=None, spheroids=False):
    """Random semi-axes in [0.3, 1.5], orientations and a centre offset d along a random
    direction at a fraction `reach` (lo, hi) of the sum of the largest semi-axes; with
    near_touching (lo, hi), d is then moved to touching (Perram-Wertheim contact function)
    and off it by a random relative amount in that range, inwards or outwards. With
    `spheroids`, both bodies are spheroids (the narrow phase's cheaper quadric)."""
    s1, s2 = rng.uniform(0.3, 1.5, 3), rng.uniform(0.3, 1.5, 3)
    if spheroids:
        s1, s2 = _spheroid(rng, s1), _spheroid(rng, s2)
    q1, q2 = _random_quaternion(rng), _random_quaternion(rng)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    d = direction * rng.uniform(*reach) * (s1.max() + s2.max())
    if near_touching is not None:
        d = d / np.sqrt(contact_function(s1, q1, s2, q2, d))
        d *= 1.0 + rng.choice([-1.0, 1.0]) * rng.uniform(*near_touching)
    return s1, q1, s2, q2, d


@njit(cache=True)
def _p2_on_surface(s1, r1, s2, r2, d, theta, phi):
    """P2 at the surface point (theta, phi) of ellipsoid 1; r1, r2 passive rotations."""
    p0 = s1[0] * np.sin(theta) * np.cos(phi)
    p1 = s1[1] * np.sin(theta) * np.sin(phi)
    p2 = s1[2] * np.cos(theta)
    value = -1.0
    for k in range(3):
        y = 0.0
        for m in range(3):
            x = r1[0, m] * p0 + r1[1, m] * p1 + r1[2, m] * p2 - d[m]
            y += r2[k, m] * x
        value += (y / s2[k]) ** 2
    return value


@njit(cache=True)
def _min_p2_on_surface(s1, r1, s2, r2, d, n_theta, n_phi, levels):
    """Smallest P2 over ellipsoid 1's surface by dense sampling: a (theta, phi) grid, then
    `levels` rounds of a 21 x 21 grid around the best sample, shrinking 4x per round.
    Returns (value, theta, phi)."""
    best, bt, bp = np.inf, 0.0, 0.0
    for it in range(n_theta):
        theta = np.pi * (it + 0.5) / n_theta
        for ip in range(n_phi):
            phi = 2 * np.pi * ip / n_phi
            value = _p2_on_surface(s1, r1, s2, r2, d, theta, phi)
            if value < best:
                best, bt, bp = value, theta, phi
    h_theta, h_phi = np.pi / n_theta, 2 * np.pi / n_phi
    for _ in range(levels):
        ct, cp = bt, bp
        for it in range(-10, 11):
            for ip in range(-10, 11):
                theta = ct + it * h_theta / 10
                phi = cp + ip * h_phi / 10
                value = _p2_on_surface(s1, r1, s2, r2, d, theta, phi)
                if value < best:
                    best, bt, bp = value, theta, phi
        h_theta /= 4
        h_phi /= 4
    return best, bt, bp


def _surface_point(s, theta, phi):
    return np.array(
        [
            s[0] * np.sin(theta) * np.cos(phi),
            s[1] * np.sin(theta) * np.sin(phi),
            s[2] * np.cos(theta),
        ]
    )


def _brute_force_deepest(s1, q1, s2, q2, d):
    """argmin of P2 over the surface of 1 (inertial offset from c1) and the minimum."""
    r1, r2 = rotation_matrix(q1), rotation_matrix(q2)
    value, theta, phi = _min_p2_on_surface(s1, r1, s2, r2, d, 120, 240, 25)
    return r1.T @ _surface_point(s1, theta, phi), value


def test_spheres_closed_form():
    status, delta, n, mid, h1, h2, _, _ = pair_contact(
        np.array([0, 0, 0, 1.0]),
        np.array([1.0, 1, 1]),
        np.array([0.3, 0.1, 0, 0.95]) / np.linalg.norm([0.3, 0.1, 0, 0.95]),
        np.array([2.0, 2, 2]),
        np.array([0, 2.9, 0.0]),
        0.0,
        0.0,
    )
    assert status == OVERLAPPING
    assert delta == pytest.approx(0.1, rel=1e-13)
    assert np.allclose(n, [0, 1, 0], atol=1e-14)
    assert np.allclose(mid, [0, 0.95, 0], atol=1e-13)
    assert (h1, h2) == pytest.approx((1.0, 0.5), rel=1e-12)


def test_centre_inside_is_pathological():
    one = np.array([0, 0, 0, 1.0])
    status = pair_contact(
        one, np.array([2.0, 1, 1]), one, np.array([1.0, 1, 1]), np.array([0.5, 0, 0]), 0.0, 0.0
    )[0]
    assert status == PATHOLOGICAL


def test_mean_curvature_of_spheroid_tip_and_equator():
    s = np.array([3.0, 1.0, 1.0])
    assert mean_curvature((3.0, 0.0, 0.0), s) == pytest.approx(3.0, rel=1e-14)  # a/b^2
    # Equator of a prolate spheroid: principal curvatures 1/b and b/a^2.
    assert mean_curvature((0.0, 1.0, 0.0), s) == pytest.approx(0.5 * (1 + 1 / 9), rel=1e-14)


def test_contact_points_match_brute_force_minimisation():
    rng = np.random.default_rng(11)
    checked = 0
    while checked < 40:
        s1, s2 = rng.uniform(0.4, 2.0, 3), rng.uniform(0.4, 2.0, 3)
        if checked % 2:
            s1, s2 = _spheroid(rng, s1), _spheroid(rng, s2)
        q1, q2 = _random_quaternion(rng), _random_quaternion(rng)
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        # Shrink the separation until the pair overlaps modestly.
        d = direction * (s1.max() + s2.max())
        while pair_contact(q1, s1, q2, s2, d, 0.0, 0.0)[0] == SEPARATED:
            d *= 0.97
        status = pair_contact(q1, s1, q2, s2, d, 0.0, 0.0)[0]
        if status != OVERLAPPING:
            continue
        offset, _, _, _, p2_value, _ = deepest_point(
            rotation_rows(q1), s1, rotation_rows(q2), s2, d, 0.0
        )
        reference, reference_value = _brute_force_deepest(s1, q1, s2, q2, d)
        scale = max(s1.max(), s2.max())
        assert np.linalg.norm(np.array(offset) - reference) / scale < 1e-6
        assert p2_value == pytest.approx(reference_value, abs=1e-10)
        checked += 1


@njit(cache=True)
def _sampled_overlap(s1, r1, s2, r2, d, samples):
    """Ground truth by sampling: does any point of the solid ellipsoid 1 lie inside 2? The
    samples are unit-ball points; the deepest sample of P2 is returned (negative: overlap)."""
    best = np.inf
    for k in range(samples.shape[0]):
        p = samples[k] * s1
        y = r2 @ (r1.T @ p - d)
        value = (y[0] / s2[0]) ** 2 + (y[1] / s2[1]) ** 2 + (y[2] / s2[2]) ** 2 - 1.0
        best = min(best, value)
    return best


def test_separation_test_agrees_with_dense_sampling_on_10000_pairs():
    """Random pairs at random separations, half of them spheroids, a third of them moved to
    within 0.1-1% of touching (scaled by the Perram-Wertheim contact function); the ground
    truth is the densely sampled minimum of P2 over ellipsoid 1's surface (negative:
    overlap), or a centre inside the other body."""
    rng = np.random.default_rng(5)
    disagreements, near_touching = 0, 0
    for k in range(10000):
        s1, q1, s2, q2, d = _random_pair(
            rng, (0.3, 1.0), (1e-3, 1e-2) if k % 3 == 0 else None, spheroids=k % 2 == 1
        )
        near_touching += k % 3 == 0
        status = pair_contact(q1, s1, q2, s2, d, 0.0, 0.0)[0]
        r1, r2 = rotation_matrix(q1), rotation_matrix(q2)
        inside = np.sum((r1 @ d / s1) ** 2) < 1.0 or np.sum((r2 @ -d / s2) ** 2) < 1.0
        truth_value = _min_p2_on_surface(s1, r1, s2, r2, d, 24, 48, 14)[0]
        truth_overlap = inside or truth_value < 0.0
        found_overlap = status in (OVERLAPPING, PATHOLOGICAL)
        disagreements += truth_overlap != found_overlap
    print(f"\n10000 pairs, {near_touching} near touching, {disagreements} disagreements")
    assert disagreements == 0


def test_pathological_flag_matches_centre_inside():
    rng = np.random.default_rng(9)
    for _ in range(2000):
        s1, s2 = rng.uniform(0.3, 1.5, 3), rng.uniform(0.3, 1.5, 3)
        q1, q2 = _random_quaternion(rng), _random_quaternion(rng)
        d = rng.normal(size=3) * 0.5
        status = pair_contact(q1, s1, q2, s2, d, 0.0, 0.0)[0]
        r1, r2 = rotation_matrix(q1), rotation_matrix(q2)
        inside = np.sum((r1 @ d / s1) ** 2) < 1.0 or np.sum((r2 @ -d / s2) ** 2) < 1.0
        assert (status == PATHOLOGICAL) == inside


def test_warm_started_separation_certificate_agrees_with_cold_solves():
    """A warm start tau from a nearby earlier configuration (the previous step's) may end the
    solve at once by certifying separation (h(tau) > 0). On 3000 random pairs, a third near
    touching (within 1e-6 to 1e-3 of it), moved by about 2% of their size since the warm
    start was taken, the warm status equals the cold one, and the warm geometry of
    overlapping pairs equals the cold geometry to 1e-9. (Exactly at touching the two may
    differ by round-off: overlaps of 1e-16.)"""
    rng = np.random.default_rng(17)
    certified = 0
    for k in range(3000):
        s1, q1, s2, q2, d = _random_pair(
            rng, (0.5, 1.1), (1e-6, 1e-3) if k % 3 == 0 else None, spheroids=k % 2 == 1
        )
        earlier = d + rng.normal(size=3) * 0.02 * s1.max()
        _, _, _, _, _, _, tau1, tau2 = pair_contact(q1, s1, q2, s2, earlier, 0.0, 0.0)
        cold = pair_contact(q1, s1, q2, s2, d, 0.0, 0.0)
        warm = pair_contact(q1, s1, q2, s2, d, tau1, tau2)
        assert warm[0] == cold[0]
        if cold[0] == OVERLAPPING:
            assert warm[1] == pytest.approx(cold[1], rel=1e-9, abs=1e-12)
            np.testing.assert_allclose(warm[2], cold[2], atol=1e-9)
            np.testing.assert_allclose(warm[3], cold[3], atol=1e-9 * s1.max())
            assert warm[4] == pytest.approx(cold[4], rel=1e-9)
            assert warm[5] == pytest.approx(cold[5], rel=1e-9)
        elif cold[0] == SEPARATED and tau1 > 0.0 and warm[6] == tau1:
            certified += 1
    assert certified > 300  # the certificate is exercised, not only the full solve


def test_scaled_quadric_of_a_spheroid_matches_the_matrix_form():
    """Ellipsoid 2 in the scaled frame of 1, P2(y) = y^T A y + 2 u^T y + w, built as matrices:
    with L = R1^T S1 and Q2 = R2^T S2^-2 R2, A = L^T Q2 L, u = -L^T Q2 d, w = d^T Q2 d - 1.
    The spheroid form (rank-one Q2 - beta I) and the general one both reproduce it."""
    rng = np.random.default_rng(23)
    for _ in range(200):
        s1, q1, s2, q2, d = _random_pair(rng, (0.3, 1.2), spheroids=True)
        r1, r2 = rotation_matrix(q1), rotation_matrix(q2)
        lift = r1.T @ np.diag(s1)
        q2_matrix = r2.T @ np.diag(1.0 / s2**2) @ r2
        a_ref = lift.T @ q2_matrix @ lift
        u_ref = -lift.T @ q2_matrix @ d
        w_ref = d @ q2_matrix @ d - 1.0
        rows1, rows2 = rotation_rows(q1), rotation_rows(q2)
        axis = symmetry_axis(tuple(s2))
        assert axis >= 0
        built = [
            _scaled_quadric_spheroid(
                rows1, tuple(s1), rows2, tuple(1.0 / s2), axis, tuple(d), tuple(r1 @ d)
            ),
            _scaled_quadric(rows1, tuple(s1), rows2, tuple(1.0 / s2), tuple(d)),
        ]
        for a, u, w in built:
            a_matrix = np.array([[a[0], a[1], a[2]], [a[1], a[3], a[4]], [a[2], a[4], a[5]]])
            scale = np.abs(a_ref).max()
            np.testing.assert_allclose(a_matrix, a_ref, rtol=0, atol=1e-13 * scale)
            np.testing.assert_allclose(u, u_ref, rtol=0, atol=1e-13 * np.abs(u_ref).max())
            assert w == pytest.approx(w_ref, rel=1e-12, abs=1e-12)


def test_symmetry_axis():
    assert symmetry_axis((1.0, 0.5, 0.5)) == 0
    assert symmetry_axis((0.5, 1.0, 0.5)) == 1
    assert symmetry_axis((0.5, 0.5, 2.0)) == 2
    assert symmetry_axis((0.5, 0.5, 0.5)) == 0
    assert symmetry_axis((0.3, 0.5, 0.7)) == -1
