"""The octree of kernels/fmm.py's fast multipole method: nodes over two Morton-sorted point
sets (sources and targets), their centres and radii, and the dual traversal that sorts pairs
of nodes into far pairs (M2L) and near pairs (direct sums), from subtree roots (bem/fmm.py).
"""

import numpy as np
from numba import njit, prange

KEY_BITS = 21
"""Bits of the Morton key per axis: the deepest level of the tree."""


@njit(cache=True)
def build_nodes(source_key, target_key, leaf_size, capacity):
    """The octree of two Morton-sorted key arrays (bem/fmm.py). Returns, per node in
    breadth-first order: level, key (the first key of its cube), source and target ranges
    (start, end), first child and child count (children contiguous), parent; and the count."""
    level = np.empty(capacity, dtype=np.int64)
    key = np.empty(capacity, dtype=np.int64)
    source_range = np.empty((capacity, 2), dtype=np.int64)
    target_range = np.empty((capacity, 2), dtype=np.int64)
    first_child = np.full(capacity, -1, dtype=np.int64)
    child_count = np.zeros(capacity, dtype=np.int64)
    parent = np.full(capacity, -1, dtype=np.int64)
    level[0], key[0] = 0, 0
    source_range[0, 0], source_range[0, 1] = 0, source_key.size
    target_range[0, 0], target_range[0, 1] = 0, target_key.size
    count = 1
    node = 0
    while node < count:
        points = (source_range[node, 1] - source_range[node, 0]) + (
            target_range[node, 1] - target_range[node, 0]
        )
        if points > leaf_size and level[node] < KEY_BITS:
            width = np.int64(1) << (3 * (KEY_BITS - level[node] - 1))
            first_child[node] = count
            s_lo, t_lo = source_range[node, 0], target_range[node, 0]
            for octant in range(8):
                lo = key[node] + octant * width
                s_hi, t_hi = source_range[node, 1], target_range[node, 1]
                if octant < 7:  # the last octant's end, 2^63 at the root, would overflow
                    s_hi = s_lo + np.searchsorted(source_key[s_lo:s_hi], lo + width)
                    t_hi = t_lo + np.searchsorted(target_key[t_lo:t_hi], lo + width)
                if s_hi > s_lo or t_hi > t_lo:
                    if count == capacity:
                        return (
                            level,
                            key,
                            source_range,
                            target_range,
                            first_child,
                            child_count,
                            parent,
                            -1,
                        )
                    level[count], key[count], parent[count] = level[node] + 1, lo, node
                    source_range[count, 0], source_range[count, 1] = s_lo, s_hi
                    target_range[count, 0], target_range[count, 1] = t_lo, t_hi
                    child_count[node] += 1
                    count += 1
                s_lo, t_lo = s_hi, t_hi
        node += 1
    return level, key, source_range, target_range, first_child, child_count, parent, count


@njit(cache=True, parallel=True)
def node_geometry(source_range, target_range, sources, targets):
    """Each node's centre (N, 3), the middle of the bounding box of its points, and the
    largest distance of its sources and of its targets from it (N,) each (0 if none)."""
    count = source_range.shape[0]
    centre = np.empty((count, 3))
    source_radius = np.zeros(count)
    target_radius = np.zeros(count)
    for n in prange(count):
        lo = np.full(3, np.inf)
        hi = np.full(3, -np.inf)
        for j in range(source_range[n, 0], source_range[n, 1]):
            for a in range(3):
                lo[a] = min(lo[a], sources[j, a])
                hi[a] = max(hi[a], sources[j, a])
        for j in range(target_range[n, 0], target_range[n, 1]):
            for a in range(3):
                lo[a] = min(lo[a], targets[j, a])
                hi[a] = max(hi[a], targets[j, a])
        cx, cy, cz = 0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.5 * (lo[2] + hi[2])
        centre[n, 0], centre[n, 1], centre[n, 2] = cx, cy, cz
        best = 0.0
        for j in range(source_range[n, 0], source_range[n, 1]):
            d = (sources[j, 0] - cx) ** 2 + (sources[j, 1] - cy) ** 2 + (sources[j, 2] - cz) ** 2
            best = max(best, d)
        source_radius[n] = np.sqrt(best)
        best = 0.0
        for j in range(target_range[n, 0], target_range[n, 1]):
            d = (targets[j, 0] - cx) ** 2 + (targets[j, 1] - cy) ** 2 + (targets[j, 2] - cz) ** 2
            best = max(best, d)
        target_radius[n] = np.sqrt(best)
    return centre, source_radius, target_radius


