"""What one solve hands to the next: the own-body near corrections of patches that are still
there (bem/own_pairs.py) and the warm start after a change of the refinement pattern
(bem/induced_charge.py)."""

import numpy as np

from edem_cli.bem.induced_charge import InducedCharge
from edem_cli.bem.near import Frames, _differences, operator_corrections
from edem_cli.bem.own_pairs import OwnPairCache
from edem_cli.kernels.quaternion import rotation_matrices

MICRON = 1e-6
SEMI = np.array([[2, 1, 1], [1, 1, 1], [1.5, 1, 0.8]], float) * MICRON
START = np.array([[0, 0, 0], [3.15, 0, 0], [-1.5, 2.3, 0]], float) * MICRON
QUATERNION = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0], [0.1, 0.2, 0.0, 0.97]])
QUATERNION /= np.linalg.norm(QUATERNION, axis=1)[:, None]


def _solver():
    return InducedCharge(
        SEMI,
        np.array([1e-17, -2e-17, 0.0]),
        np.array([3.0, 5.0, 2.0]),
        1.0,
        np.array([1e5, 0, 0]),
        patches_per_unit_sphere=300,
        backend="direct",
    )


def _frames(solver, position):
    bodies = solver.bodies
    shapes = np.array([m.semi_axes for m in bodies.meshes])[bodies.shape]
    return Frames(
        rotation_matrices(QUATERNION[bodies.meshed]),
        position[bodies.meshed],
        bodies.scale,
        1.0 / shapes**2,
    )


def test_kept_own_pair_corrections_equal_fresh_ones_and_the_inertial_frame_sums():
    """After body 1 moves by 2% of its radius (the refinement pattern changes near it), the
    corrections the cache kept and those it computed are bitwise those of an empty cache, most
    own-body pairs are kept, and the normalised-frame values agree with the same integrals done
    in the inertial frame (bem/near.py) to round-off."""
    solver = _solver()
    first = solver.solve(START, QUATERNION)
    moved = START.copy()
    moved[1, 0] -= 0.02 * MICRON
    second = solver.solve(moved, QUATERNION)
    assert second.patches.pattern != first.patches.pattern
    own = (
        second.patches.body[second.corrections.target]
        == second.patches.body[second.corrections.source]
    )
    assert own.sum() > 1000
    assert solver.own_pairs.reused > 0.5 * own.sum()
    assert solver.own_pairs.reused < own.sum()  # the changed zone was integrated again
    frames = _frames(solver, solver._separated(moved, QUATERNION))
    fresh = operator_corrections(second.patches, frames, OwnPairCache())
    np.testing.assert_array_equal(fresh.target, second.corrections.target)
    assert np.array_equal(fresh.normal, second.corrections.normal)
    pairs = np.column_stack((second.corrections.target[own], second.corrections.source[own]))
    field, _ = _differences(second.patches, frames, second.patches.position, pairs)
    inertial = np.einsum("ki,ki->k", second.patches.normal[pairs[:, 0]], field)
    scale = np.abs(inertial).max()
    assert np.abs(second.corrections.normal[own] - inertial).max() <= 1e-9 * scale


def test_warm_start_after_a_pattern_change_takes_the_nearest_old_patch():
    """With the refinement changed, the nearest old patch's density is a better first guess
    than the coarse parents' mean: fewer GMRES iterations to the same solution; a checkpoint
    without patch points (an older edem) falls back to the coarse densities."""
    solver = _solver()
    solver.solve(START, QUATERNION)
    kept = solver.warm_state()
    moved = START.copy()
    moved[1, 0] -= 0.02 * MICRON
    nearest = solver.solve(moved, QUATERNION)

    coarse = _solver()
    older = {k: v for k, v in kept.items() if k not in ("patch_point", "patch_body_start")}
    coarse.restore(older)
    from_parents = coarse.solve(moved, QUATERNION)
    assert nearest.report.converged and from_parents.report.converged
    assert 0 < nearest.report.iterations < from_parents.report.iterations
    scale = np.abs(from_parents.force).max()
    assert np.abs(nearest.force - from_parents.force).max() <= 1e-4 * scale
