"""Narrow phase against independent references: dense sampling, brute-force minimisation."""

import numpy as np
import pytest
from numba import njit

from edem_cli.kernels.ellipsoid_pair import (OVERLAPPING, PATHOLOGICAL, SEPARATED,
                                             deepest_point, mean_curvature, pair_contact)
from edem_cli.kernels.overlap import contact_function
from edem_cli.kernels.quaternion import rotation_matrix, rotation_rows


def _random_quaternion(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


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
    return np.array([s[0] * np.sin(theta) * np.cos(phi), s[1] * np.sin(theta) * np.sin(phi),
                     s[2] * np.cos(theta)])


def _brute_force_deepest(s1, q1, s2, q2, d):
    """argmin of P2 over the surface of 1 (inertial offset from c1) and the minimum."""
    r1, r2 = rotation_matrix(q1), rotation_matrix(q2)
    value, theta, phi = _min_p2_on_surface(s1, r1, s2, r2, d, 120, 240, 25)
    return r1.T @ _surface_point(s1, theta, phi), value


def test_spheres_closed_form():
    status, delta, n, mid, h1, h2, _, _ = pair_contact(
        np.array([0, 0, 0, 1.0]), np.array([1.0, 1, 1]), np.array([0.3, 0.1, 0, 0.95]) /
        np.linalg.norm([0.3, 0.1, 0, 0.95]), np.array([2.0, 2, 2]), np.array([0, 2.9, 0.0]),
        0.0, 0.0)
    assert status == OVERLAPPING
    assert delta == pytest.approx(0.1, rel=1e-13)
    assert np.allclose(n, [0, 1, 0], atol=1e-14)
    assert np.allclose(mid, [0, 0.95, 0], atol=1e-13)
    assert (h1, h2) == pytest.approx((1.0, 0.5), rel=1e-12)


def test_centre_inside_is_pathological():
    one = np.array([0, 0, 0, 1.0])
    status = pair_contact(one, np.array([2.0, 1, 1]), one, np.array([1.0, 1, 1]),
                          np.array([0.5, 0, 0]), 0.0, 0.0)[0]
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
        offset, _, _, _, p2_value, _ = deepest_point(rotation_rows(q1), s1, rotation_rows(q2),
                                                     s2, d, 0.0)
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
    """Random pairs at random separations, a third of them moved to within 0.1-1% of
    touching (scaled by the Perram-Wertheim contact function); the ground truth is the
    densely sampled minimum of P2 over ellipsoid 1's surface (negative: overlap), or a centre
    inside the other body."""
    rng = np.random.default_rng(5)
    disagreements, near_touching = 0, 0
    for k in range(10000):
        s1, s2 = rng.uniform(0.3, 1.5, 3), rng.uniform(0.3, 1.5, 3)
        q1, q2 = _random_quaternion(rng), _random_quaternion(rng)
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        d = direction * rng.uniform(0.3, 1.0) * (s1.max() + s2.max())
        if k % 3 == 0:
            d = d / np.sqrt(contact_function(s1, q1, s2, q2, d))
            d *= 1.0 + rng.choice([-1.0, 1.0]) * rng.uniform(1e-3, 1e-2)
            near_touching += 1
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
