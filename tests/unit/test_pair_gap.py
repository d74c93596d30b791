"""kernels/pair_gap.py: the signed distance of two ellipsoids against independent answers:
spheres in closed form, separated ellipsoids against a brute-force minimisation of the
distance between surface points, overlapping ones against the Perram-Wertheim contact
function (kernels/overlap.py, another algorithm): moved apart along the normal by the
penetration depth they touch, by less they still overlap."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from edem_cli.kernels.overlap import contact_function
from edem_cli.kernels.pair_gap import pair_gap
from edem_cli.kernels.quaternion import rotation_rows


def _rows(q):
    return np.array(rotation_rows(tuple(q)))


def _random_pose(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def _surface_point(centre, q, semi, angles):
    """Point of the ellipsoid at spherical parameters (theta, phi), inertial frame."""
    theta, phi = angles
    local = semi * np.array(
        [np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)]
    )
    return centre + _rows(q).reshape(3, 3).T @ local


def _brute_distance(xb, qb, sb, xc, qc, sc, rng):
    """Smallest distance between surface points, by Nelder-Mead from 30 random starts."""
    best = np.inf

    def distance(p):
        return np.linalg.norm(_surface_point(xb, qb, sb, p[:2]) - _surface_point(xc, qc, sc, p[2:]))

    for _ in range(30):
        start = rng.uniform([0, -np.pi, 0, -np.pi], [np.pi, np.pi, np.pi, np.pi])
        result = minimize(
            distance,
            start,
            method="Nelder-Mead",
            options={"xatol": 1e-12, "fatol": 1e-15, "maxiter": 20000},
        )
        best = min(best, result.fun)
    return best


def test_spheres_in_closed_form():
    rng = np.random.default_rng(1)
    for _ in range(20):
        rb, rc = rng.uniform(0.5, 2.0, 2)
        xb, direction = rng.normal(size=3), rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        distance = rng.uniform(0.5, 2.0) * (rb + rc)
        xc = xb + distance * direction
        gap, m, pb, pc, _ = pair_gap(
            xb,
            _rows(_random_pose(rng)),
            np.full(3, rb),
            xc,
            _rows(_random_pose(rng)),
            np.full(3, rc),
        )
        assert gap == pytest.approx(distance - rb - rc, abs=1e-12)
        np.testing.assert_allclose(m, direction, atol=1e-12)
        np.testing.assert_allclose(pb, xb + rb * direction, atol=1e-12)
        np.testing.assert_allclose(pc, xc - rc * direction, atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_separated_ellipsoids_against_brute_force(seed):
    rng = np.random.default_rng(seed)
    sb, sc = rng.uniform(0.3, 1.5, 3), rng.uniform(0.3, 1.5, 3)
    qb, qc = _random_pose(rng), _random_pose(rng)
    xb = np.zeros(3)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    xc = (sb.max() + sc.max()) * rng.uniform(1.05, 1.6) * direction
    gap, m, pb, pc, iterations = pair_gap(xb, _rows(qb), sb, xc, _rows(qc), sc)
    assert gap > 0 and iterations < 30
    # the support points lie on the surfaces, and their difference is g m
    for p, x, q, s in ((pb, xb, qb, sb), (pc, xc, qc, sc)):
        local = _rows(q).reshape(3, 3) @ (p - x)
        assert np.sum((local / s) ** 2) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(pc - pb, gap * m, atol=1e-11)
    assert gap == pytest.approx(_brute_distance(xb, qb, sb, xc, qc, sc, rng), rel=1e-7)


@pytest.mark.parametrize("seed", range(6))
def test_overlapping_ellipsoids_touch_when_moved_apart_by_the_depth(seed):
    rng = np.random.default_rng(100 + seed)
    sb, sc = rng.uniform(0.3, 1.5, 3), rng.uniform(0.3, 1.5, 3)
    qb, qc = _random_pose(rng), _random_pose(rng)
    xb = np.zeros(3)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    # find a shallow overlap along this direction: bisect the centre distance to touching,
    # then push in by 2% of the smaller semi-axis
    lo, hi = 0.0, 4.0 * (sb.max() + sc.max())
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        inside = contact_function(sb, qb, sc, qc, mid * direction) < 1.0
        lo, hi = (mid, hi) if inside else (lo, mid)
    xc = (hi - 0.02 * min(sb.min(), sc.min())) * direction
    gap, m, _, _, _ = pair_gap(xb, _rows(qb), sb, xc, _rows(qc), sc)
    assert gap < 0
    # moved apart along m by the depth, they touch (F = 1); by 0.999 of it, they overlap
    assert contact_function(sb, qb, sc, qc, xc - xb - gap * m) == pytest.approx(1.0, abs=1e-9)
    assert contact_function(sb, qb, sc, qc, xc - xb - 0.999 * gap * m) < 1.0
    # and no other direction separates them with a shorter move: sample directions
    for _ in range(200):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        assert contact_function(sb, qb, sc, qc, xc - xb + 0.999 * abs(gap) * u) < 1.0
