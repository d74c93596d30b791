"""The Coulomb-sum backends against each other and against brute force (numpy), and the
preconditioned GMRES against a dense solve."""

import numpy as np
import pytest
from scipy.linalg import lu_factor

from edem_cli.bem.backends import DirectBackend, FmmBackend
from edem_cli.bem.induced_charge import InducedCharge
from edem_cli.bem.layout import build_patches
from edem_cli.bem.proxy import ProxyBackend
from edem_cli.bem.registry import BACKENDS
from edem_cli.bem.solve import FactorProduct, OwnBlock, shape_block
from edem_cli.kernels.quaternion import from_euler

SIZE = np.array([1e-3, 5e-4, 5e-4])


def _bodies(count=10, spacing=3.2e-3, seed=2):
    rng = np.random.default_rng(seed)
    side = int(np.ceil(count ** (1 / 3)))
    grid = np.stack(np.meshgrid(*[np.arange(side)] * 3, indexing="ij"), -1).reshape(-1, 3)
    position = grid[:count] * spacing + rng.uniform(-2e-4, 2e-4, (count, 3))
    quaternion = np.array([from_euler(*rng.uniform(0, 2 * np.pi, 3)) for _ in range(count)])
    return np.tile(SIZE, (count, 1)), position, quaternion, rng.uniform(-1, 1, count) * 1e-12


def _brute_force(targets, target_body, sources, charge, source_body):
    """Field (T, 3) and potential (T,) at each target from other bodies' sources (numpy)."""
    d = targets[:, None, :] - sources[None, :, :]
    r = np.linalg.norm(d, axis=2)
    other = target_body[:, None] != source_body[None, :]
    inv = np.where(other, 1.0 / np.where(other, r, 1.0), 0.0)
    field = np.einsum("ij,ijk->ik", charge[None, :] * inv**3, d) / (4 * np.pi)
    return field, (inv * charge[None, :]).sum(axis=1) / (4 * np.pi)


def _sums(patches, q):
    """The backends' arguments for patch charges q: targets, their bodies, the 3-point
    sources with a third of each charge, the sources' start per body."""
    return (
        patches.position,
        patches.body,
        patches.source,
        np.repeat(q / 3.0, 3),
        patches.source_start,
    )


@pytest.fixture(scope="module")
def patch_set():
    semi, position, quaternion, charge = _bodies()
    solver = InducedCharge(
        semi,
        charge,
        np.full(len(charge), 3.0),
        1.0,
        np.zeros(3),
        patches_per_unit_sphere=200,
        backend="direct",
    )
    patches = build_patches(solver.bodies, position, quaternion, charge, refine=False)
    rng = np.random.default_rng(4)
    q = rng.standard_normal(patches.count) * patches.area
    return solver, patches, position, q


def test_direct_matches_brute_force(patch_set):
    _, patches, _, q = patch_set
    targets, target_body, sources, charge, start = _sums(patches, q)
    field, potential = DirectBackend().field_potential_others(
        targets, target_body, sources, charge, start
    )
    pick = np.arange(0, targets.shape[0], 7)  # a sample of the targets, for numpy's memory
    field, potential = field[pick], potential[pick]
    exact_field, exact_potential = _brute_force(
        targets[pick], target_body[pick], sources, charge, np.repeat(patches.body, 3)
    )
    assert np.abs(field - exact_field).max() <= 1e-12 * np.abs(exact_field).max()
    assert np.abs(potential - exact_potential).max() <= 1e-12 * np.abs(exact_potential).max()
    normal = DirectBackend().normal_field(
        targets, patches.normal, target_body, sources, charge, start
    )
    normal = normal[pick]
    exact_normal = np.einsum("ij,ij->i", patches.normal[pick], exact_field)
    assert np.abs(normal - exact_normal).max() <= 1e-12 * np.abs(exact_normal).max()


@pytest.mark.parametrize("backend", ["proxy", "fmm"])
def test_fast_backends_match_direct(patch_set, backend):
    solver, patches, position, q = patch_set
    fast = ProxyBackend() if backend == "proxy" else FmmBackend(1e-9)
    fast.prepare(position[solver.bodies.meshed], solver.radius)
    if backend == "proxy":  # the arrangement must exercise both far levels and near pairs
        assert {0, 1, 2} <= set(np.unique(fast.level))
    args = _sums(patches, q)
    field, potential = fast.field_potential_others(*args)
    exact_field, exact_potential = DirectBackend().field_potential_others(*args)
    assert np.abs(field - exact_field).max() <= 1e-6 * np.abs(exact_field).max()
    assert np.abs(potential - exact_potential).max() <= 1e-6 * np.abs(exact_potential).max()


