"""Direct Coulomb sums for the boundary-element solve (docs/physics.md section 5).

Kernel units: a charge q_j at r_j gives the field q_j (r - r_j) / (4 pi |r - r_j|^3) and the
potential q_j / (4 pi |r - r_j|); divide by eps = eps0 kappa_m for SI (V/m, V). Charges are
stored body by body: body b owns sources start[b]:start[b + 1], and `body` (M,) names each
one's body. Every sum runs either over the target's OWN body (own=True) or over all OTHER
bodies (own=False); a source at the target's own position (its own patch) is skipped, the
patch self-terms being added by the caller. Coordinates come as separate x, y, z arrays so the
inner loops vectorise. Each target is summed by one thread in source order, so the results do
not depend on the thread count (docs/architecture.md, rule 8).
"""

import numpy as np
from numba import njit, prange

INV_FOUR_PI = 1.0 / (4.0 * np.pi)


@njit(cache=True, fastmath=True, inline="always")
def _inverse_distance(dx, dy, dz):
    r2 = dx * dx + dy * dy + dz * dz
    return 1.0 / np.sqrt(r2) if r2 > 0.0 else 0.0


@njit(cache=True, fastmath=True, inline="always")
def field_terms(charge, dx, dy, dz):
    """Field components and potential (kernel units times 4 pi) of a charge at offset
    (dx, dy, dz) from the target: q d/|d|^3 and q/|d| (zero at d = 0)."""
    inv = _inverse_distance(dx, dy, dz)
    w = charge * inv
    cube = w * inv * inv
    return cube * dx, cube * dy, cube * dz, w


@njit(cache=True, inline="always")
def store_field(field, potential, i, ex, ey, ez, phi, add):
    """Write (add=False) or add (add=True) target i's sums, times 1/(4 pi), to field and
    potential."""
    if not add:
        field[i, 0] = field[i, 1] = field[i, 2] = potential[i] = 0.0
    field[i, 0] += ex * INV_FOUR_PI
    field[i, 1] += ey * INV_FOUR_PI
    field[i, 2] += ez * INV_FOUR_PI
    potential[i] += phi * INV_FOUR_PI


@njit(cache=True, inline="always")
def _ranges(i, body, start, own, m):
    """The one or two source ranges (lo1, hi1, lo2, hi2) summed for target i."""
    b = body[i]
    # One return: an early return in an inline function slows the caller's loop severalfold.
    if own:
        lo1, hi1, lo2, hi2 = start[b], start[b + 1], 0, 0
    else:
        lo1, hi1, lo2, hi2 = 0, start[b], start[b + 1], m
    return lo1, hi1, lo2, hi2


@njit(cache=True, parallel=True, fastmath=True)
def normal_field(x, y, z, nx, ny, nz, charge, body, start, rows, own, out):
    """out[r] = n_i . sum_j q_j (r_i - r_j) / (4 pi |r_i - r_j|^3) for each target i = rows[r],
    over its own body's sources or all other bodies' (`own`); the operator's off-diagonal
    part."""
    m = x.shape[0]
    for r in prange(rows.shape[0]):
        i = rows[r]
        xi, yi, zi = x[i], y[i], z[i]
        ax, ay, az = nx[i], ny[i], nz[i]
        lo1, hi1, lo2, hi2 = _ranges(i, body, start, own, m)
        total = 0.0
        for j in range(lo1, hi1):
            dx, dy, dz = xi - x[j], yi - y[j], zi - z[j]
            inv = _inverse_distance(dx, dy, dz)
            total += charge[j] * (ax * dx + ay * dy + az * dz) * inv * inv * inv
        for j in range(lo2, hi2):
            dx, dy, dz = xi - x[j], yi - y[j], zi - z[j]
            inv = _inverse_distance(dx, dy, dz)
            total += charge[j] * (ax * dx + ay * dy + az * dz) * inv * inv * inv
        out[r] = total * INV_FOUR_PI


@njit(cache=True, parallel=True, fastmath=True)
def field_and_potential(x, y, z, charge, body, start, own, field, potential):
    """field (M, 3) and potential (M,) at every source position from its own body's charges or
    all other bodies' (`own`)."""
    m = x.shape[0]
    for i in prange(m):
        xi, yi, zi = x[i], y[i], z[i]
        lo1, hi1, lo2, hi2 = _ranges(i, body, start, own, m)
        ex = ey = ez = phi = 0.0
        for lo, hi in ((lo1, hi1), (lo2, hi2)):
            for j in range(lo, hi):
                dx, dy, dz = xi - x[j], yi - y[j], zi - z[j]
                fx, fy, fz, p = field_terms(charge[j], dx, dy, dz)
                ex, ey, ez, phi = ex + fx, ey + fy, ez + fz, phi + p
        store_field(field, potential, i, ex, ey, ez, phi, False)


@njit(cache=True, parallel=True, fastmath=True)
def field_and_potential_at(tx, ty, tz, sx, sy, sz, charge, field, potential):
    """field (T, 3) and potential (T,) += those at targets t of all charges at sources s (a
    source at a target's own position is skipped)."""
    for i in prange(tx.shape[0]):
        xi, yi, zi = tx[i], ty[i], tz[i]
        ex = ey = ez = phi = 0.0
        for j in range(sx.shape[0]):
            dx, dy, dz = xi - sx[j], yi - sy[j], zi - sz[j]
            fx, fy, fz, p = field_terms(charge[j], dx, dy, dz)
            ex, ey, ez, phi = ex + fx, ey + fy, ez + fz, phi + p
        store_field(field, potential, i, ex, ey, ez, phi, True)


@njit(cache=True, parallel=True, fastmath=True)
def block_normal_field(x, y, z, nx, ny, nz, area):
    """The dense (P, P) matrix N_ij = n_i . (r_i - r_j) a_j / (4 pi |r_i - r_j|^3), zero on
    the diagonal: one shape's intra-particle block of the operator (particle frame)."""
    p = x.shape[0]
    block = np.empty((p, p))
    for i in prange(p):
        for j in range(p):
            dx, dy, dz = x[i] - x[j], y[i] - y[j], z[i] - z[j]
            inv = _inverse_distance(dx, dy, dz)
            block[i, j] = (
                (nx[i] * dx + ny[i] * dy + nz[i] * dz) * inv * inv * inv * area[j] * INV_FOUR_PI
            )
    return block


@njit(cache=True, parallel=True, fastmath=True)
def rows_times_matrix_transposed(rows, matrix):
    """rows (n, P) @ matrix.T for matrix (Q, P): dot products threaded over (row, column), for
    a few rows (BLAS's threaded matrix-vector product is slow beside numba's threads)."""
    n, p = rows.shape
    q = matrix.shape[0]
    out = np.empty((n, q))
    for task in prange(n * q):
        g, j = task // q, task % q
        total = 0.0
        for i in range(p):
            total += matrix[j, i] * rows[g, i]
        out[g, j] = total
    return out
