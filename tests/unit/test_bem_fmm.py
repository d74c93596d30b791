"""The octree fast multipole method (bem/fmm.py, kernels/fmm.py) against the closed form of
1/|R - y| and against direct sums (numpy), and the octree backend's operator against the
direct backend's."""

import itertools

import numba
import numpy as np
import pytest

from edem_cli.bem import fmm
from edem_cli.bem.fmm import FmmTree
from edem_cli.bem.induced_charge import InducedCharge
from edem_cli.bem.layout import build_patches
from edem_cli.bem.near import Frames, operator_corrections
from edem_cli.bem.octree import OctreeBackend
from edem_cli.kernels import fmm as kernels
from edem_cli.kernels.quaternion import from_euler, rotation_matrices


def test_derivatives_sum_to_the_inverse_distance():
    """sum_k A~_k(R) y^k / k! -> 1/|R - y| (Taylor), the error falling as (|y|/|R|)^(P+1)."""
    R, y = np.array([0.7, -0.4, 1.1]), np.array([0.05, 0.08, -0.03])
    exact = 1.0 / np.linalg.norm(R - y)
    errors = []
    for order in (2, 4, 6):
        tables = kernels.term_tables(order)
        count = tables.terms.shape[0]
        derivative, power = np.empty(count + 1), np.empty(count)
        kernels.derivative_coefficients(
            *R, tables.recurrence_index, tables.recurrence_weight, derivative
        )
        kernels.monomials(*y, tables.up_parent, tables.up_axis, power)
        errors.append(abs((derivative[:count] * power * tables.inverse_factorial).sum() - exact))
    ratio = np.linalg.norm(y) / np.linalg.norm(R)
    assert errors[0] < 3 * ratio**3 * exact
    assert errors[2] < 3 * ratio**7 * exact
    assert errors[2] < 1e-3 * errors[0]


def _surface_cloud(count=6000, seed=1):
    """Targets on 12 touching-size spheres and three sources next to each (a patch's)."""
    rng = np.random.default_rng(seed)
    centre = rng.uniform(0, 2.5, (12, 3))
    direction = rng.standard_normal((count, 3))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    targets = centre[rng.integers(0, 12, count)] + 0.5 * direction
    sources = np.repeat(targets, 3, axis=0) + 0.01 * rng.standard_normal((3 * count, 3))
    return targets, sources, rng.standard_normal(3 * count)


def _direct(targets, sources, charge, rows):
    """Field and potential at targets[rows] of all sources but target i's three (numpy)."""
    field, potential = np.empty((rows.size, 3)), np.empty(rows.size)
    for k, i in enumerate(rows):
        keep = np.ones(sources.shape[0], dtype=bool)
        keep[3 * i : 3 * i + 3] = False
        d = targets[i] - sources[keep]
        inverse = 1.0 / np.linalg.norm(d, axis=1)
        potential[k] = (charge[keep] * inverse).sum() / (4 * np.pi)
        field[k] = (charge[keep, None] * d * inverse[:, None] ** 3).sum(axis=0) / (4 * np.pi)
    return field, potential


@pytest.mark.parametrize(
    ("order", "field_bound", "potential_bound"),
    [(3, 3e-4, 6e-3), (5, 6e-5, 6e-4), (7, 1.2e-5, 1e-4)],
)
def test_sums_match_direct_sums(order, field_bound, potential_bound):
    """The error falls by about THETA = 1/2 an order (measured 1.0e-4, 2.1e-5, 3.9e-6 of the
    largest field; the potential, a sum of mixed signs, 2.0e-3, 1.8e-4, 3.3e-5)."""
    targets, sources, charge = _surface_cloud()
    own = np.arange(3 * targets.shape[0]).reshape(-1, 3)
    tree = FmmTree(sources, targets, own, order=order, leaf_size=40)
    assert tree.far.shape[0] > 1000 and tree.roots.size > 1  # far pairs and several roots
    field, potential = tree.sums(charge)
    rows = np.arange(0, targets.shape[0], 20)
    exact_field, exact_potential = _direct(targets, sources, charge, rows)
    assert np.abs(field[rows] - exact_field).max() <= field_bound * np.abs(exact_field).max()
    largest = np.abs(exact_potential).max()
    assert np.abs(potential[rows] - exact_potential).max() <= potential_bound * largest


