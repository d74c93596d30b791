"""Field and potential of a uniformly charged curved triangle on an ellipsoid, accurate at any
distance: the near-field quadrature of the boundary-element solve (docs/physics.md section 5).

A patch is the image of a flat triangle (corners on the surface x^T D^-2 x = 1, particle
frame) under the projection onto the surface along the gradient; a point of the patch is the
projection of a barycentric combination of the corners. For a unit surface density,

    E(x) = int (x - y) / (4 pi |x - y|^3) dA(y),      phi(x) = int 1 / (4 pi |x - y|) dA(y)

(kernel units: multiply by the density and divide by eps for SI). Far from the patch the
3-point rule (barycentric points (2/3, 1/6, 1/6) and permutations, projected, weights a/3) is
accurate to O((h/d)^4); near it, and for targets on neighbouring patches, the patch is split
by midpoint subdivision (midpoints projected) until each piece is smaller than ETA times its
distance to the target (at most MAX_LEVEL times), and each piece takes the 3-point rule with
its flat area. The result is scaled to the patch's own area by the caller (the flat pieces'
areas sum to the curved area to O(h_leaf^2)). Everything is scale-free: a patch and a target
in the normalised particle frame (smallest semi-axis 1) give kernel values in those units.
"""

import numpy as np
from numba import njit, prange

INV_FOUR_PI = 1.0 / (4.0 * np.pi)
ETA = 0.5
"""A piece of a patch is integrated by the 3-point rule once diameter < ETA * distance."""
MAX_LEVEL = 7
"""Deepest midpoint subdivision (pieces 2^-7 of the patch): a target on the patch's edge."""
RULE = (
    (2.0 / 3.0, 1.0 / 6.0, 1.0 / 6.0),
    (1.0 / 6.0, 2.0 / 3.0, 1.0 / 6.0),
    (1.0 / 6.0, 1.0 / 6.0, 2.0 / 3.0),
)
"""Barycentric points of the 3-point rule (exact for quadratics on a flat triangle)."""


@njit(cache=True, inline="always")
def project(x0, x1, x2, inv2):
    """The point moved onto sum x_k^2 inv2_k = 1 by Newton steps along the gradient."""
    for _ in range(40):
        g0, g1, g2 = x0 * inv2[0], x1 * inv2[1], x2 * inv2[2]
        f = x0 * g0 + x1 * g1 + x2 * g2 - 1.0
        if abs(f) < 1e-15:
            break
        s = 0.5 * f / (g0 * g0 + g1 * g1 + g2 * g2)
        x0, x1, x2 = x0 - s * g0, x1 - s * g1, x2 - s * g2
    return x0, x1, x2


@njit(cache=True, inline="always")
def _bary_point(b0, b1, b2, corners, inv2):
    return project(
        b0 * corners[0, 0] + b1 * corners[1, 0] + b2 * corners[2, 0],
        b0 * corners[0, 1] + b1 * corners[1, 1] + b2 * corners[2, 1],
        b0 * corners[0, 2] + b1 * corners[1, 2] + b2 * corners[2, 2],
        inv2,
    )


@njit(cache=True)
def gauss_points(corners, inv2):
    """(M, 3, 3) the 3-point rule's points of M patches with corners (M, 3, 3), projected."""
    out = np.empty((corners.shape[0], 3, 3))
    for m in range(corners.shape[0]):
        for q in range(3):
            b = RULE[q]
            out[m, q, 0], out[m, q, 1], out[m, q, 2] = _bary_point(
                b[0], b[1], b[2], corners[m], inv2
            )
    return out


