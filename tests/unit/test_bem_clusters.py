"""The proxy backend's two-level sums (bem/clusters.py) against exact direct sums, on refined
bodies close enough that a target sees a near body in each of its three ways: through the
body's tree, through its fine upward charges and, from beyond the coarse set's check sphere,
through its coarse ones; a refined body's own sums, which leave out the target's patch from
a range of children summed in one loop; and the energy's own-body term, summed at charged
bodies only."""

import dataclasses

import numpy as np
import pytest

from edem_cli.bem.backends import DirectBackend
from edem_cli.bem.clusters import build_clusters
from edem_cli.bem.forces import electrostatic_forces
from edem_cli.bem.induced_charge import InducedCharge
from edem_cli.bem.layout import build_patches
from edem_cli.bem.near import OperatorCorrections, PairCorrections
from edem_cli.bem.proxy import COARSE_CHECK, NEAR_PROXY_FROM, ProxyBackend
from edem_cli.bem.solve import ShapeBlocks
from edem_cli.kernels.quaternion import from_euler, rotation_matrices

SEMI = np.array([[1e-3, 5e-4, 5e-4], [8e-4, 5e-4, 4e-4], [6e-4, 6e-4, 6e-4], [1e-3, 4e-4, 4e-4]])
POSITION = np.array([[0.0, 0.0, 0.0], [1.65e-3, 0.3e-3, 0.0], [0.2e-3, 1.2e-3, 0.1e-3],
                     [1.2e-3, -0.4e-3, 1.1e-3]])  # fmt: skip


@pytest.fixture(scope="module")
def refined_set():
    """Four charged ellipsoids a fraction of a semi-axis apart (refined near each other), the
    patch set, its clusters and patch charges of a smooth density (as a solved density is:
    the lumps' error bounds assume it) that differs from body to body."""
    rng = np.random.default_rng(5)
    quaternion = np.array([from_euler(*rng.uniform(0, 2 * np.pi, 3)) for _ in range(4)])
    charge = rng.uniform(-1, 1, 4) * 1e-12
    solver = InducedCharge(
        SEMI, charge, np.full(4, 4.0), 1.0, np.zeros(3), patches_per_unit_sphere=200,
        backend="proxy",
    )  # fmt: skip
    position = solver._separated(POSITION, quaternion)
    patches = build_patches(solver.bodies, position, quaternion, charge, True, {})
    assert patches.refined.all() and patches.count > 3 * solver.bodies.coarse_count
    rotation = rotation_matrices(quaternion)
    clusters = build_clusters(solver.bodies, patches, position, rotation, {})
    phase = rng.uniform(0, 2 * np.pi, (4, 3))[patches.body]
    wave = np.sin(patches.position / 4e-4 + phase).sum(axis=1)
    q = (1.0 + 0.5 * wave) * rng.uniform(-1, 1, 4)[patches.body] * patches.area
    return solver, patches, position, clusters, q


def _sums(patches, q):
    return patches.position, patches.body, patches.source, np.repeat(q / 3.0, 3)


def test_the_case_sees_near_bodies_in_all_three_ways(refined_set):
    solver, patches, position, clusters, _ = refined_set
    backend = ProxyBackend()
    backend.prepare(position, solver.radius, clusters)
    ways = set()
    for b in range(4):
        for c in backend.near_body[backend.near_start[b] : backend.near_start[b + 1]]:
            distance = np.linalg.norm(patches.position[patches.body == b] - position[c], axis=1)
            ratio = distance / solver.radius[c]
            ways |= {int(np.searchsorted([NEAR_PROXY_FROM, COARSE_CHECK], r)) for r in ratio}
    assert ways == {0, 1, 2}


def test_two_level_sums_match_direct_sums(refined_set):
    """Field and potential from the other bodies (the force pass) and the normal field (the
    operator's products): the lumps' and moments' errors are of quadrupole and hexadecapole
    order, the upward charges' far smaller. Measured: field 1.1e-4, potential 2.3e-5,
    normal field 1.0e-4 of the largest."""
    solver, patches, position, clusters, q = refined_set
    targets, target_body, sources, charge = _sums(patches, q)
    proxy, direct = ProxyBackend(), DirectBackend()
    proxy.prepare(position, solver.radius, clusters)
    direct.prepare(position, solver.radius)
    start = patches.source_start
    field, potential = proxy.field_potential_others(targets, target_body, sources, charge, start)
    exact_field, exact_potential = direct.field_potential_others(
        targets, target_body, sources, charge, start
    )
    assert np.abs(field - exact_field).max() < 3e-4 * np.abs(exact_field).max()
    assert np.abs(potential - exact_potential).max() < 1e-4 * np.abs(exact_potential).max()
    normal = proxy.normal_field(targets, patches.normal, target_body, sources, charge, start)
    exact = direct.normal_field(targets, patches.normal, target_body, sources, charge, start)
    assert np.abs(normal - exact).max() < 3e-4 * np.abs(exact).max()


def test_a_refined_bodys_own_sums_leave_out_the_targets_patch(refined_set):
    """A refined body's own normal field, two-level (children summed in one loop, the
    target's own patch taken out after) against the direct sum over the other patches
    (measured 5.0e-5 of the largest; left in, the own patch's sources would dominate)."""
    solver, patches, _, clusters, q = refined_set
    sigma = q / patches.area
    empty = OperatorCorrections(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0))
    blocks = ShapeBlocks(solver.bodies)
    two_level = blocks.plan(patches, empty, clusters).own_normal_field(sigma)
    direct = blocks.plan(patches, empty, None).own_normal_field(sigma)
    assert np.abs(two_level - direct).max() < 2e-4 * np.abs(direct).max()


def test_the_energy_with_a_neutral_body_matches_direct_sums(refined_set):
    """The energy's own-body term (a free charge in the potential of its body's bound charge)
    is summed only at charged bodies' sources: with body 1 neutral, two-level and direct
    sums give the same forces and energy (to the two-level sums' error)."""
    solver, patches, position, clusters, q = refined_set
    free = np.where(patches.body == 1, 0.0, patches.free_density)
    neutral_one = dataclasses.replace(patches, free_density=free)
    sigma = free + q / patches.area * 1e-9
    none = np.zeros(0, dtype=np.int64)
    nothing = PairCorrections(
        none, none, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), none, none,
        np.zeros((0, 3)), none, none, np.zeros(0),
    )  # fmt: skip
    results = []
    for backend, groups in ((ProxyBackend(), clusters), (DirectBackend(), None)):
        backend.prepare(position, solver.radius, groups)
        field = np.array([0.0, 0.0, 1e5])
        args = (neutral_one, sigma, nothing, position, np.zeros((0, 3)), np.zeros(0), backend)
        results.append(electrostatic_forces(*args, 8.854e-12, field, clusters=groups))
    (force, _, _, energy), (exact_force, _, _, exact_energy) = results
    assert np.abs(force - exact_force).max() < 1e-4 * np.abs(exact_force).max()
    assert abs(energy - exact_energy) < 1e-5 * abs(exact_energy)
