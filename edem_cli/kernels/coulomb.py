"""Direct Coulomb sums for the boundary-element solve (docs/physics.md section 5).

Kernel units: a charge q_j at s_j gives the field q_j (r - s_j) / (4 pi |r - s_j|^3) and the
potential q_j / (4 pi |r - s_j|); divide by eps = eps0 kappa_m for SI (V/m, V).

Targets and sources are separate sets. Targets are the patches' collocation points (and point
charges); sources are the points of the 3-point rule of every patch (three per patch, patch by
patch: sources 3p, 3p + 1, 3p + 2 belong to patch p, each carrying a third of its charge) and
point charges. Sources are stored body by body: body b owns sources start[b]:start[b + 1], and
target i belongs to body target_body[i]. A sum runs over all OTHER bodies' sources, or over
the target's OWN body's, less its own patch's sources (own_patch[i] >= 0; their part is the
patch's self-term, added by the caller). Coordinates come as separate x, y, z arrays so the
inner loops vectorise. Each target is summed by one thread in source order, so the results do
not depend on the thread count (docs/architecture.md, rule 8).
"""

import numpy as np
from numba import njit, prange

INV_FOUR_PI = 1.0 / (4.0 * np.pi)
SOURCES_PER_PATCH = 3
"""The 3-point rule: a patch's charge sits at three points (kernels/near_field.py)."""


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
def _ranges(b, start, own, m, skip_lo, skip_hi):
    """The source ranges (lo1, hi1, lo2, hi2) summed for a target of body b: its own body's
    sources less [skip_lo, skip_hi) (own), or all other bodies' (not own)."""
    # One return: an early return in an inline function slows the caller's loop severalfold.
    if own:
        lo1, hi1, lo2, hi2 = start[b], skip_lo, skip_hi, start[b + 1]
    else:
        lo1, hi1, lo2, hi2 = 0, start[b], start[b + 1], m
    return lo1, hi1, lo2, hi2


@njit(cache=True, inline="always")
def _skip(own_patch, i, b, start):
    """The sources of target i's own patch (an empty range when own_patch[i] < 0)."""
    p = own_patch[i]
    if p < 0:
        return start[b], start[b]
    return SOURCES_PER_PATCH * p, SOURCES_PER_PATCH * (p + 1)


@njit(cache=True, parallel=True, fastmath=True)
def normal_field(
    tx, ty, tz, nx, ny, nz, target_body, sx, sy, sz, charge, start, own, own_patch, rows, out
):
    """out[r] = n_i . sum_j q_j (t_i - s_j) / (4 pi |t_i - s_j|^3) for each target i = rows[r],
    over its own body's sources less its own patch's (own), or all other bodies' (not own):
    the operator's off-diagonal part."""
    m = sx.shape[0]
    for r in prange(rows.shape[0]):
        i = rows[r]
        b = target_body[i]
        xi, yi, zi = tx[i], ty[i], tz[i]
        ax, ay, az = nx[i], ny[i], nz[i]
        skip_lo, skip_hi = _skip(own_patch, i, b, start)
        lo1, hi1, lo2, hi2 = _ranges(b, start, own, m, skip_lo, skip_hi)
        total = 0.0
        for j in range(lo1, hi1):
            dx, dy, dz = xi - sx[j], yi - sy[j], zi - sz[j]
            inv = _inverse_distance(dx, dy, dz)
            total += charge[j] * (ax * dx + ay * dy + az * dz) * inv * inv * inv
        for j in range(lo2, hi2):
            dx, dy, dz = xi - sx[j], yi - sy[j], zi - sz[j]
            inv = _inverse_distance(dx, dy, dz)
            total += charge[j] * (ax * dx + ay * dy + az * dz) * inv * inv * inv
        out[r] = total * INV_FOUR_PI


@njit(cache=True, parallel=True, fastmath=True)
def field_and_potential(
    tx, ty, tz, target_body, sx, sy, sz, charge, start, own, own_patch, field, potential
):
    """field (T, 3) and potential (T,) at every target from its own body's sources less its
    own patch's (own), or from all other bodies' sources (not own)."""
    m = sx.shape[0]
    for i in prange(tx.shape[0]):
        b = target_body[i]
        xi, yi, zi = tx[i], ty[i], tz[i]
        skip_lo, skip_hi = _skip(own_patch, i, b, start)
        lo1, hi1, lo2, hi2 = _ranges(b, start, own, m, skip_lo, skip_hi)
        ex = ey = ez = phi = 0.0
        for lo, hi in ((lo1, hi1), (lo2, hi2)):
            for j in range(lo, hi):
                dx, dy, dz = xi - sx[j], yi - sy[j], zi - sz[j]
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
def block_normal_field(tx, ty, tz, nx, ny, nz, sx, sy, sz, weight):
    """The dense (P, P) matrix N_ij = n_i . sum_q w_jq (t_i - s_jq) / (4 pi |t_i - s_jq|^3)
    of one body's patches (P targets, 3 P sources patch by patch), zero on the diagonal: the
    3-point part of a body's own block of the operator (the near entries are replaced by the
    caller)."""
    p = tx.shape[0]
    block = np.empty((p, p))
    for i in prange(p):
        for j in range(p):
            total = 0.0
            if j != i:
                for q in range(SOURCES_PER_PATCH):
                    s = SOURCES_PER_PATCH * j + q
                    dx, dy, dz = tx[i] - sx[s], ty[i] - sy[s], tz[i] - sz[s]
                    inv = _inverse_distance(dx, dy, dz)
                    total += weight[s] * (nx[i] * dx + ny[i] * dy + nz[i] * dz) * inv * inv * inv
            block[i, j] = total * INV_FOUR_PI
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


@njit(cache=True)
def three_point_values(tx, ty, tz, sx, sy, sz, weight, pairs, out):
    """out[k] = (E_x, E_y, E_z, phi) at target pairs[k, 0] of patch pairs[k, 1]'s three
    sources (weights w), kernel units: what the sums give for a near pair, which the near
    corrections replace."""
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        ex = ey = ez = phi = 0.0
        for q in range(SOURCES_PER_PATCH):
            s = SOURCES_PER_PATCH * j + q
            fx, fy, fz, p = field_terms(weight[s], tx[i] - sx[s], ty[i] - sy[s], tz[i] - sz[s])
            ex, ey, ez, phi = ex + fx, ey + fy, ez + fz, phi + p
        out[k, 0] = ex * INV_FOUR_PI
        out[k, 1] = ey * INV_FOUR_PI
        out[k, 2] = ez * INV_FOUR_PI
        out[k, 3] = phi * INV_FOUR_PI
