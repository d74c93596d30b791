"""Cell-list search for pairs of bounding spheres that overlap (linear in N).

Space is cut into cubic-ish cells of edge >= 2 max(radius) + pad; each particle is compared
with the later particles of its own cell and those of 13 of its 26 neighbouring cells (the
half shell: each pair of neighbouring cells once). Periodic axes use the minimum image
(with at least three cells along such an axis, else one: with two, the neighbours on either
side would be the same cell).
"""

import numpy as np
from numba import njit, prange

from edem_cli.kernels.contact_pairs import CHUNKS, RUNS
from edem_cli.kernels.pair_list import bucket_order
from edem_cli.kernels.periodic import folded_component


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


@njit(cache=True, inline="always")
def _neighbour_coordinate(c, offset, size, periodic):
    """Cell coordinate c + offset along an axis of size cells, wrapped on a periodic axis;
    -1 where there is none (outside an open axis, or an offset along an axis of one cell,
    whose only cell is c itself)."""
    if offset == 0:
        return c
    if size == 1:
        return -1
    k = c + offset
    if periodic:
        return k + size if k < 0 else (k - size if k >= size else k)
    return k if 0 <= k < size else -1


@njit(cache=True)
def _forward_ranges(cell_index, dims, periodic, start, ranges):
    """The members of the "forward" neighbours of a cell, as ranges of the cell-sorted
    order into ranges (13, 2); returns how many. The forward offsets are the 13 of the 26
    whose (dx, dy, dz) is lexicographically positive, so that every pair of neighbouring
    cells is visited once, from one of the two (a periodic axis has at least 3 cells, so
    +1 and -1 never reach the same cell; an axis of one cell has offset 0 only). Cells
    consecutive in the flat order share a range."""
    cell = (
        cell_index // (dims[1] * dims[2]),
        (cell_index // dims[2]) % dims[1],
        cell_index % dims[2],
    )
    count = 0
    for dx in range(2):
        x = _neighbour_coordinate(cell[0], dx, dims[0], periodic[0])
        if x < 0:
            continue
        for dy in range(-1 if dx > 0 else 0, 2):
            y = _neighbour_coordinate(cell[1], dy, dims[1], periodic[1])
            if y < 0:
                continue
            for dz in range(-1 if (dx > 0 or dy > 0) else 1, 2):
                z = _neighbour_coordinate(cell[2], dz, dims[2], periodic[2])
                if z < 0:
                    continue
                flat = (x * dims[1] + y) * dims[2] + z
                if count > 0 and ranges[count - 1, 1] == start[flat]:
                    ranges[count - 1, 1] = start[flat + 1]
                else:
                    ranges[count, 0] = start[flat]
                    ranges[count, 1] = start[flat + 1]
                    count += 1
    return count


@njit(cache=True)
def _scan_chunks(
    first,
    last,
    sorted_position,
    sorted_radius,
    pad,
    box_length,
    periodic,
    dims,
    sorted_cell,
    order,
    start,
    offset,
    pairs,
    store,
):
    """Count (store False) or write (store True) the pairs within reach found from the
    particles at places first..last-1 (chunks of CHUNKS) of the cell-sorted order: with the
    later members of their own cell and the members of the forward cells (_forward_ranges),
    so each pair once. Counting sets offset[s + 1] to the count of place s; writing puts its
    pairs (lower index first) at rows offset[s].. of pairs (P, 2). sorted_position,
    sorted_radius, sorted_cell: position, radius, cell in the cell-sorted order; order maps
    a place to its particle index.

    Non-periodic axes come with inverse length 0, so the minimum image (folded_component)
    leaves them as they are, and no candidate takes a branch before its outcome."""
    n = sorted_position.shape[0]
    ranges = np.empty((13, 2), dtype=np.int64)
    inverse_box = (
        1.0 / box_length[0] if periodic[0] else 0.0,
        1.0 / box_length[1] if periodic[1] else 0.0,
        1.0 / box_length[2] if periodic[2] else 0.0,
    )
    for c in range(first, last):
        current = -1
        n_ranges = 0
        for place in range(c * n // CHUNKS, (c + 1) * n // CHUNKS):
            cell = sorted_cell[place]
            if cell != current:
                # Particles come in cell order: the ranges change only with the cell.
                n_ranges = _forward_ranges(cell, dims, periodic, start, ranges)
                current = cell
            i = order[place]
            xi, yi, zi = (
                sorted_position[place, 0],
                sorted_position[place, 1],
                sorted_position[place, 2],
            )
            ri = sorted_radius[place] + pad
            row = offset[place] if store else 0
            count = 0
            for m in range(-1, n_ranges):
                lo, hi = (place + 1, start[cell + 1]) if m < 0 else (ranges[m, 0], ranges[m, 1])
                for s in range(lo, hi):
                    d0 = sorted_position[s, 0] - xi
                    d1 = sorted_position[s, 1] - yi
                    d2 = sorted_position[s, 2] - zi
                    d0 = folded_component(d0, box_length[0], inverse_box[0])
                    d1 = folded_component(d1, box_length[1], inverse_box[1])
                    d2 = folded_component(d2, box_length[2], inverse_box[2])
                    reach = ri + sorted_radius[s]
                    if store:
                        if d0 * d0 + d1 * d1 + d2 * d2 < reach * reach:
                            j = order[s]
                            pairs[row + count, 0] = min(i, j)
                            pairs[row + count, 1] = max(i, j)
                            count += 1
                    else:
                        count += d0 * d0 + d1 * d1 + d2 * d2 < reach * reach
            if not store:
                offset[place + 1] = count


@njit(cache=True, parallel=True)
def _scan_parallel(*args):
    """_scan_chunks over the CHUNKS chunks, in RUNS runs of contiguous chunks over the
    threads (each place's rows are fixed by offset, so any thread count writes the same)."""
    for t in prange(RUNS):
        _scan_chunks(t * CHUNKS // RUNS, (t + 1) * CHUNKS // RUNS, *args)


@njit(cache=True)
def _scan_serial(*args):
    """_scan_chunks over the CHUNKS chunks, one thread."""
    _scan_chunks(0, CHUNKS, *args)


@njit(cache=True)
def _sorted(pairs, n):
    """The pairs (P, 2) with first < second, sorted by (first, second): a counting sort by
    the first member (pair_list.bucket_order), then an insertion sort within each bucket (a
    particle has a handful of partners)."""
    begin, order, _ = bucket_order(pairs, 0, n)
    out = np.empty_like(pairs)
    for k in range(pairs.shape[0]):
        out[k, 0] = pairs[order[k], 0]
        out[k, 1] = pairs[order[k], 1]
    for i in range(n):
        for a in range(begin[i] + 1, begin[i + 1]):
            j = out[a, 1]
            b = a - 1
            while b >= begin[i] and out[b, 1] > j:
                out[b + 1, 1] = out[b, 1]
                b -= 1
            out[b + 1, 1] = j
    return out


def sphere_pairs(position, radius, pad, box_min, box_length, periodic, parallel=False):
    """Pairs (P, 2), i < j, of spheres with |r_j - r_i| < r_i + r_j + pad, sorted by (i, j).
    position (N, 3) m; radius (N,) m; box_min, box_length (3,) m (used on periodic axes
    only); periodic (3,) bool; parallel: scan on all threads (the same result as on one).
    Two scans over the particles in cell order, one to count the pairs each finds and one to
    write them at the offsets the counts give; then the sort."""
    n = position.shape[0]
    if n < 2:
        return np.empty((0, 2), dtype=np.int64)
    cell_edge = 2.0 * radius.max() + pad
    dims, cell_of, order, start = _cell_grid(position, box_min, box_length, periodic, cell_edge)
    scan = _scan_parallel if parallel else _scan_serial
    offset = np.zeros(n + 1, dtype=np.int64)
    arguments = (
        np.ascontiguousarray(position[order]),
        np.ascontiguousarray(radius[order]),
        float(pad),
        np.asarray(box_length, dtype=np.float64),
        periodic,
        dims,
        np.ascontiguousarray(cell_of[order]),
        order,
        start,
        offset,
    )
    scan(*arguments, np.empty((0, 2), dtype=np.int64), False)
    np.cumsum(offset, out=offset)
    pairs = np.empty((offset[-1], 2), dtype=np.int64)
    scan(*arguments, pairs, True)
    return _sorted(pairs, n)
