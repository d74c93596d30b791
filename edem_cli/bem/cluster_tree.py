"""A tree over each body's coarse patches: the levels above the clusters of bem/clusters.py.

The coarse mesh is fixed in the particle frame, so the tree is built once per shape, in the
normalised frame, by splitting the patch centres at the median of their widest coordinate
until a node holds at most LEAF_PATCHES patches (a k-d tree). Nodes are stored parents
before children; a node's patches are a contiguous range of `order`. A solve places the tree
with its body (centres: the mean of the node's coarse-patch centres), bounds each node's
sources and gives it octupole moments (kernels/multipole.py); the sums then visit a body's
nodes from the root and take a node's moments when the target is beyond its reach, which
makes a target's cost grow with the logarithm of the patch count instead of the count.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LEAF_PATCHES = 2
"""Most coarse patches in a leaf node."""


@dataclass(frozen=True)
class ShapeTree:
    """order (P,) local patch indices; lo, hi (N,) each node's range of order; first,
    second (N,) its children (-1: a leaf). Node 0 is the root."""

    order: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    first: np.ndarray
    second: np.ndarray


def shape_tree(centres: np.ndarray, leaf: int = LEAF_PATCHES) -> ShapeTree:
    """The k-d tree of patch centres (P, 3) (module docstring)."""
    order = np.arange(centres.shape[0])
    lo, hi, first, second = [0], [centres.shape[0]], [-1], [-1]
    pending = [0]
    while pending:
        node = pending.pop()
        a, b = lo[node], hi[node]
        if b - a <= leaf:
            continue
        points = centres[order[a:b]]
        axis = int(np.argmax(points.max(axis=0) - points.min(axis=0)))
        ranked = np.argsort(points[:, axis], kind="stable")
        order[a:b] = order[a:b][ranked]
        middle = (a + b) // 2
        for child_lo, child_hi in ((a, middle), (middle, b)):
            lo.append(child_lo)
            hi.append(child_hi)
            first.append(-1)
            second.append(-1)
            pending.append(len(lo) - 1)
        first[node], second[node] = len(lo) - 2, len(lo) - 1
    return ShapeTree(*(np.array(x, dtype=np.int64) for x in (order, lo, hi, first, second)))


@dataclass(frozen=True)
class BodyTrees:
    """All bodies' trees in one set of arrays: root (B,) each body's root node; lo, hi,
    first, second (N,) as ShapeTree, with order (C,) global coarse-patch indices."""

    root: np.ndarray
    order: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    first: np.ndarray
    second: np.ndarray


def body_trees(shape: np.ndarray, coarse_start: np.ndarray, trees: list[ShapeTree]) -> BodyTrees:
    """The trees of bodies with shape index shape (B,) and coarse patches
    coarse_start[b]:coarse_start[b + 1], from each shape's tree."""

    def per_body(field: str, offset: np.ndarray) -> np.ndarray:
        """Every body's copy of its shape's array `field`, shifted by offset[b]."""
        stacked = np.concatenate([getattr(t, field) for t in trees])
        sizes = np.array([getattr(t, field).size for t in trees], dtype=np.int64)
        begin = np.concatenate(([0], np.cumsum(sizes)[:-1]))[shape]
        count = sizes[shape]
        local = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
        return stacked[np.repeat(begin, count) + local], np.repeat(offset, count)

    node_counts = np.array([t.lo.size for t in trees], dtype=np.int64)[shape]
    root = np.concatenate(([0], np.cumsum(node_counts)[:-1])).astype(np.int64)
    start = np.asarray(coarse_start[:-1], dtype=np.int64)
    out = {}
    for field, offset in (("order", start), ("lo", start), ("hi", start)):
        values, shift = per_body(field, offset)
        out[field] = values + shift
    for field in ("first", "second"):
        values, shift = per_body(field, root)
        out[field] = np.where(values >= 0, values + shift, -1)
    return BodyTrees(root=root, **out)