@njit(cache=True)
def _walk(root, centre, source_radius, target_radius, source_range, target_range,
          first_child, child_count, theta, direct_limit, far, near, fill):  # fmt: skip
    """Dual traversal of (root, tree root): counts the far (M2L) and near (direct) pairs of
    target nodes under root, or, when fill, also writes them into far and near (each (K, 2)).
    A far pair whose direct sum is cheaper than direct_limit products goes to near. Depth
    first: the stack holds at most 7 pairs per level of either node, far below its size."""
    stack = np.empty((4096, 2), dtype=np.int64)
    stack[0, 0], stack[0, 1] = root, 0
    top = 1
    far_count, near_count = 0, 0
    while top:
        top -= 1
        t, s = stack[top, 0], stack[top, 1]
        dx = centre[t, 0] - centre[s, 0]
        dy = centre[t, 1] - centre[s, 1]
        dz = centre[t, 2] - centre[s, 2]
        distance = np.sqrt(dx * dx + dy * dy + dz * dz)
        t_leaf, s_leaf = child_count[t] == 0, child_count[s] == 0
        pairs = (source_range[s, 1] - source_range[s, 0]) * (
            target_range[t, 1] - target_range[t, 0]
        )
        if target_radius[t] + source_radius[s] < theta * distance:
            if pairs <= direct_limit:
                if fill:
                    near[near_count, 0], near[near_count, 1] = t, s
                near_count += 1
            else:
                if fill:
                    far[far_count, 0], far[far_count, 1] = t, s
                far_count += 1
            continue
        if (t_leaf and s_leaf) or pairs <= direct_limit:
            if fill:
                near[near_count, 0], near[near_count, 1] = t, s
            near_count += 1
            continue
        if s_leaf or (not t_leaf and target_radius[t] > source_radius[s]):
            for c in range(first_child[t], first_child[t] + child_count[t]):
                if target_range[c, 1] > target_range[c, 0]:
                    stack[top, 0], stack[top, 1] = c, s
                    top += 1
        else:
            for c in range(first_child[s], first_child[s] + child_count[s]):
                if source_range[c, 1] > source_range[c, 0]:
                    stack[top, 0], stack[top, 1] = t, c
                    top += 1
    return far_count, near_count


@njit(cache=True, parallel=True)
def count_pairs(roots, centre, source_radius, target_radius, source_range, target_range,
                first_child, child_count, theta, direct_limit):  # fmt: skip
    """(R,) far and (R,) near pair counts of each subtree root."""
    far = np.zeros(roots.size, dtype=np.int64)
    near = np.zeros(roots.size, dtype=np.int64)
    dummy = np.empty((0, 2), dtype=np.int64)
    for r in prange(roots.size):
        far[r], near[r] = _walk(
            roots[r], centre, source_radius, target_radius, source_range, target_range,
            first_child, child_count, theta, direct_limit, dummy, dummy, False,
        )  # fmt: skip
    return far, near


@njit(cache=True, parallel=True)
def fill_pairs(roots, far_start, near_start, centre, source_radius, target_radius,
               source_range, target_range, first_child, child_count, theta, direct_limit,
               far, near):  # fmt: skip
    """Writes each root's pairs at far_start[r] and near_start[r] of far and near."""
    for r in prange(roots.size):
        _walk(
            roots[r], centre, source_radius, target_radius, source_range, target_range,
            first_child, child_count, theta, direct_limit,
            far[far_start[r] : far_start[r + 1]], near[near_start[r] : near_start[r + 1]], True,
        )  # fmt: skip
