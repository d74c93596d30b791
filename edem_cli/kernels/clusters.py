"""Two-level sums: a coarse patch's children, or its lumped charges.

A body's sources are grouped by coarse patch (bem/clusters.py; an unrefined body's coarse
patches are their own only children). A body seen from beyond its proxy check sphere
(bem/proxy.py) acts through its upward equivalent charges; otherwise, a target farther than
reach_P from the centre of coarse patch P sees P's children through three lumped charges
(same total charge and in-plane dipole); a closer target sums the children's 3-point sources
one by one. Kernel units as kernels/coulomb.py: field q (r - s)/(4 pi |r - s|^3), potential
q/(4 pi |r - s|). Parallel over targets, each target's sum in a fixed order: the same bits
for any thread count.
"""

from __future__ import annotations

from numba import njit, prange

from edem_cli.kernels.coulomb import INV_FOUR_PI, _inverse_distance, field_terms, store_field

SOURCES_PER_PATCH = 3


@njit(cache=True, fastmath=True, inline="always")
def _normal_term(charge, dx, dy, dz, ax, ay, az):
    inv = _inverse_distance(dx, dy, dz)
    return charge * (ax * dx + ay * dy + az * dz) * inv * inv * inv


@njit(cache=True, parallel=True, fastmath=True)
def cluster_normal_field(
    tx, ty, tz, nx, ny, nz, target_body, target_patch,
    sx, sy, sz, charge, lx, ly, lz, lump_charge, cx, cy, cz, reach2,
    coarse_start, child_start, child, bx, by, bz, proxy_reach2, ux, uy, uz, up_charge, k_up,
    list_start, body_list, out,
):  # fmt: skip
    """out[i] = n_i . field at target i of the bodies body_list[list_start[b]:list_start[b+1]]
    (b = target_body[i]), two-level (module docstring); the target's own patch
    target_patch[i] (or -1) is left out."""
    for i in prange(tx.shape[0]):
        b = target_body[i]
        xi, yi, zi = tx[i], ty[i], tz[i]
        ax, ay, az = nx[i], ny[i], nz[i]
        own = target_patch[i]
        total = 0.0
        for t in range(list_start[b], list_start[b + 1]):
            c = body_list[t]
            if k_up > 0:
                dx, dy, dz = xi - bx[c], yi - by[c], zi - bz[c]
                if dx * dx + dy * dy + dz * dz > proxy_reach2[c]:
                    for q in range(c * k_up, (c + 1) * k_up):
                        total += _normal_term(
                            up_charge[q], xi - ux[q], yi - uy[q], zi - uz[q], ax, ay, az
                        )
                    continue
            for p in range(coarse_start[c], coarse_start[c + 1]):
                dx, dy, dz = xi - cx[p], yi - cy[p], zi - cz[p]
                if dx * dx + dy * dy + dz * dz > reach2[p]:
                    if child_start[p + 1] - child_start[p] == 1 and child[child_start[p]] == own:
                        continue  # an unsplit own patch: its part is the self-term
                    for q in range(SOURCES_PER_PATCH * p, SOURCES_PER_PATCH * (p + 1)):
                        total += _normal_term(
                            lump_charge[q], xi - lx[q], yi - ly[q], zi - lz[q], ax, ay, az
                        )
                else:
                    for k in range(child_start[p], child_start[p + 1]):
                        j = child[k]
                        if j == own:
                            continue
                        for q in range(SOURCES_PER_PATCH * j, SOURCES_PER_PATCH * (j + 1)):
                            total += _normal_term(
                                charge[q], xi - sx[q], yi - sy[q], zi - sz[q], ax, ay, az
                            )
        out[i] = total * INV_FOUR_PI


@njit(cache=True, parallel=True, fastmath=True)
def cluster_field_potential(
    tx, ty, tz, target_body, target_patch,
    sx, sy, sz, charge, lx, ly, lz, lump_charge, cx, cy, cz, reach2,
    coarse_start, child_start, child, bx, by, bz, proxy_reach2, ux, uy, uz, up_charge, k_up,
    list_start, body_list, field, potential,
):  # fmt: skip
    """field (T, 3) and potential (T,) at each target from the bodies of its list, two-level
    (module docstring), leaving out the target's own patch target_patch[i] (or -1)."""
    for i in prange(tx.shape[0]):
        b = target_body[i]
        xi, yi, zi = tx[i], ty[i], tz[i]
        own = target_patch[i]
        ex = ey = ez = phi = 0.0
        for t in range(list_start[b], list_start[b + 1]):
            c = body_list[t]
            if k_up > 0:
                dx, dy, dz = xi - bx[c], yi - by[c], zi - bz[c]
                if dx * dx + dy * dy + dz * dz > proxy_reach2[c]:
                    for q in range(c * k_up, (c + 1) * k_up):
                        fx, fy, fz, f = field_terms(
                            up_charge[q], xi - ux[q], yi - uy[q], zi - uz[q]
                        )
                        ex, ey, ez, phi = ex + fx, ey + fy, ez + fz, phi + f
                    continue
            for p in range(coarse_start[c], coarse_start[c + 1]):
                dx, dy, dz = xi - cx[p], yi - cy[p], zi - cz[p]
                if dx * dx + dy * dy + dz * dz > reach2[p]:
                    if child_start[p + 1] - child_start[p] == 1 and child[child_start[p]] == own:
                        continue
                    for q in range(SOURCES_PER_PATCH * p, SOURCES_PER_PATCH * (p + 1)):
                        fx, fy, fz, f = field_terms(
                            lump_charge[q], xi - lx[q], yi - ly[q], zi - lz[q]
                        )
                        ex, ey, ez, phi = ex + fx, ey + fy, ez + fz, phi + f
                else:
                    for k in range(child_start[p], child_start[p + 1]):
                        j = child[k]
                        if j == own:
                            continue
                        for q in range(SOURCES_PER_PATCH * j, SOURCES_PER_PATCH * (j + 1)):
                            fx, fy, fz, f = field_terms(
                                charge[q], xi - sx[q], yi - sy[q], zi - sz[q]
                            )
                            ex, ey, ez, phi = ex + fx, ey + fy, ez + fz, phi + f
        store_field(field, potential, i, ex, ey, ez, phi, False)
