"""Random sequential addition of non-overlapping bounding spheres in a box region."""

import numpy as np
from numba import njit


@njit(cache=True)
def place_spheres(radius, region_min, region_max, fixed_position, fixed_radius, max_attempts, seed):
    """Place spheres of the given radii (N,) one after another at uniform random positions with
    each sphere wholly inside [region_min, region_max] and overlapping neither the spheres
    placed before it nor the fixed spheres (F, 3)/(F,). Candidates come from numba's own
    generator seeded with `seed`, so the result is a function of the arguments alone.

    Returns (positions (N, 3), number placed); placement stops at the first sphere that finds
    no free spot in `max_attempts` tries."""
    np.random.seed(seed)
    n = radius.shape[0]
    n_fixed = fixed_radius.shape[0]
    r_max = max(radius.max(), fixed_radius.max() if n_fixed else 0.0)
    edge = 2.0 * r_max
    dims = np.empty(3, dtype=np.int64)
    for k in range(3):
        dims[k] = max(1, int((region_max[k] - region_min[k]) // edge))
    while dims[0] * dims[1] * dims[2] > 4 * (n + n_fixed) + 1000:
        for k in range(3):
            if dims[k] > 1:
                dims[k] = (dims[k] + 1) // 2
    cell_edge = (region_max - region_min) / dims
    total = n + n_fixed
    all_position = np.empty((total, 3))
    all_radius = np.empty(total)
    head = -np.ones(dims[0] * dims[1] * dims[2], dtype=np.int64)
    next_in_cell = -np.ones(total, dtype=np.int64)
    stored = 0

    def cell_index(x):
        idx = np.empty(3, dtype=np.int64)
        for k in range(3):
            c = int(np.floor((x[k] - region_min[k]) / cell_edge[k]))
            idx[k] = min(max(c, 0), dims[k] - 1)
        return idx

    # Fixed spheres near the region are binned (clamped to the border cells), so that any
    # sphere within reach of a candidate lies in the candidate's 3x3x3 block of cells.
    for f in range(n_fixed):
        near = True
        for k in range(3):
            if (
                fixed_position[f, k] + fixed_radius[f] < region_min[k] - edge
                or fixed_position[f, k] - fixed_radius[f] > region_max[k] + edge
            ):
                near = False
        if near:
            all_position[stored] = fixed_position[f]
            all_radius[stored] = fixed_radius[f]
            idx = cell_index(fixed_position[f])
            flat = (idx[0] * dims[1] + idx[1]) * dims[2] + idx[2]
            next_in_cell[stored] = head[flat]
            head[flat] = stored
            stored += 1
    out = np.empty((n, 3))
    candidate = np.empty(3)
    for p in range(n):
        placed = False
        for _ in range(max_attempts):
            fits = True
            for k in range(3):
                lo = region_min[k] + radius[p]
                hi = region_max[k] - radius[p]
                if hi < lo:
                    fits = False
                candidate[k] = lo + (hi - lo) * np.random.random()
            if not fits:
                break
            idx = cell_index(candidate)
            free = True
            for dx in range(-1, 2):
                for dy in range(-1, 2):
                    for dz in range(-1, 2):
                        cx, cy, cz = idx[0] + dx, idx[1] + dy, idx[2] + dz
                        if (
                            cx < 0
                            or cy < 0
                            or cz < 0
                            or cx >= dims[0]
                            or cy >= dims[1]
                            or cz >= dims[2]
                        ):
                            continue
                        s = head[(cx * dims[1] + cy) * dims[2] + cz]
                        while s >= 0 and free:
                            d2 = 0.0
                            for k in range(3):
                                d2 += (candidate[k] - all_position[s, k]) ** 2
                            if d2 < (radius[p] + all_radius[s]) ** 2:
                                free = False
                            s = next_in_cell[s]
            if free:
                out[p] = candidate
                all_position[stored] = candidate
                all_radius[stored] = radius[p]
                flat = (idx[0] * dims[1] + idx[1]) * dims[2] + idx[2]
                next_in_cell[stored] = head[flat]
                head[flat] = stored
                stored += 1
                placed = True
                break
        if not placed:
            return out, p
    return out, n