@njit(cache=True)
def patch_integral(target, corners, inv2):
    """(E_x, E_y, E_z, phi, pieces' area) at target (3,) of unit density on the curved patch
    with corners (3, 3), by adaptive subdivision (module docstring)."""
    capacity = 4 * MAX_LEVEL + 8
    stack = np.empty((capacity, 9))  # sub-triangles as barycentric coordinates of the patch
    level = np.empty(capacity, dtype=np.int64)
    stack[0] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    level[0] = 0
    top = 1
    e0 = e1 = e2 = phi = area = 0.0
    points = np.empty((3, 3))
    while top > 0:
        top -= 1
        bary = stack[top].copy()
        depth = level[top]
        for v in range(3):
            points[v, 0], points[v, 1], points[v, 2] = _bary_point(
                bary[3 * v], bary[3 * v + 1], bary[3 * v + 2], corners, inv2
            )
        c0 = (points[0, 0] + points[1, 0] + points[2, 0]) / 3.0
        c1 = (points[0, 1] + points[1, 1] + points[2, 1]) / 3.0
        c2 = (points[0, 2] + points[1, 2] + points[2, 2]) / 3.0
        distance = np.sqrt((target[0] - c0) ** 2 + (target[1] - c1) ** 2 + (target[2] - c2) ** 2)
        diameter = 0.0
        for v in range(3):
            w = (v + 1) % 3
            diameter = max(
                diameter,
                np.sqrt(
                    (points[v, 0] - points[w, 0]) ** 2
                    + (points[v, 1] - points[w, 1]) ** 2
                    + (points[v, 2] - points[w, 2]) ** 2
                ),
            )
        if diameter < ETA * distance or depth >= MAX_LEVEL:
            u0, u1, u2 = (
                points[1, 0] - points[0, 0],
                points[1, 1] - points[0, 1],
                points[1, 2] - points[0, 2],
            )
            v0, v1, v2 = (
                points[2, 0] - points[0, 0],
                points[2, 1] - points[0, 1],
                points[2, 2] - points[0, 2],
            )
            n0, n1, n2 = u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0
            piece = 0.5 * np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
            area += piece
            weight = piece / 3.0 * INV_FOUR_PI
            for q in range(3):
                b = RULE[q]
                p0, p1, p2 = _bary_point(
                    b[0] * bary[0] + b[1] * bary[3] + b[2] * bary[6],
                    b[0] * bary[1] + b[1] * bary[4] + b[2] * bary[7],
                    b[0] * bary[2] + b[1] * bary[5] + b[2] * bary[8],
                    corners,
                    inv2,
                )
                d0, d1, d2 = target[0] - p0, target[1] - p1, target[2] - p2
                r2 = d0 * d0 + d1 * d1 + d2 * d2
                if r2 == 0.0:
                    continue
                inverse = 1.0 / np.sqrt(r2)
                phi += weight * inverse
                cube = weight * inverse * inverse * inverse
                e0 += cube * d0
                e1 += cube * d1
                e2 += cube * d2
        else:
            m01 = (0.5 * (bary[0] + bary[3]), 0.5 * (bary[1] + bary[4]), 0.5 * (bary[2] + bary[5]))
            m12 = (0.5 * (bary[3] + bary[6]), 0.5 * (bary[4] + bary[7]), 0.5 * (bary[5] + bary[8]))
            m20 = (0.5 * (bary[6] + bary[0]), 0.5 * (bary[7] + bary[1]), 0.5 * (bary[8] + bary[2]))
            a = (bary[0], bary[1], bary[2])
            b_ = (bary[3], bary[4], bary[5])
            c = (bary[6], bary[7], bary[8])
            for child in range(4):
                if child == 0:
                    p, q, r = a, m01, m20
                elif child == 1:
                    p, q, r = m01, b_, m12
                elif child == 2:
                    p, q, r = m20, m12, c
                else:
                    p, q, r = m01, m12, m20
                for k in range(3):
                    stack[top, k] = p[k]
                    stack[top, 3 + k] = q[k]
                    stack[top, 6 + k] = r[k]
                level[top] = depth + 1
                top += 1
    return e0, e1, e2, phi, area


@njit(cache=True, parallel=True)
def patch_integrals(targets, corners, inv2, out):
    """out[k] = patch_integral(targets[k], corners[k], inv2[k]) for k < K: targets (K, 3) and
    corners (K, 3, 3) each in its patch's normalised particle frame, inv2 (K, 3) = 1/semi^2 of
    that shape; out (K, 5)."""
    for k in prange(targets.shape[0]):
        e0, e1, e2, phi, area = patch_integral(targets[k], corners[k], inv2[k])
        out[k, 0] = e0
        out[k, 1] = e1
        out[k, 2] = e2
        out[k, 3] = phi
        out[k, 4] = area
