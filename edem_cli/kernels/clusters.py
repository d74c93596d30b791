"""Cluster sums: a body's tree nodes, its coarse patches' lumped charges, or their children.

A body's sources are grouped by coarse patch (bem/clusters.py; an unrefined body's coarse
patches are their own only children) and its coarse patches by a tree (bem/cluster_tree.py).
A body seen from beyond its proxy check sphere (bem/proxy.py) acts through its upward
equivalent charges (the coarse set beyond that set's own, larger check sphere); otherwise
its tree is visited from the root: a node whose reach the target is beyond acts through its
octupole moments (kernels/multipole.py); in a leaf node, a target farther than reach_P from
the centre of coarse patch P sees P's children through three lumped charges (same total
charge and in-plane dipole); a closer target sums the children's 3-point sources one by one.
The sources come in child order (all of a coarse patch's children's sources in one range:
bem/clusters.py), so that this sum is one loop. Kernel units as kernels/coulomb.py: field
q (r - s)/(4 pi |r - s|^3), potential q/(4 pi |r - s|). Parallel over targets, each target's
sum in a fixed order: the same bits for any thread count.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from edem_cli.kernels.coulomb import field_terms, store_field
from edem_cli.kernels.multipole import multipole_terms

SOURCES_PER_PATCH = 3
STACK = 128
"""Deepest node stack of a visit (a k-d tree of a million patches is 17 levels deep)."""
BLOCK = 64
"""Targets per work-space allocation."""


@njit(cache=True, fastmath=True)
def _cluster_sum(
    xi, yi, zi, b, own, sx, sy, sz, charge, lx, ly, lz, lump_charge, cx, cy, cz, reach2,
    child_start, child, parent, rank, tree, node_centre, node_reach2, moment,
    bx, by, bz, proxy_reach2, ux, uy, uz, up_charge, k_up,
    coarse_reach2, cux, cuy, cuz, coarse_charge, k_coarse, list_start, body_list, stack,
):  # fmt: skip
    """(E_x, E_y, E_z, phi) times 4 pi at (xi, yi, zi), a target of body b, from the bodies
    body_list[list_start[b]:list_start[b + 1]], leaving out patch `own` (or -1)."""
    root, first, second, node_lo, node_hi, order = tree
    ex = ey = ez = phi = 0.0
    for t in range(list_start[b], list_start[b + 1]):
        c = body_list[t]
        if k_up > 0:
            dx, dy, dz = xi - bx[c], yi - by[c], zi - bz[c]
            distance2 = dx * dx + dy * dy + dz * dz
            if distance2 > coarse_reach2[c]:
                for q in range(c * k_coarse, (c + 1) * k_coarse):
                    fx, fy, fz, f = field_terms(
                        coarse_charge[q], xi - cux[q], yi - cuy[q], zi - cuz[q]
                    )
                    ex, ey, ez, phi = ex + fx, ey + fy, ez + fz, phi + f
                continue
            if distance2 > proxy_reach2[c]:
                for q in range(c * k_up, (c + 1) * k_up):
                    fx, fy, fz, f = field_terms(up_charge[q], xi - ux[q], yi - uy[q], zi - uz[q])
                    ex, ey, ez, phi = ex + fx, ey + fy, ez + fz, phi + f
                continue
        top = 1
        stack[0] = root[c]
        while top > 0:
            top -= 1
            n = stack[top]
            dx, dy, dz = xi - node_centre[n, 0], yi - node_centre[n, 1], zi - node_centre[n, 2]
            if dx * dx + dy * dy + dz * dz > node_reach2[n]:
                fx, fy, fz, f = multipole_terms(moment, n, dx, dy, dz)
                ex, ey, ez, phi = ex + fx, ey + fy, ez + fz, phi + f
                continue
            if first[n] >= 0:
                stack[top] = second[n]
                stack[top + 1] = first[n]
                top += 2
                continue
            for k in range(node_lo[n], node_hi[n]):
                p = order[k]
                dx, dy, dz = xi - cx[p], yi - cy[p], zi - cz[p]
                if dx * dx + dy * dy + dz * dz > reach2[p]:
                    if child_start[p + 1] - child_start[p] == 1 and child[child_start[p]] == own:
                        continue  # an unsplit own patch: its part is the self-term
                    for q in range(SOURCES_PER_PATCH * p, SOURCES_PER_PATCH * (p + 1)):
                        fx, fy, fz, f = field_terms(
                            lump_charge[q], xi - lx[q], yi - ly[q], zi - lz[q]
                        )
                        ex, ey, ez, phi = ex + fx, ey + fy, ez + fz, phi + f
                else:
                    # The children's sources are contiguous (child order): one loop without
                    # branches, which the compiler vectorises; the own patch's part is then
                    # taken out again (it is finite: a target is the patch's collocation point
                    # or one of its sources, where the kernel gives zero).
                    lo = SOURCES_PER_PATCH * child_start[p]
                    for q in range(lo, SOURCES_PER_PATCH * child_start[p + 1]):
                        fx, fy, fz, f = field_terms(charge[q], xi - sx[q], yi - sy[q], zi - sz[q])
                        ex, ey, ez, phi = ex + fx, ey + fy, ez + fz, phi + f
                    if own >= 0 and parent[own] == p:
                        at = SOURCES_PER_PATCH * rank[own]
                        for q in range(at, at + SOURCES_PER_PATCH):
                            fx, fy, fz, f = field_terms(
                                charge[q], xi - sx[q], yi - sy[q], zi - sz[q]
                            )
                            ex, ey, ez, phi = ex - fx, ey - fy, ez - fz, phi - f
    return ex, ey, ez, phi


@njit(cache=True, parallel=True, fastmath=True)
def cluster_field_potential(
    tx, ty, tz, target_body, target_patch,
    sx, sy, sz, charge, lx, ly, lz, lump_charge, cx, cy, cz, reach2,
    child_start, child, parent, rank, tree, node_centre, node_reach2, moment,
    bx, by, bz, proxy_reach2, ux, uy, uz, up_charge, k_up,
    coarse_reach2, cux, cuy, cuz, coarse_charge, k_coarse, list_start, body_list,
    field, potential,
):  # fmt: skip
    """field (T, 3) and potential (T,) at each target from the bodies of its list (module
    docstring), leaving out the target's own patch target_patch[i] (or -1)."""
    count = tx.shape[0]
    for block in prange((count + BLOCK - 1) // BLOCK):
        stack = np.empty(STACK, dtype=np.int64)  # work space, once per block of targets
        for i in range(block * BLOCK, min(count, (block + 1) * BLOCK)):
            ex, ey, ez, phi = _cluster_sum(
                tx[i], ty[i], tz[i], target_body[i], target_patch[i],
                sx, sy, sz, charge, lx, ly, lz, lump_charge, cx, cy, cz, reach2,
                child_start, child, parent, rank, tree, node_centre, node_reach2, moment,
                bx, by, bz, proxy_reach2, ux, uy, uz, up_charge, k_up,
                coarse_reach2, cux, cuy, cuz, coarse_charge, k_coarse, list_start, body_list,
                stack,
            )  # fmt: skip
            store_field(field, potential, i, ex, ey, ez, phi, False)
