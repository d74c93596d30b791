"""Signed distance between two ellipsoids, the common normal and the closest (or deepest)
points: the geometry of a close pair that the induced-charge solve treats specially.

For convex bodies with support functions h, the signed distance is

    g = max over unit m of  f(m) = m . (x_c - x_b) - h_b(m) - h_c(-m),

positive (the gap) when they are apart, negative (minus the penetration depth along m, the
smallest translation that separates them) when they overlap. For an ellipsoid with centre x,
rotation rows R and D = diag(a, b, c), h(m) = |D R m| and the support point in direction m is
x + S m / h(m), S = R^T D^2 R. At the maximiser m* (the common normal, from b to c) the support
points p_b = x_b + S_b m*/h_b and p_c = x_c - S_c m*/h_c satisfy p_c - p_b = g m* when the
bodies are apart: they are the closest points. f is smooth on the sphere (ellipsoids are
strictly convex), so a damped Newton iteration on the sphere from the centre line converges
quadratically. Units: metres.
"""

import numpy as np
from numba import njit

MAX_ITERATIONS = 60
TOLERANCE = 1e-13
"""Stop when the Riemannian gradient of f is below TOLERANCE times the larger semi-axis."""


@njit(cache=True)
def _support_matrix(rows, semi):
    """S = R^T D^2 R (3, 3) for rotation rows (9,) and semi-axes (3,)."""
    s = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for k in range(3):
                acc += rows[3 * k + i] * semi[k] * semi[k] * rows[3 * k + j]
            s[i, j] = acc
    return s


@njit(cache=True)
def _value(m, delta, sb, sc):
    """f(m) and the support lengths h_b, h_c (m)."""
    hb = np.sqrt(m @ sb @ m)
    hc = np.sqrt(m @ sc @ m)
    return m @ delta - hb - hc, hb, hc


@njit(cache=True)
def _tangent_basis(m):
    """Two unit vectors completing m to an orthonormal basis."""
    axis = np.zeros(3)
    axis[np.argmin(np.abs(m))] = 1.0
    e1 = axis - (axis @ m) * m
    e1 /= np.sqrt(e1 @ e1)
    e2 = np.cross(m, e1)
    return e1, e2


@njit(cache=True)
def pair_gap(xb, rows_b, semi_b, xc, rows_c, semi_c):
    """(g m, m (3,), p_b (3,), p_c (3,), iterations) for ellipsoids b and c: centres (3,) m,
    rotation rows (9,) (x_p = R (x - x_c)), semi-axes (3,) m; see the module docstring."""
    delta = xc - xb
    sb = _support_matrix(rows_b, semi_b)
    sc = _support_matrix(rows_c, semi_c)
    length = np.sqrt(delta @ delta)
    m = delta / length if length > 0.0 else np.array([1.0, 0.0, 0.0])
    scale = max(semi_b.max(), semi_c.max())
    value, hb, hc = _value(m, delta, sb, sc)
    iterations = 0
    for step in range(1, MAX_ITERATIONS + 1):
        iterations = step
        gb, gc = sb @ m / hb, sc @ m / hc
        grad = delta - gb - gc
        radial = grad @ m
        e1, e2 = _tangent_basis(m)
        g1, g2 = grad @ e1, grad @ e2
        if np.sqrt(g1 * g1 + g2 * g2) < TOLERANCE * scale:
            break
        # Riemannian Hessian on the tangent plane: minus each support function's Hessian,
        # (S - g g^T) / h with g = S m / h, minus f I (the sphere constraint; m . grad f = f
        # since h is 1-homogeneous).
        hess = np.zeros((2, 2))
        basis = (e1, e2)
        for i in range(2):
            for j in range(2):
                u, v = basis[i], basis[j]
                hess[i, j] = (
                    -(u @ sb @ v - (u @ gb) * (v @ gb)) / hb
                    - (u @ sc @ v - (u @ gc) * (v @ gc)) / hc
                    - (radial if i == j else 0.0)
                )
        # Damped Newton for a maximum: shift the Hessian until negative definite.
        trace, det = hess[0, 0] + hess[1, 1], hess[0, 0] * hess[1, 1] - hess[0, 1] ** 2
        largest = 0.5 * trace + np.sqrt(max(0.25 * trace * trace - det, 0.0))
        shift = max(0.0, largest + 1e-3 * abs(trace) + 1e-300)
        a, b, d = hess[0, 0] - shift, hess[0, 1], hess[1, 1] - shift
        inv_det = 1.0 / (a * d - b * b)
        s1 = -(d * g1 - b * g2) * inv_det
        s2 = -(a * g2 - b * g1) * inv_det
        step = 1.0
        while True:
            trial = m + step * (s1 * e1 + s2 * e2)
            trial /= np.sqrt(trial @ trial)
            new_value, new_hb, new_hc = _value(trial, delta, sb, sc)
            if new_value >= value or step < 1e-12:
                break
            step *= 0.5
        m, value, hb, hc = trial, new_value, new_hb, new_hc
    pb = xb + sb @ m / hb
    pc = xc - sc @ m / hc
    return value, m, pb, pc, iterations


@njit(cache=True)
def pair_gaps(pairs, centre, rows, semi):
    """Signed distances (P,) m and common normals (P, 3) (from the first body to the second)
    of the pairs (P, 2) of bodies with centres (N, 3) m, rotation rows (N, 9) and semi-axes
    (N, 3) m, in pair order."""
    gap = np.empty(pairs.shape[0])
    normal = np.empty((pairs.shape[0], 3))
    for p in range(pairs.shape[0]):
        b, c = pairs[p, 0], pairs[p, 1]
        value, m, _, _, _ = pair_gap(centre[b], rows[b], semi[b], centre[c], rows[c], semi[c])
        gap[p] = value
        normal[p] = m
    return gap, normal
