"""Exact ellipsoid overlap by the Perram-Wertheim contact function.

Perram & Wertheim (1985), J. Comput. Phys. 58, 409: for ellipsoids (x - r_A)^T A (x - r_A) <= 1
and likewise B, with r = r_B - r_A,

    F(lambda) = lambda (1 - lambda) r^T [(1 - lambda) A^-1 + lambda B^-1]^-1 r,
    F_AB = max_{0 <= lambda <= 1} F(lambda),

and F_AB < 1 means overlap, = 1 external touching, > 1 separated. F is concave in lambda, so a
golden-section search finds the maximum robustly. For spheres F_AB = |r|^2 / (r_A + r_B)^2.
Here A^-1 = R^T diag(a^2, b^2, c^2) R with R the passive rotation of the particle.
"""

import numpy as np
from numba import njit

from edem_cli.kernels.quaternion import rotation_matrix

_GOLDEN = 0.6180339887498949
_ITERATIONS = 90


@njit(cache=True)
def inverse_shape_matrix(semi_axes, q):
    """A^-1 = R^T diag(a^2, b^2, c^2) R (m^2) of an ellipsoid with passive rotation R(q)."""
    r = rotation_matrix(q)
    out = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            s = 0.0
            for k in range(3):
                s += r[k, i] * semi_axes[k] * semi_axes[k] * r[k, j]
            out[i, j] = s
    return out


@njit(cache=True)
def _pw_value(lam, inv_a, inv_b, r):
    c = (1.0 - lam) * inv_a + lam * inv_b
    return lam * (1.0 - lam) * np.dot(r, np.linalg.solve(c, r))


@njit(cache=True)
def contact_function(semi_a, q_a, semi_b, q_b, r):
    """F_AB of two ellipsoids whose centres differ by r = r_B - r_A (dimensionless)."""
    inv_a = inverse_shape_matrix(semi_a, q_a)
    inv_b = inverse_shape_matrix(semi_b, q_b)
    lo, hi = 0.0, 1.0
    x1 = hi - _GOLDEN * (hi - lo)
    x2 = lo + _GOLDEN * (hi - lo)
    f1 = _pw_value(x1, inv_a, inv_b, r)
    f2 = _pw_value(x2, inv_a, inv_b, r)
    for _ in range(_ITERATIONS):
        if f1 < f2:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + _GOLDEN * (hi - lo)
            f2 = _pw_value(x2, inv_a, inv_b, r)
        else:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - _GOLDEN * (hi - lo)
            f1 = _pw_value(x1, inv_a, inv_b, r)
    return max(f1, f2)


@njit(cache=True)
def overlapping_pairs(pairs, separations, semi_axes, quaternion):
    """Mask of candidate pairs (P, 2) that overlap (F_AB < 1); separations (P, 3) are the
    minimum-image vectors r_j - r_i in m."""
    out = np.zeros(pairs.shape[0], dtype=np.bool_)
    for p in range(pairs.shape[0]):
        i, j = pairs[p, 0], pairs[p, 1]
        out[p] = (
            contact_function(
                semi_axes[i], quaternion[i], semi_axes[j], quaternion[j], separations[p]
            )
            < 1.0
        )
    return out
