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
CHILDREN = ((0, 3, 5), (3, 1, 4), (5, 4, 2), (3, 4, 5))
"""The four pieces of a split, as corners a, b, c (0-2) and midpoints ab, bc, ca (3-5), in
the order they are pushed (the last is taken first)."""
WORK_CHUNK = 64
"""Integrals per work-space allocation in patch_integrals."""
STACK_DEPTH = 4 * MAX_LEVEL + 8
"""Pieces waiting at most: three per level of a depth-first split, and some room."""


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
def patch_integral(target, corners, inv2, stack, level, corner):
    """(E_x, E_y, E_z, phi, pieces' area) at target (3,) of unit density on the curved patch
    with corners (3, 3), by adaptive subdivision (module docstring). stack (STACK_DEPTH, 18),
    level (STACK_DEPTH,) and corner (6, 6) are work space: a piece is its corners'
    barycentric coordinates in the patch (9) and their projections onto the surface (9), so
    that a split projects only the three new midpoints."""
    for v in range(3):
        for k in range(3):
            stack[0, 3 * v + k] = 1.0 if k == v else 0.0
        stack[0, 9 + 3 * v], stack[0, 10 + 3 * v], stack[0, 11 + 3 * v] = _bary_point(
            stack[0, 3 * v], stack[0, 3 * v + 1], stack[0, 3 * v + 2], corners, inv2
        )
    level[0] = 0
    top = 1
    e0 = e1 = e2 = phi = area = 0.0
    while top > 0:
        top -= 1
        depth = level[top]
        piece = stack[top]
        x00, x01, x02 = piece[9], piece[10], piece[11]
        x10, x11, x12 = piece[12], piece[13], piece[14]
        x20, x21, x22 = piece[15], piece[16], piece[17]
        c0 = (x00 + x10 + x20) / 3.0
        c1 = (x01 + x11 + x21) / 3.0
        c2 = (x02 + x12 + x22) / 3.0
        distance = np.sqrt((target[0] - c0) ** 2 + (target[1] - c1) ** 2 + (target[2] - c2) ** 2)
        diameter = max(
            np.sqrt((x00 - x10) ** 2 + (x01 - x11) ** 2 + (x02 - x12) ** 2),
            np.sqrt((x10 - x20) ** 2 + (x11 - x21) ** 2 + (x12 - x22) ** 2),
            np.sqrt((x20 - x00) ** 2 + (x21 - x01) ** 2 + (x22 - x02) ** 2),
        )
        if diameter < ETA * distance or depth >= MAX_LEVEL:
            u0, u1, u2 = x10 - x00, x11 - x01, x12 - x02
            v0, v1, v2 = x20 - x00, x21 - x01, x22 - x02
            n0, n1, n2 = u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0
            flat = 0.5 * np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
            area += flat
            weight = flat / 3.0 * INV_FOUR_PI
            for q in range(3):
                b = RULE[q]
                p0, p1, p2 = _bary_point(
                    b[0] * piece[0] + b[1] * piece[3] + b[2] * piece[6],
                    b[0] * piece[1] + b[1] * piece[4] + b[2] * piece[7],
                    b[0] * piece[2] + b[1] * piece[5] + b[2] * piece[8],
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
            continue
        # split into four: corners a, b, c and midpoints ab, bc, ca (slots 0..5)
        for v in range(3):
            for k in range(3):
                corner[v, k] = piece[3 * v + k]
                corner[v, 3 + k] = piece[9 + 3 * v + k]
        for m in range(3):
            v, w = m, (m + 1) % 3
            for k in range(3):
                corner[3 + m, k] = 0.5 * (piece[3 * v + k] + piece[3 * w + k])
            corner[3 + m, 3], corner[3 + m, 4], corner[3 + m, 5] = _bary_point(
                corner[3 + m, 0], corner[3 + m, 1], corner[3 + m, 2], corners, inv2
            )
        for child in range(4):
            slot = top + child
            for v in range(3):
                source = CHILDREN[child][v]
                for k in range(3):
                    stack[slot, 3 * v + k] = corner[source, k]
                    stack[slot, 9 + 3 * v + k] = corner[source, 3 + k]
            level[slot] = depth + 1
        top += 4
    return e0, e1, e2, phi, area


@njit(cache=True, parallel=True)
def patch_integrals(targets, corners, inv2, out):
    """out[k] = patch_integral(targets[k], corners[k], inv2[k]) for k < K: targets (K, 3) and
    corners (K, 3, 3) each in its patch's normalised particle frame, inv2 (K, 3) = 1/semi^2 of
    that shape; out (K, 5)."""
    count = targets.shape[0]
    for chunk in prange((count + WORK_CHUNK - 1) // WORK_CHUNK):
        stack = np.empty((STACK_DEPTH, 18))  # work space, once per chunk
        level = np.empty(STACK_DEPTH, dtype=np.int64)
        corner = np.empty((6, 6))
        for k in range(chunk * WORK_CHUNK, min(count, (chunk + 1) * WORK_CHUNK)):
            e0, e1, e2, phi, area = patch_integral(
                targets[k], corners[k], inv2[k], stack, level, corner
            )
            out[k, 0] = e0
            out[k, 1] = e1
            out[k, 2] = e2
            out[k, 3] = phi
            out[k, 4] = area
