"""Rebuild bookkeeping (kernels/pair_list.py) against plain dictionary and numpy references."""

import numpy as np
import pytest

from edem_cli.kernels.pair_list import carried_over, csr_views


def random_pairs(rng, particles, count):
    """count distinct pairs i < j of `particles` particles, sorted by (i, j)."""
    i = rng.integers(0, particles - 1, 4 * count)
    j = i + 1 + (rng.integers(0, particles, 4 * count) % (particles - 1 - i))
    keys = np.unique(i * particles + j)[:count]
    rng.shuffle(keys)
    keys = np.sort(keys[:count])
    return np.column_stack([keys // particles, keys % particles]).astype(np.int64)


@pytest.mark.parametrize("seed", range(4))
def test_carried_over_matches_a_dictionary(seed):
    rng = np.random.default_rng(seed)
    particles = 60
    old = random_pairs(rng, particles, 300)
    new = random_pairs(rng, particles, 250)
    tau1, tau2 = rng.random(len(old)), rng.random(len(old))
    history = rng.normal(size=(len(old), 3))
    lookup = {(i, j): k for k, (i, j) in enumerate(old.tolist())}
    got1, got2, got_history = carried_over(new, old, tau1, tau2, history)
    shared = 0
    for p, pair in enumerate(map(tuple, new.tolist())):
        k = lookup.get(pair)
        if k is None:
            assert got1[p] == got2[p] == 0.0 and not got_history[p].any()
        else:
            shared += 1
            assert (got1[p], got2[p]) == (tau1[k], tau2[k])
            assert np.array_equal(got_history[p], history[k])
    assert 20 < shared < len(new)


def test_carried_over_from_and_to_empty_lists():
    empty = np.empty((0, 2), np.int64)
    pairs = np.array([[0, 1], [0, 3], [2, 3]])
    tau1, tau2, history = carried_over(pairs, empty, np.empty(0), np.empty(0), np.empty((0, 3)))
    assert not tau1.any() and not tau2.any() and not history.any() and len(tau1) == 3
    tau1, _, history = carried_over(empty, pairs, np.ones(3), np.ones(3), np.ones((3, 3)))
    assert tau1.shape == (0,) and history.shape == (0, 3)


@pytest.mark.parametrize("seed", range(3))
def test_csr_views_match_numpy_searches(seed):
    rng = np.random.default_rng(seed)
    particles = 80
    pairs = random_pairs(rng, particles, 500)
    start_i, order_j, start_j, slot_j = csr_views(pairs, particles)
    assert np.array_equal(start_i, np.searchsorted(pairs[:, 0], np.arange(particles + 1)))
    expected_order = np.argsort(pairs[:, 1], kind="stable")
    assert np.array_equal(order_j, expected_order)
    assert np.array_equal(
        start_j, np.searchsorted(pairs[expected_order, 1], np.arange(particles + 1))
    )
    assert np.array_equal(order_j[slot_j], np.arange(len(pairs)))
