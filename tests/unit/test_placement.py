"""Random sequential addition (kernels/placement.py) checked by brute force."""

import numpy as np
import pytest

from edem_cli.kernels.placement import place_spheres

NO_FIXED_POSITION = np.empty((0, 3))
NO_FIXED_RADIUS = np.empty(0)


def assert_valid_packing(position, radius, lo, hi, fixed_position, fixed_radius):
    """Brute force: every sphere wholly inside [lo, hi]; no pair of placed spheres and no
    placed/fixed pair closer than the sum of radii."""
    assert np.all(position - radius[:, None] >= lo - 1e-15)
    assert np.all(position + radius[:, None] <= hi + 1e-15)
    d = np.linalg.norm(position[:, None, :] - position[None, :, :], axis=-1)
    reach = radius[:, None] + radius[None, :]
    iu = np.triu_indices(len(radius), 1)
    assert np.all(d[iu] >= reach[iu]), f"min gap {np.min(d[iu] - reach[iu])}"
    if len(fixed_radius):
        df = np.linalg.norm(position[:, None, :] - fixed_position[None, :, :], axis=-1)
        assert np.all(df >= radius[:, None] + fixed_radius[None, :])


@pytest.mark.parametrize("seed", [0, 1, 12345])
def test_placed_spheres_do_not_overlap_and_lie_inside(seed):
    rng = np.random.default_rng(seed)
    n = 600
    radius = rng.uniform(0.02, 0.06, n)
    lo, hi = np.array([-1.0, 0.0, 0.5]), np.array([1.0, 0.8, 1.5])
    position, placed = place_spheres(radius, lo, hi, NO_FIXED_POSITION, NO_FIXED_RADIUS, 1000, seed)
    assert placed == n
    assert_valid_packing(position, radius, lo, hi, NO_FIXED_POSITION, NO_FIXED_RADIUS)


def test_placement_is_dense_enough_to_exercise_rejection():
    """Volume fraction 0.2 (RSA jams near 0.38): many candidates are rejected, and every
    placed sphere is valid."""
    n = 1500
    r = 0.05
    radius = np.full(n, r)
    side = (n * 4 / 3 * np.pi * r**3 / 0.2) ** (1 / 3)
    lo, hi = np.zeros(3), np.full(3, side)
    position, placed = place_spheres(radius, lo, hi, NO_FIXED_POSITION, NO_FIXED_RADIUS, 5000, 3)
    assert placed == n
    assert_valid_packing(position, radius, lo, hi, NO_FIXED_POSITION, NO_FIXED_RADIUS)


def test_placed_spheres_avoid_fixed_spheres_inside_and_around_the_region():
    rng = np.random.default_rng(4)
    lo, hi = np.zeros(3), np.ones(3)
    # Fixed spheres inside, straddling the faces and outside near the region, of mixed size
    # (one larger than any placed sphere).
    fixed_position = np.concatenate(
        [
            rng.uniform(-0.1, 1.1, (60, 3)),
            [[0.5, 0.5, 0.5]],
            [[1.05, 0.5, 0.5]],
            [[-0.2, -0.2, -0.2]],
        ]
    )
    fixed_radius = np.concatenate([rng.uniform(0.02, 0.08, 60), [0.2, 0.1, 0.3]])
    radius = rng.uniform(0.03, 0.05, 400)
    position, placed = place_spheres(radius, lo, hi, fixed_position, fixed_radius, 2000, 5)
    assert placed == 400
    assert_valid_packing(position, radius, lo, hi, fixed_position, fixed_radius)


def test_placement_is_deterministic_for_a_seed():
    rng = np.random.default_rng(6)
    radius = rng.uniform(0.02, 0.05, 200)
    lo, hi = np.zeros(3), np.ones(3)
    a, na = place_spheres(radius, lo, hi, NO_FIXED_POSITION, NO_FIXED_RADIUS, 1000, 42)
    # Consume numba's generator in between: the result must not depend on its state.
    place_spheres(radius, lo, hi, NO_FIXED_POSITION, NO_FIXED_RADIUS, 1000, 7)
    b, nb = place_spheres(radius, lo, hi, NO_FIXED_POSITION, NO_FIXED_RADIUS, 1000, 42)
    c, nc = place_spheres(radius, lo, hi, NO_FIXED_POSITION, NO_FIXED_RADIUS, 1000, 43)
    assert na == nb == nc == 200
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)


def test_placement_reports_fewer_when_the_region_is_too_small():
    """Eight spheres of radius 0.25 fill a unit cube; a ninth cannot fit in a simple-cubic
    arrangement and random addition places far fewer than 30."""
    radius = np.full(30, 0.25)
    lo, hi = np.zeros(3), np.ones(3)
    position, placed = place_spheres(radius, lo, hi, NO_FIXED_POSITION, NO_FIXED_RADIUS, 500, 1)
    assert 1 <= placed < 30
    # At most 8 non-overlapping spheres of radius 1/4 in a unit cube (centres in [1/4, 3/4]^3
    # pairwise >= 1/2 apart; the half-size cube holds at most 8 such points).
    assert placed <= 8
    assert_valid_packing(
        position[:placed], radius[:placed], lo, hi, NO_FIXED_POSITION, NO_FIXED_RADIUS
    )


def test_placement_sphere_larger_than_region_places_none():
    radius = np.array([0.6, 0.1])
    _, placed = place_spheres(
        radius, np.zeros(3), np.ones(3), NO_FIXED_POSITION, NO_FIXED_RADIUS, 100, 1
    )
    assert placed == 0


def test_placement_positions_are_uniform_in_the_shrunk_region():
    """A single small sphere over many seeds: centres uniform in [lo + r, hi - r]."""
    from scipy import stats

    r = 0.1
    lo, hi = np.array([0.0, 0.0, 0.0]), np.array([1.0, 2.0, 3.0])
    centres = np.array(
        [
            place_spheres(np.array([r]), lo, hi, NO_FIXED_POSITION, NO_FIXED_RADIUS, 10, seed)[0][0]
            for seed in range(2000)
        ]
    )
    for k in range(3):
        p = stats.kstest(centres[:, k], "uniform", args=(lo[k] + r, hi[k] - lo[k] - 2 * r)).pvalue
        assert p > 1e-3
