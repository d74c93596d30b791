"""The preconditioner's near smoother (bem/near_smoother.py) against the assembled operator."""

import numpy as np
import scipy.sparse.linalg

from edem_cli.bem import near_smoother
from edem_cli.bem.induced_charge import InducedCharge
from edem_cli.bem.solve import gmres

SEMI = np.array([1e-3, 5e-4, 5e-4])


def _touching_pairs(pairs: int = 1):
    """Pairs of prolate spheroids side by side, touching (the solve sees them contact_gap
    apart), the pairs 5 mm apart; charges of opposite sign, kt 5 and 3, in a field; coarse
    meshes, direct sums."""
    count = 2 * pairs
    solver = InducedCharge(
        np.tile(SEMI, (count, 1)),
        np.tile([2e-12, -1e-12], pairs),
        np.tile([5.0, 3.0], pairs),
        1.0,
        np.array([0.0, 0.0, 1e5]),
        patches_per_unit_sphere=60,
        tolerance=1e-2,  # the solve only builds the patches and corrections
        backend="direct",
        refine=False,
    )
    solution = solver.solve(_positions(pairs), np.tile([0.0, 0.0, 0.0, 1.0], (count, 1)))
    plan = solver.blocks.plan(solution.patches, solution.corrections)
    return solver, solution, plan


def _positions(pairs: int) -> np.ndarray:
    pair = np.arange(2 * pairs) // 2
    side = np.arange(2 * pairs) % 2  # the second body of each pair, along y
    return np.column_stack((5e-3 * pair, 2.0 * SEMI[1] * side, np.zeros(2 * pairs)))


def _dense(solver, plan) -> np.ndarray:
    """The operator as a matrix: its columns from unit vectors."""
    count = plan.patches.count
    return np.column_stack([plan.apply(solver.backend, e) for e in np.eye(count)])


def test_sparse_system_holds_the_operator_entries_of_close_pairs_across_bodies():
    solver, _, plan = _touching_pairs()
    dense = _dense(solver, plan)
    matrix = plan.smoother.matrix.toarray()
    body = plan.patches.body
    i, j = np.nonzero(matrix)
    off = i != j
    assert off.sum() > 20  # the facing patches of the contact
    assert np.all(body[i[off]] != body[j[off]])  # across bodies only
    scale = np.abs(dense).max()
    assert np.abs(matrix[i, j] - dense[i, j]).max() <= 1e-10 * scale
    # the facing patches couple about as strongly as a patch to itself (module docstring)
    assert np.abs(matrix[i[off], j[off]]).max() >= 0.2 * np.abs(np.diagonal(dense)).min()


def test_preconditioner_is_exact_for_an_unrefined_body_alone():
    solver = InducedCharge(
        SEMI[None, :],
        np.array([1e-12]),
        np.array([4.0]),
        1.0,
        np.array([1e5, 0.0, 0.0]),
        patches_per_unit_sphere=60,
        backend="direct",
    )
    solution = solver.solve(np.zeros((1, 3)), np.array([[0.0, 0.0, 0.0, 1.0]]))
    plan = solver.blocks.plan(solution.patches, solution.corrections)
    dense = _dense(solver, plan)
    x = np.random.default_rng(4).standard_normal(plan.patches.count)
    # exact to the block factors' single precision (bem/solve.py, OwnBlock): measured 1.4e-8
    assert np.abs(plan.precondition(dense @ x) - x).max() <= 1e-6 * np.abs(x).max()


def test_smoother_saves_iterations_at_contact_and_keeps_the_solution():
    solver, _, plan = _touching_pairs()
    rhs = solver._rhs(plan.patches, _positions(1))
    guess = plan.patches.free_density

    def operator(sigma):
        return plan.apply(solver.backend, sigma)

    def block_jacobi(residual):  # the first step alone: the smoother returns what it is given
        smooth, plan.smoother.smooth = plan.smoother.smooth, lambda r, z0: z0
        try:
            return plan.precondition(residual)
        finally:
            plan.smoother.smooth = smooth

    with_smoother = gmres(operator, plan.precondition, rhs, guess, 1e-6)
    without = gmres(operator, block_jacobi, rhs, guess, 1e-6)
    assert with_smoother[1].converged and without[1].converged
    assert with_smoother[1].iterations <= 0.7 * without[1].iterations  # measured 5 and 9
    scale = np.abs(without[0]).max()
    assert np.abs(with_smoother[0] - without[0]).max() <= 1e-4 * scale


def test_contact_zones_factorised_in_batches_solve_as_one(monkeypatch):
    monkeypatch.setattr(near_smoother, "BATCH_ROWS", 5)  # each pair's contact zone alone
    _, _, plan = _touching_pairs(3)
    smoother = plan.smoother
    assert len(smoother.batches) == 3
    values = np.random.default_rng(5).standard_normal(plan.patches.count)
    whole = scipy.sparse.linalg.spsolve(smoother.matrix.tocsc(), values)
    assert np.abs(smoother.solve(values) - whole).max() <= 1e-12 * np.abs(whole).max()