def test_no_far_pairs_is_exact():
    targets, sources, charge = _surface_cloud(count=1500)
    tree = FmmTree(sources, targets, np.full((targets.shape[0], 1), -1), theta=1e-6)
    assert tree.far.shape[0] == 0
    field, potential = tree.sums(charge)
    d = targets[:, None, :] - sources[None, :, :]
    inverse = 1.0 / np.linalg.norm(d, axis=2)
    exact = np.einsum("ij,ijk->ik", charge[None, :] * inverse**3, d) / (4 * np.pi)
    assert np.abs(field - exact).max() <= 1e-12 * np.abs(exact).max()
    exact_potential = (charge[None, :] * inverse).sum(axis=1) / (4 * np.pi)
    assert np.abs(potential - exact_potential).max() <= 1e-12 * np.abs(exact_potential).max()


def test_octree_operator_matches_direct_with_refined_and_coarse_bodies():
    """SolvePlan.apply with all bodies' sums from the octree equals the direct backend's
    (each body's own part, blocks or own sums, added separately): a touching pair (refined)
    and a distant third body (its coarse mesh and block)."""
    semi = np.array([[1e-3, 5e-4, 5e-4], [6e-4, 6e-4, 6e-4], [8e-4, 4e-4, 4e-4]])
    position = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 5.02e-4 + 6e-4], [6e-3, 0.0, 0.0]])
    quaternion = np.array([from_euler(0.3, 0.2, 0.1), from_euler(0, 0, 0), from_euler(1, 2, 0)])
    charge = np.array([1e-12, -2e-12, 0.5e-12])
    solver = InducedCharge(
        semi, charge, np.array([3.0, 5.0, 2.0]), 1.0, np.zeros(3), patches_per_unit_sphere=200,
        backend="direct",
    )  # fmt: skip
    patches = build_patches(solver.bodies, position, quaternion, charge, refine=True)
    assert patches.refined.tolist() == [True, True, False]
    shapes = np.array([m.semi_axes for m in solver.bodies.meshes])[solver.bodies.shape]
    frames = Frames(rotation_matrices(quaternion), position, solver.bodies.scale, 1 / shapes**2)
    corrections = operator_corrections(patches, frames, solver.own_pairs)
    plan = solver.blocks.plan(patches, corrections)
    sigma = np.random.default_rng(7).standard_normal(patches.count)
    exact = plan.apply(solver.backend, sigma)
    octree = OctreeBackend()
    fast = plan.apply(octree, sigma)
    assert np.abs(fast - exact).max() <= 1e-4 * np.abs(exact).max()


def test_own_body_potential_matches_direct_sums_within_each_body():
    """OctreeBackend.own_body_potential: at each point the potential of its own body's charges
    but its own patch's three (numpy, body by body); an uncharged body gets zeros."""
    rng = np.random.default_rng(5)
    bodies = [_surface_cloud(count=n)[1] for n in (700, 400, 300)]
    points = np.concatenate([b + np.array([3.0 * k, 0.0, 0.0]) for k, b in enumerate(bodies)])
    start = np.cumsum([0] + [b.shape[0] for b in bodies])
    charge = rng.standard_normal(points.shape[0])
    charge[start[2] :] = 0.0
    potential = OctreeBackend(1e-8).own_body_potential(points, start, charge)
    for lo, hi in itertools.pairwise(start):
        d = np.linalg.norm(points[lo:hi, None, :] - points[None, lo:hi, :], axis=2)
        patch = np.arange(hi - lo) // 3
        weight = np.where(patch[:, None] != patch[None, :], charge[None, lo:hi], 0.0)
        exact = (weight / np.where(d > 0, d, 1.0)).sum(axis=1) / (4 * np.pi)
        # order 10 at this tolerance: measured 4.2e-7 of the largest (charges of both signs)
        assert np.abs(potential[lo:hi] - exact).max() <= 2e-6 * max(np.abs(exact).max(), 1e-300)
    assert not potential[start[2] :].any()


def test_same_bits_for_any_thread_count(monkeypatch):
    """Each subtree root's pairs are summed by one thread (kernels/fmm.py): one thread and
    all of them give the same bits (what bitwise resume needs)."""
    monkeypatch.setattr(fmm, "ROOT_TARGETS", 200)  # many roots for this small cloud
    targets, sources, charge = _surface_cloud(count=3000)
    tree = FmmTree(sources, targets, np.arange(3 * targets.shape[0]).reshape(-1, 3), leaf_size=40)
    assert tree.roots.size > 8
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one_field, one_potential = tree.sums(charge)
    finally:
        numba.set_num_threads(threads)
    field, potential = tree.sums(charge)
    assert np.array_equal(field, one_field) and np.array_equal(potential, one_potential)
