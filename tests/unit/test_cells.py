"""Cell-list broad phase (kernels/cells.py) against a brute-force O(N^2) minimum-image search."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from edem_cli.kernels.cells import sphere_pairs
from edem_cli.kernels.periodic import minimum_image


def brute_force_pairs(position, radius, pad, box_length, periodic):
    """Every i < j with |minimum-image(r_j - r_i)| < r_i + r_j + pad, as a sorted list
    (all N^2 separations, folded axis by axis)."""
    n = position.shape[0]
    d = position[None, :, :] - position[:, None, :]
    length = np.where(periodic, box_length, 1.0)
    d = np.where(periodic, d - length * np.round(d / length), d)
    reach = radius[:, None] + radius[None, :] + pad
    hit = (np.einsum("ijk,ijk->ij", d, d) < reach**2) & np.triu(np.ones((n, n), bool), 1)
    return sorted(zip(*map(np.ndarray.tolist, np.nonzero(hit))))


def cell_pairs(position, radius, pad, box_min, box_length, periodic, parallel=False):
    """sphere_pairs as a list, checked to be sorted by (i, j) with i < j and no repeats."""
    pairs = sphere_pairs(position, radius, pad, box_min, box_length, periodic, parallel)
    assert pairs.ndim == 2 and pairs.shape[1] == 2
    listed = list(map(tuple, pairs.tolist()))
    assert all(i < j for i, j in listed)
    assert all(a < b for a, b in itertools.pairwise(listed)), "not sorted, or a pair twice"
    return listed


PERIODIC_FLAGS = [
    (False, False, False),
    (True, True, True),
    (True, False, False),
    (False, True, True),
    (True, False, True),
]


@pytest.mark.parametrize("periodic", PERIODIC_FLAGS)
@pytest.mark.parametrize("seed", range(4))
def test_sphere_pairs_equals_brute_force(periodic, seed):
    rng = np.random.default_rng(seed)
    n = 300
    box_min = np.array([-1.0, 0.5, 2.0])
    box_length = np.array([6.0, 4.0, 5.0])
    periodic = np.array(periodic)
    position = box_min + box_length * rng.random((n, 3))
    radius = rng.uniform(0.05, 0.25, n)
    pad = 0.03
    got = cell_pairs(position, radius, pad, box_min, box_length, periodic)
    assert got == brute_force_pairs(position, radius, pad, box_length, periodic)
    assert len(got) > 50


@pytest.mark.parametrize("n", [0, 1, 2])
@pytest.mark.parametrize("periodic", PERIODIC_FLAGS)
def test_sphere_pairs_tiny_n(n, periodic):
    periodic = np.array(periodic)
    box_min, box_length = np.zeros(3), np.full(3, 1.0)
    position = np.array([[0.05, 0.5, 0.5], [0.95, 0.5, 0.5]])[:n]
    radius = np.full(n, 0.1)
    got = cell_pairs(position, radius, 0.0, box_min, box_length, periodic)
    expected = brute_force_pairs(position, radius, 0.0, box_length, periodic)
    assert got == expected
    if n == 2:
        # Separated by 0.9 directly, by 0.1 through the periodic x boundary.
        assert got == ([(0, 1)] if periodic[0] else [])


@pytest.mark.parametrize("periodic", PERIODIC_FLAGS)
@pytest.mark.parametrize("seed", range(3))
def test_sphere_pairs_narrow_periodic_box(periodic, seed):
    """A periodic box only a little wider than four radii: pairs across every face."""
    rng = np.random.default_rng(100 + seed)
    r = 0.5
    box_length = np.array([4.05 * r, 4.2 * r, 4.5 * r])
    box_min = np.array([0.3, -1.0, 0.0])
    periodic = np.array(periodic)
    n = 12
    position = box_min + box_length * rng.random((n, 3))
    radius = np.full(n, r)
    for pad in (0.0, 0.01):
        got = cell_pairs(position, radius, pad, box_min, box_length, periodic)
        assert got == brute_force_pairs(position, radius, pad, box_length, periodic)


@settings(max_examples=60, deadline=None)
@given(
    st.integers(0, 40),
    st.integers(0, 10**6),
    st.tuples(st.booleans(), st.booleans(), st.booleans()),
    st.floats(0.0, 0.2),
)
def test_sphere_pairs_hypothesis(n, seed, periodic, pad):
    rng = np.random.default_rng(seed)
    box_min = rng.normal(size=3)
    box_length = rng.uniform(2.2, 8.0, 3)
    periodic = np.array(periodic)
    position = box_min + box_length * rng.random((n, 3))
    # Points may sit outside the periodic box (unwrapped coordinates) as well.
    position += rng.integers(-1, 2, (n, 3)) * box_length * periodic
    radius = rng.uniform(0.05, 0.5, n)
    got = cell_pairs(position, radius, pad, box_min, box_length, periodic)
    assert got == brute_force_pairs(position, radius, pad, box_length, periodic)


def test_sphere_pairs_sparse_cloud_open_box():
    """A few clusters spread over a huge open region (the dense grid gets coarsened)."""
    rng = np.random.default_rng(9)
    centres = rng.uniform(-1000.0, 1000.0, (5, 3))
    position = np.concatenate([c + rng.normal(size=(20, 3)) for c in centres])
    radius = rng.uniform(0.2, 0.6, len(position))
    periodic = np.zeros(3, dtype=bool)
    got = cell_pairs(position, radius, 0.0, np.zeros(3), np.ones(3), periodic)
    assert got == brute_force_pairs(position, radius, 0.0, np.ones(3), periodic)
    assert len(got) > 20


def test_sphere_pairs_no_duplicates_when_periodic_axis_is_coarsened():
    """Periodic x (3.5 cell edges -> 3 cells), open y and z spread far apart, few particles:
    the product of cell counts exceeds 8 N + 1000, so every axis is halved and periodic x ends
    with 2 cells. The pair list must still equal the brute-force set, each pair once."""
    rng = np.random.default_rng(1)
    n = 40
    r = 0.5
    box_length = np.array([3.5, 1.0, 1.0])
    periodic = np.array([True, False, False])
    position = np.column_stack(
        [rng.uniform(0, 3.5, n), rng.uniform(0, 30, n), rng.uniform(0, 30, n)]
    )
    position[:20, 1:] = rng.uniform(0, 2, (20, 2))  # a cluster, so that pairs exist
    radius = np.full(n, r)
    pairs = sphere_pairs(position, radius, 0.0, np.zeros(3), box_length, periodic)
    expected = brute_force_pairs(position, radius, 0.0, box_length, periodic)
    assert len(expected) > 10
    listed = list(map(tuple, pairs.tolist()))
    assert set(listed) == set(expected)  # the right pairs are found ...
    assert len(listed) == len(set(listed)), "duplicate pairs"  # ... but some of them twice


def test_sphere_pairs_no_duplicates_all_periodic_elongated_box():
    rng = np.random.default_rng(2)
    n = 60
    box_length = np.array([3.2, 3.2, 220.0])  # 3 x 3 x 220 cells of edge 1 > 8 n + 1000
    periodic = np.array([True, True, True])
    position = box_length * rng.random((n, 3))
    position[:, 2] *= 0.02  # crowd them so that pairs exist
    radius = np.full(n, 0.5)
    pairs = sphere_pairs(position, radius, 0.0, np.zeros(3), box_length, periodic)
    expected = brute_force_pairs(position, radius, 0.0, box_length, periodic)
    assert len(expected) > 10
    listed = list(map(tuple, pairs.tolist()))
    assert set(listed) == set(expected)  # the right pairs are found ...
    assert len(listed) == len(set(listed)), "duplicate pairs"  # ... but some of them twice


@pytest.mark.parametrize(
    "periodic", [(True, True, True), (False, False, False), (True, False, True)]
)
def test_sphere_pairs_parallel_equals_serial_and_brute_force(periodic):
    """Enough particles for the parallel scan of the pipeline (which runs it from 512), in
    a dense packing like a pour's: the same array on all threads as on one."""
    rng = np.random.default_rng(5)
    n = 1500
    box_min, box_length = np.array([0.0, -2.0, 1.0]), np.array([6.0, 5.0, 5.0])
    periodic = np.array(periodic)
    position = box_min + box_length * rng.random((n, 3))
    radius = rng.uniform(0.2, 0.45, n)
    serial = sphere_pairs(position, radius, 0.05, box_min, box_length, periodic)
    parallel = sphere_pairs(position, radius, 0.05, box_min, box_length, periodic, True)
    assert np.array_equal(serial, parallel)
    got = cell_pairs(position, radius, 0.05, box_min, box_length, periodic, True)
    assert got == brute_force_pairs(position, radius, 0.05, box_length, periodic)
    assert len(got) > 3 * n


def test_minimum_image():
    box = np.array([2.0, 3.0, 4.0])
    d = np.array([1.9, -2.0, 3.0])
    np.testing.assert_allclose(
        minimum_image(d, box, np.array([True, True, False])), [-0.1, 1.0, 3.0], atol=1e-15
    )
    np.testing.assert_allclose(minimum_image(d, box, np.array([False, False, False])), d)