@pytest.mark.parametrize("backend", BACKENDS.names())
def test_solutions_agree_across_backends(backend):
    semi, position, quaternion, charge = _bodies(count=8, spacing=3.2e-3)
    field = np.array([0.0, 1e5, 0.0])
    results = {}
    for name in ("direct", backend):
        solver = InducedCharge(
            semi,
            charge,
            np.full(len(charge), 4.0),
            1.5,
            field,
            patches_per_unit_sphere=300,
            tolerance=1e-9,
            backend=name,
        )
        results[name] = solver.solve(position, quaternion)
    a, b = results["direct"], results[backend]
    assert a.report.converged and b.report.converged
    # the tree nodes of the clustered sums truncate after the octupole (bem/cluster_tree.py):
    # measured here 1.2e-6 in force, 2.8e-6 in torque, 2.9e-8 in energy; the octree's
    # expansions take order 11 at this tolerance (bem/fmm.py)
    bound = 1e-5 if backend == "proxy" else 1e-6
    assert np.abs(a.force - b.force).max() <= bound * np.abs(a.force).max()
    assert np.abs(a.torque - b.torque).max() <= bound * np.abs(a.torque).max()
    assert abs(a.energy - b.energy) <= bound * abs(a.energy)


@pytest.mark.slow
def test_gmres_matches_dense_solve():
    """The preconditioned, warm-started GMRES solution equals a dense solve of the assembled
    operator (columns from unit vectors), including refined patches."""
    semi, position, quaternion, charge = _bodies(count=2, spacing=3.0e-3)
    solver = InducedCharge(
        semi,
        charge,
        np.array([3.0, 6.0]),
        1.0,
        np.array([2e5, 0, 0]),
        patches_per_unit_sphere=60,
        tolerance=1e-12,
        backend="direct",
    )
    solution = solver.solve(position, quaternion)
    patches = solution.patches
    assert patches.count > solver.bodies.coarse_count  # the close pair was refined
    plan = solver.blocks.plan(patches, solution.corrections)
    dense = np.column_stack([plan.apply(solver.backend, e) for e in np.eye(patches.count)])
    sigma = np.linalg.solve(dense, solver._rhs(patches, position))
    sigma = solver._neutral_bound_charge(patches, sigma)
    assert np.abs(solution.sigma - sigma).max() <= 1e-9 * np.abs(sigma).max()
    again = solver.solve(position, quaternion)  # warm start: converged from the first guess
    assert again.report.iterations <= 1


def test_an_own_block_from_its_factors_equals_the_dense_block():
    """OwnBlock without its dense Nself (the octree backend's) recovers Nself z from the LU
    factors of kbar I + dkappa Nself: shape_block's matrix times z, to the factors' single
    precision."""
    solver = InducedCharge(
        np.array([[9e-4, 3e-4, 3e-4]]), np.array([1e-12]), np.array([5.0]), 1.0, np.zeros(3),
        patches_per_unit_sphere=300, backend="direct",
    )  # fmt: skip
    mesh = solver.bodies.meshes[0]
    block, _ = shape_block(mesh)
    rows = np.random.default_rng(3).standard_normal((5, block.shape[0]))
    for count in (1, 5):  # one body and several
        recovered = OwnBlock(mesh, 5.0, dense=False).product(rows[:count])
        exact = rows[:count] @ block.T
        # measured 8.5e-6 and 9.4e-6: float32 rounding of kbar z + dkappa Nself z, divided
        # by dkappa
        assert np.abs(recovered - exact).max() <= 5e-5 * np.abs(exact).max()


def test_a_product_from_lu_factors_equals_the_matrix_product():
    """FactorProduct on a matrix whose factorisation swaps rows (a zero leading diagonal)."""
    rng = np.random.default_rng(4)
    matrix = rng.standard_normal((40, 40))
    matrix[0, 0] = 0.0
    factors = lu_factor(matrix)
    assert (factors[1] != np.arange(40)).any()
    x = rng.standard_normal((40, 3))
    assert np.abs(FactorProduct(factors)(x) - matrix @ x).max() <= 1e-12 * np.abs(matrix @ x).max()
