"""Cell-list search for pairs of bounding spheres that overlap (linear in N).

Space is cut into cubic-ish cells of edge >= 2 max(radius) + pad; each particle is compared
with the particles of its own and the 26 neighbouring cells. Periodic axes use the minimum
image (the box must then be at least two cells wide along that axis, else one cell is used).
"""

import numpy as np
from numba import njit


@njit(cache=True)
def minimum_image(d, box_length, periodic):
    """Fold a separation vector (3,) into the nearest periodic image along periodic axes."""
    out = d.copy()
    for k in range(3):
        if periodic[k]:
            out[k] -= box_length[k] * np.round(d[k] / box_length[k])
    return out


@njit(cache=True)
def _cell_grid(position, box_min, box_length, periodic, cell_edge):
    n = position.shape[0]
    lo = np.empty(3)
    dims = np.empty(3, dtype=np.int64)
    for k in range(3):
        if periodic[k]:
            lo[k] = box_min[k]
            count = int(box_length[k] // cell_edge)
            dims[k] = count if count >= 3 else 1
        else:
            lo[k] = position[:, k].min() if n else 0.0
            span = (position[:, k].max() - lo[k]) if n else 0.0
            dims[k] = max(1, min(int(span // cell_edge) + 1, 1 << 20))
    # Keep the dense grid bounded for very sparse systems. A periodic axis never keeps fewer
    # than 3 cells (its neighbours c - 1 and c + 1 would coincide): it drops to one cell.
    while dims[0] * dims[1] * dims[2] > 8 * n + 1000:
        for k in range(3):
            if dims[k] > 1:
                dims[k] = (dims[k] + 1) // 2
                if periodic[k] and dims[k] < 3:
                    dims[k] = 1
    edge = np.empty(3)
    for k in range(3):
        if periodic[k]:
            edge[k] = box_length[k] / dims[k]
        else:
            span = (position[:, k].max() - lo[k]) if n else 0.0
            edge[k] = max(cell_edge, span / dims[k] * (1.0 + 1e-12))
    cell_of = np.empty(n, dtype=np.int64)
    for p in range(n):
        flat = 0
        for k in range(3):
            c = int(np.floor((position[p, k] - lo[k]) / edge[k]))
            if periodic[k]:
                c %= dims[k]
            else:
                c = min(max(c, 0), dims[k] - 1)
            flat = flat * dims[k] + c
        cell_of[p] = flat
    order = np.argsort(cell_of, kind="mergesort")
    start = np.zeros(dims[0] * dims[1] * dims[2] + 1, dtype=np.int64)
    for p in range(n):
        start[cell_of[p] + 1] += 1
    for c in range(dims[0] * dims[1] * dims[2]):
        start[c + 1] += start[c]
    return dims, cell_of, order, start


@njit(cache=True)
def _scan(position, radius, pad, box_length, periodic, dims, cell_of, order, start, pairs,
          store):
    """Count (store False) or write (store True) the pairs i < j within reach. Scalar code:
    no array is allocated per particle or per candidate."""
    count = 0
    neighbour = np.empty(27, dtype=np.int64)
    inverse_box = np.empty(3)
    for k in range(3):
        inverse_box[k] = 1.0 / box_length[k]
    for i in range(position.shape[0]):
        cell = (cell_of[i] // (dims[1] * dims[2]), (cell_of[i] // dims[2]) % dims[1],
                cell_of[i] % dims[2])
        n_neighbours = 0
        for dx in range(-1, 2):
            for dy in range(-1, 2):
                for dz in range(-1, 2):
                    shift = (dx, dy, dz)
                    valid = True
                    flat = 0
                    for k in range(3):
                        c = cell[k] + shift[k]
                        if dims[k] == 1 and shift[k] != 0:
                            valid = False
                        elif periodic[k]:
                            c %= dims[k]
                        elif c < 0 or c >= dims[k]:
                            valid = False
                        flat = flat * dims[k] + c
                    if valid:
                        neighbour[n_neighbours] = flat
                        n_neighbours += 1
        xi, yi, zi, ri = position[i, 0], position[i, 1], position[i, 2], radius[i]
        for m in range(n_neighbours):
            cell_index = neighbour[m]
            for s in range(start[cell_index], start[cell_index + 1]):
                j = order[s]
                if j <= i:
                    continue
                d0 = position[j, 0] - xi
                d1 = position[j, 1] - yi
                d2 = position[j, 2] - zi
                if periodic[0]:
                    d0 -= box_length[0] * np.floor(d0 * inverse_box[0] + 0.5)
                if periodic[1]:
                    d1 -= box_length[1] * np.floor(d1 * inverse_box[1] + 0.5)
                if periodic[2]:
                    d2 -= box_length[2] * np.floor(d2 * inverse_box[2] + 0.5)
                reach = ri + radius[j] + pad
                if d0 * d0 + d1 * d1 + d2 * d2 < reach * reach:
                    if store:
                        pairs[count, 0] = i
                        pairs[count, 1] = j
                    count += 1
    return count


@njit(cache=True)
def sphere_pairs(position, radius, pad, box_min, box_length, periodic):
    """Pairs (P, 2), i < j, of spheres with |r_j - r_i| < r_i + r_j + pad, in order of i then
    of cell. position (N, 3) m; radius (N,) m; box_min, box_length (3,) m (used on periodic
    axes only); periodic (3,) bool."""
    n = position.shape[0]
    empty = np.empty((0, 2), dtype=np.int64)
    if n < 2:
        return empty
    cell_edge = 2.0 * radius.max() + pad
    dims, cell_of, order, start = _cell_grid(position, box_min, box_length, periodic,
                                             cell_edge)
    total = _scan(position, radius, pad, box_length, periodic, dims, cell_of, order, start,
                  empty, False)
    pairs = np.empty((total, 2), dtype=np.int64)
    _scan(position, radius, pad, box_length, periodic, dims, cell_of, order, start, pairs, True)
    return pairs
