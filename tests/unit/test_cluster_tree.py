"""The coarse-patch trees (bem/cluster_tree.py) and their octupole moments
(kernels/multipole.py) against brute-force sums (numpy)."""

import numpy as np

from edem_cli.bem.cluster_tree import LEAF_PATCHES, body_trees, shape_tree
from edem_cli.kernels.multipole import MOMENTS, multipole_terms, node_moments


def _brute(target, sources, charge):
    """Field (3,) and potential, kernel units times 4 pi."""
    d = target - sources
    r = np.linalg.norm(d, axis=1)
    return (charge[:, None] * d / r[:, None] ** 3).sum(axis=0), (charge / r).sum()


def test_tree_nodes_partition_their_parents_and_leaves_are_small():
    centres = np.random.default_rng(3).standard_normal((500, 3))
    tree = shape_tree(centres)
    assert sorted(tree.order) == list(range(500))
    assert (tree.lo[0], tree.hi[0]) == (0, 500)
    inner = np.flatnonzero(tree.first >= 0)
    assert np.array_equal(tree.lo[tree.first[inner]], tree.lo[inner])
    assert np.array_equal(tree.hi[tree.first[inner]], tree.lo[tree.second[inner]])
    assert np.array_equal(tree.hi[tree.second[inner]], tree.hi[inner])
    assert np.all(tree.first[inner] > inner) and np.all(tree.second[inner] > inner)
    leaves = tree.first < 0
    assert np.all(tree.hi[leaves] - tree.lo[leaves] <= LEAF_PATCHES)
    assert np.all(tree.second[leaves] < 0)


def test_body_trees_offset_each_body_into_the_global_arrays():
    trees = [
        shape_tree(np.random.default_rng(k).standard_normal((n, 3))) for k, n in ((0, 40), (1, 9))
    ]
    shape = np.array([1, 0, 1])
    start = np.array([0, 9, 49, 58])
    joined = body_trees(shape, start, trees)
    for b, k in enumerate(shape):
        root, t = joined.root[b], trees[k]
        nodes = slice(root, root + t.lo.size)
        assert np.array_equal(joined.lo[nodes], t.lo + start[b])
        assert np.array_equal(joined.order[start[b] : start[b + 1]], t.order + start[b])
        assert np.array_equal(joined.first[nodes], np.where(t.first >= 0, t.first + root, -1))


def test_octupole_expansion_matches_the_direct_sum_to_hexadecapole_order():
    """Moments of sources within rho of the centre, evaluated at distance r: the error falls
    like (rho/r)^4 (relative to the sum of |q|/r, potential, and r times that, field)."""
    rng = np.random.default_rng(7)
    count = 90  # 30 patches of 3 sources, each patch its own coarse patch's only child
    sources = rng.uniform(-1.0, 1.0, (count, 3))
    sources /= np.linalg.norm(sources, axis=1).max()  # rho = 1 about the origin
    charge = rng.uniform(-1.0, 1.0, count)
    patches = count // 3
    moments = np.empty((1, MOMENTS))
    node_moments(
        np.array([0]), np.array([patches]), np.arange(patches), np.arange(patches + 1),
        np.arange(patches), np.zeros(1), np.zeros(1), np.zeros(1),
        *(np.ascontiguousarray(sources[:, k]) for k in range(3)), charge, moments,
    )  # fmt: skip
    assert np.isclose(moments[0, 0], charge.sum())
    assert np.allclose(moments[0, 1:4], charge @ sources)
    assert abs(moments[0, 4] + moments[0, 5] + moments[0, 6]) < 1e-12  # traceless
    errors = []
    for r in (4.0, 8.0, 16.0):
        worst = 0.0
        for direction in rng.standard_normal((20, 3)):
            target = r * direction / np.linalg.norm(direction)
            field, phi = _brute(target, sources, charge)
            *approx_field, approx_phi = multipole_terms(moments, 0, *target)
            scale = np.abs(charge).sum() / r
            worst = max(
                worst,
                abs(approx_phi - phi) / scale,
                np.linalg.norm(np.array(approx_field) - field) * r / scale,
            )
        errors.append(worst)
    for r, error in zip((4.0, 8.0, 16.0), errors):
        assert error < 0.3 * (1.0 / r) ** 4  # without the octupole: 2.6e-3 at r = 4
    assert errors[0] / errors[2] > 0.5 * 4.0**4  # 256x from r = 4 to 16 (67x without O)
