"""Equivalent-charge far field between bodies (kernel-independent multipole idea, Ying, Biros &
Zorin 2004, applied once per body): the field of a body's patch charges outside a check sphere
is reproduced by K equivalent charges on a sphere just around the body (upward), and the field
of all far bodies inside a body's bounding sphere by K charges on a larger sphere (downward).

Kernel units as in coulomb.py (field q (r - s)/(4 pi |r - s|^3), potential q/(4 pi |r - s|)).
Body b has centre c_b, radius R_b and owns sources start[b]:start[b + 1]; targets (patch
collocation points) name their body in target_body; `unit` (K, 3) are points on the unit
sphere. Each target is summed by one thread in a fixed order.
"""

from numba import njit, prange

from edem_cli.kernels.coulomb import INV_FOUR_PI, _inverse_distance, field_terms, store_field


@njit(cache=True, inline="always")
def _sphere_point(centre, radius, unit, b, k, ratio):
    """c_b + ratio R_b unit_k."""
    r = ratio * radius[b]
    return (
        centre[b, 0] + r * unit[k, 0],
        centre[b, 1] + r * unit[k, 1],
        centre[b, 2] + r * unit[k, 2],
    )


@njit(cache=True, parallel=True, fastmath=True)
def sphere_potential_from_own(x, y, z, charge, start, centre, radius, unit, ratio, out):
    """out[b, k] = potential at c_b + ratio R_b unit_k of body b's own charges."""
    n, k_count = out.shape
    for task in prange(n * k_count):
        b, k = task // k_count, task % k_count
        px, py, pz = _sphere_point(centre, radius, unit, b, k, ratio)
        total = 0.0
        for j in range(start[b], start[b + 1]):
            total += charge[j] * _inverse_distance(px - x[j], py - y[j], pz - z[j])
        out[b, k] = total * INV_FOUR_PI


@njit(cache=True, parallel=True, fastmath=True)
def far_check_potential(
    centre,
    radius,
    unit,
    target_ratio,
    level,
    fine_x,
    fine_y,
    fine_z,
    fine,
    coarse_x,
    coarse_y,
    coarse_z,
    coarse,
    out,
):
    """out[b, k] = potential at c_b + target_ratio R_b unit_k of the equivalent charges of the
    bodies c with level[b, c] = 1 (fine[c], at fine_xyz[c K:(c + 1) K]) or 2 (coarse[c], at
    coarse_xyz[c K2:(c + 1) K2]); level 0 (the body itself, near bodies) is skipped."""
    n, k_count = out.shape
    k_fine, k_coarse = fine.shape[1], coarse.shape[1]
    for task in prange(n * k_count):
        b, k = task // k_count, task % k_count
        px, py, pz = _sphere_point(centre, radius, unit, b, k, target_ratio)
        total = 0.0
        for c in range(n):
            if level[b, c] == 1:
                lo = c * k_fine
                for e in range(k_fine):
                    total += fine[c, e] * _inverse_distance(
                        px - fine_x[lo + e], py - fine_y[lo + e], pz - fine_z[lo + e]
                    )
            elif level[b, c] == 2:
                lo = c * k_coarse
                for e in range(k_coarse):
                    total += coarse[c, e] * _inverse_distance(
                        px - coarse_x[lo + e], py - coarse_y[lo + e], pz - coarse_z[lo + e]
                    )
        out[b, k] = total * INV_FOUR_PI


@njit(cache=True, parallel=True, fastmath=True)
def local_normal_field(x, y, z, nx, ny, nz, body, centre, radius, equivalent, unit, ratio, out):
    """out[i] += n_i . field at target i (of body body[i]) of its body's downward equivalent charges
    equivalent[b, e] at c_b + ratio R_b unit_e."""
    k_count = unit.shape[0]
    for i in prange(x.shape[0]):
        b = body[i]
        r = ratio * radius[b]
        total = 0.0
        for e in range(k_count):
            dx = x[i] - centre[b, 0] - r * unit[e, 0]
            dy = y[i] - centre[b, 1] - r * unit[e, 1]
            dz = z[i] - centre[b, 2] - r * unit[e, 2]
            inv = _inverse_distance(dx, dy, dz)
            total += equivalent[b, e] * (nx[i] * dx + ny[i] * dy + nz[i] * dz) * inv * inv * inv
        out[i] += total * INV_FOUR_PI


@njit(cache=True, parallel=True, fastmath=True)
def local_field_potential(x, y, z, body, centre, radius, equivalent, unit, ratio, field, potential):
    """field (M, 3) and potential (M,) += those of each target's body's downward equivalent
    charges."""
    k_count = unit.shape[0]
    for i in prange(x.shape[0]):
        b = body[i]
        r = ratio * radius[b]
        ex = ey = ez = phi = 0.0
        for e in range(k_count):
            dx = x[i] - centre[b, 0] - r * unit[e, 0]
            dy = y[i] - centre[b, 1] - r * unit[e, 1]
            dz = z[i] - centre[b, 2] - r * unit[e, 2]
            fx, fy, fz, p = field_terms(equivalent[b, e], dx, dy, dz)
            ex, ey, ez, phi = ex + fx, ey + fy, ez + fz, phi + p
        store_field(field, potential, i, ex, ey, ez, phi, True)


@njit(cache=True, parallel=True, fastmath=True)
def near_normal_field(
    tx, ty, tz, nx, ny, nz, target_body, sx, sy, sz, charge, start, near_start, near_body, out
):
    """out[i] = n_i . field at target i of the sources of the bodies near its own
    (near_body[near_start[b]:near_start[b + 1]], own body excluded)."""
    for i in prange(tx.shape[0]):
        b = target_body[i]
        total = 0.0
        for t in range(near_start[b], near_start[b + 1]):
            c = near_body[t]
            for j in range(start[c], start[c + 1]):
                dx, dy, dz = tx[i] - sx[j], ty[i] - sy[j], tz[i] - sz[j]
                inv = _inverse_distance(dx, dy, dz)
                total += charge[j] * (nx[i] * dx + ny[i] * dy + nz[i] * dz) * inv * inv * inv
        out[i] = total * INV_FOUR_PI


@njit(cache=True, parallel=True, fastmath=True)
def near_field_potential(
    tx, ty, tz, target_body, sx, sy, sz, charge, start, near_start, near_body, field, potential
):
    """field (T, 3) and potential (T,) at each target from the sources of the bodies near its
    own."""
    for i in prange(tx.shape[0]):
        b = target_body[i]
        ex = ey = ez = phi = 0.0
        for t in range(near_start[b], near_start[b + 1]):
            c = near_body[t]
            for j in range(start[c], start[c + 1]):
                dx, dy, dz = tx[i] - sx[j], ty[i] - sy[j], tz[i] - sz[j]
                fx, fy, fz, p = field_terms(charge[j], dx, dy, dz)
                ex, ey, ez, phi = ex + fx, ey + fy, ez + fz, phi + p
        store_field(field, potential, i, ex, ey, ez, phi, False)
