"""The octree fast multipole method of kernels/fmm.py: a tree built once for fixed sources and
targets, then sums for any charges.

    tree = FmmTree(sources, targets, own_sources)
    field, potential = tree.sums(charge)     # kernel units: q/(4 pi r), q r/(4 pi r^3)

Every target sums every source except its own, own_sources[i] (T, k) (-1: none). The
error is set by ORDER and THETA (kernels/fmm.py): measured against direct sums over the 3-point
sources of a settled 8-body pile (docs/physics.md section 5.11), the field's error is about
1e-5 of its largest value at ORDER 5 and THETA 0.5.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from edem_cli.kernels import fmm as kernels
from edem_cli.kernels import fmm_tree
from edem_cli.stop import never

ORDER = 6
"""Total order P of the Cartesian expansions at the default GMRES tolerance (1e-4) and looser."""
MAX_ORDER = 12
THETA = 0.5
"""Far-pair criterion: (r_t + r_s) < THETA |c_t - c_s|."""
LEAF_SIZE = 128
"""A node with more sources and targets than this is split."""
DIRECT_LIMIT = 256
"""A pair of nodes with at most this many source-target products sums directly."""
ROOT_TARGETS = 4096
"""Subtree roots (one thread each) hold at most this many targets, or are leaves."""
ROOTS_PER_CALL = 32
"""Subtree roots per kernel call of a product: between calls the product looks at the stop
request."""

_TABLES: dict[int, tuple] = {}


def order_for(tolerance: float) -> int:
    """The expansion order for a solve at this GMRES tolerance: ORDER down to 1e-4, one more
    for each factor of ten below (the error falls about threefold an order), at most
    MAX_ORDER."""
    extra = max(0.0, np.log10(1e-4 / tolerance))
    return int(min(MAX_ORDER, ORDER + np.ceil(extra - 1e-9)))


def _tables(order: int):
    if order not in _TABLES:
        _TABLES[order] = kernels.term_tables(order)
    return _TABLES[order]


@njit(cache=True, parallel=True)
def morton_keys(points, origin, side):
    """(N,) the Morton key of each point in the cube origin + [0, side)^3 (fmm_tree.KEY_BITS
    per axis, x the highest bit of each triple)."""
    cells = 1 << fmm_tree.KEY_BITS
    key = np.empty(points.shape[0], dtype=np.int64)
    for i in prange(points.shape[0]):
        out = np.int64(0)
        for axis in range(3):
            cell = np.int64((points[i, axis] - origin[axis]) / side * cells)
            cell = min(max(cell, 0), cells - 1)
            for b in range(fmm_tree.KEY_BITS):
                out |= ((cell >> b) & 1) << (3 * b + 2 - axis)
        key[i] = out
    return key


class FmmTree:
    """The tree, the far and near pairs of every subtree root, and the sorted points."""

    def __init__(self, sources, targets, own_sources, order=None, theta=None, leaf_size=None,
                 check=never):  # fmt: skip
        order = ORDER if order is None else order
        theta = THETA if theta is None else theta
        leaf_size = LEAF_SIZE if leaf_size is None else leaf_size
        self.check = check
        self.tables = _tables(order)
        everything = np.concatenate((sources, targets))
        origin = everything.min(axis=0)
        side = float((everything.max(axis=0) - origin).max()) * (1.0 + 1e-9) + 1e-300
        source_key = morton_keys(sources, origin, side)
        target_key = morton_keys(targets, origin, side)
        self.source_order = np.argsort(source_key, kind="stable")
        self.target_order = np.argsort(target_key, kind="stable")
        self.sources = np.ascontiguousarray(sources[self.source_order])
        self.targets = np.ascontiguousarray(targets[self.target_order])
        self.source_columns = tuple(np.ascontiguousarray(self.sources[:, k]) for k in range(3))
        self.raw_sources, self.raw_targets = sources, targets
        self.own_sources = np.ascontiguousarray(own_sources, dtype=np.int64)
        source_key, target_key = source_key[self.source_order], target_key[self.target_order]
        capacity = 16 * (sources.shape[0] + targets.shape[0]) // leaf_size + 64
        while True:
            built = fmm_tree.build_nodes(source_key, target_key, leaf_size, capacity)
            if built[-1] > 0:
                break
            capacity *= 2
        count = built[-1]
        level, _, self.source_range, self.target_range, self.first_child, self.child_count, \
            self.parent = (a[:count].copy() for a in built[:-1])  # fmt: skip
        check()
        self.centre, source_radius, target_radius = fmm_tree.node_geometry(
            self.source_range, self.target_range, self.sources, self.targets
        )
        targets_of = self.target_range[:, 1] - self.target_range[:, 0]
        leaf = self.child_count == 0
        small = leaf | (targets_of <= ROOT_TARGETS)
        parent_small = np.zeros(count, dtype=bool)
        parent_small[1:] = small[self.parent[1:]]
        self.roots = np.flatnonzero(small & ~parent_small & (targets_of > 0))
        walk = (
            self.centre, source_radius, target_radius, self.source_range, self.target_range,
            self.first_child, self.child_count, theta, DIRECT_LIMIT,
        )  # fmt: skip
        far_count, near_count = fmm_tree.count_pairs(self.roots, *walk)
        self.far_start = np.concatenate(([0], np.cumsum(far_count)))
        self.near_start = np.concatenate(([0], np.cumsum(near_count)))
        self.far = np.empty((self.far_start[-1], 2), dtype=np.int64)
        self.near = np.empty((self.near_start[-1], 2), dtype=np.int64)
        check()
        fmm_tree.fill_pairs(self.roots, self.far_start, self.near_start, *walk, self.far, self.near)
        self.levels = [np.flatnonzero(level == k) for k in range(int(level.max()) + 1)]
        self.source_leaves = np.flatnonzero(
            leaf & (self.source_range[:, 1] > self.source_range[:, 0])
        )
        self.target_leaves = np.flatnonzero(leaf & (targets_of > 0))

    def sums(self, charge: np.ndarray):
        """Field (T, 3) and potential (T,) at the targets (their given order), kernel units."""
        tab = self.tables
        shift = (tab.shift_big, tab.shift_small, tab.shift_difference, tab.shift_coefficient)
        count = self.centre.shape[0]
        sorted_charge = np.ascontiguousarray(charge[self.source_order], dtype=np.float64)
        multipole = np.zeros((count, tab.terms.shape[0]))
        local = np.zeros((count, tab.terms.shape[0]))
        kernels.leaf_multipoles(
            self.source_leaves, self.centre, self.source_range, self.sources, sorted_charge,
            tab.up_parent, tab.up_axis, tab.inverse_factorial, multipole,
        )  # fmt: skip
        for nodes in reversed(self.levels):
            parents = nodes[self.child_count[nodes] > 0]
            if parents.size:
                kernels.shift_multipoles(
                    parents, self.first_child, self.child_count, self.centre, tab.up_parent,
                    tab.up_axis, *shift, multipole,
                )  # fmt: skip
        field = np.zeros((self.targets.shape[0], 3))
        potential = np.zeros(self.targets.shape[0])
        for lo in range(0, self.roots.size, ROOTS_PER_CALL):
            self.check()
            hi = min(self.roots.size, lo + ROOTS_PER_CALL)
            kernels.far_and_near(
                self.far_start[lo : hi + 1], self.near_start[lo : hi + 1], self.far, self.near,
                self.centre, tab.recurrence_index, tab.recurrence_weight, tab.m2l_sum,
                tab.m2l_count, multipole, local, self.source_range, self.target_range,
                *self.source_columns, self.targets, sorted_charge, field, potential,
            )  # fmt: skip
        for nodes in self.levels[1:]:
            kernels.shift_locals(
                nodes, self.parent, self.centre, tab.up_parent, tab.up_axis, *shift, local
            )
        kernels.evaluate_locals(
            self.target_leaves, self.centre, self.target_range, self.targets, tab.up_parent,
            tab.up_axis, tab.minus_one, tab.inverse_factorial, local, field, potential,
        )  # fmt: skip
        out_field = np.empty_like(field)
        out_potential = np.empty_like(potential)
        out_field[self.target_order] = field
        out_potential[self.target_order] = potential
        kernels.remove_own(
            self.raw_targets, self.own_sources, self.raw_sources,
            np.ascontiguousarray(charge, dtype=np.float64), out_field, out_potential,
        )  # fmt: skip
        return out_field * kernels.INV_FOUR_PI, out_potential * kernels.INV_FOUR_PI
