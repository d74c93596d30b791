"""The Coulomb backends of edem_cli.bem (direct, fmm, proxy) against an independent reference:
pairwise sums typed out here, and a dense LU solve of the docs/physics.md section 5 system written
from scratch (electrostatics_helpers.dense_reference) on edem's own patch set.

BUG found (up to commit 6887c16; fixed in 164cabf while these tests were written):
edem_cli/bem/backends.py FmmBackend._all and FmmBackend.field_at divided fmm3dpy's potential
and gradient by 4 pi, but fmm3dpy 2.1.0 already uses the kernel 1/(4 pi r) (its lfmm3d
docstring): every fmm field and potential was 4 pi too small (off by 1 - 1/(4 pi) = 0.92), and
on the 6-body case below forces differed from direct by 0.23-0.51, torques by 0.90, the energy
by 0.12-0.16. With the fix fmm agrees with direct to ~4e-12; these tests fail without it.
"""

import numpy as np
import pytest
from electrostatics_helpers import (
    EPS0,
    MM,
    dense_reference,
    random_quaternions,
    report,
    separated_ellipsoids,
    solve,
)

from edem_cli.bem.backends import DirectBackend, FmmBackend
from edem_cli.bem.registry import BACKENDS

KM = 1.5
FIELD = np.array([1.0e5, -2.0e5, 5.0e4])


def multi_body_case():
    """Five charged dielectric ellipsoids and one point charge (a sphere with kappa_p =
    kappa_m), random sizes, orientations, charges and permittivities, bounding spheres
    0.3 mm apart."""
    rng = np.random.default_rng(17)
    semi, centres = separated_ellipsoids(6, seed=7)
    semi[5] = 1e-7
    charge = rng.uniform(-1.0, 1.0, 6) * 1e-12
    perm = rng.uniform(2.0, 6.0, 6)
    perm[5] = KM
    return semi, charge, perm, centres, random_quaternions(6, 3)


APPROXIMATE = ("proxy", "octree")
"""The backends whose sums are expansions at the solve's tolerance (the others: exact, or
fmm3dpy at 1e-9)."""


@pytest.fixture(scope="module")
def all_backends():
    semi, charge, perm, centres, quats = multi_body_case()
    return {
        backend: solve(
            semi,
            charge,
            perm,
            KM,
            FIELD,
            centres,
            quats,
            backend=backend,
            patches_per_unit_sphere=150,
        )[1]
        for backend in BACKENDS.names()
    }


def _pairwise(targets, target_body, sources, charge, source_body):
    """Field (T, 3) and potential (T,) at each target from all sources of other bodies, in
    kernel units q/(4 pi r), summed the obvious way."""
    diff = targets[:, None, :] - sources[None, :, :]
    dist = np.linalg.norm(diff, axis=2)
    weight = charge[None, :] * (target_body[:, None] != source_body[None, :])
    field = np.einsum("ijk,ij->ik", diff, weight / (4 * np.pi * dist**3))
    return field, (weight / (4 * np.pi * dist)).sum(axis=1)


@pytest.mark.parametrize("backend", ["direct", "fmm"])
def test_backend_sums_match_pairwise_sums(backend):
    rng = np.random.default_rng(0)
    sources = rng.normal(size=(600, 3))
    charge = rng.normal(size=600)
    source_body = np.repeat([0, 1, 2], [150, 200, 250])
    start = np.array([0, 150, 350, 600])
    targets = rng.normal(size=(300, 3))
    target_body = rng.integers(0, 3, 300)
    field, potential = _pairwise(targets, target_body, sources, charge, source_body)
    impl = DirectBackend() if backend == "direct" else FmmBackend(1e-10)
    got_field, got_potential = impl.field_potential_others(
        targets, target_body, sources, charge, start
    )
    field_error = np.abs(got_field - field).max() / np.abs(field).max()
    potential_error = np.abs(got_potential - potential).max() / np.abs(potential).max()
    normal = rng.normal(size=(300, 3))
    got_normal = impl.normal_field(targets, normal, target_body, sources, charge, start)
    normal_error = (
        np.abs(got_normal - np.einsum("ij,ij->i", normal, field)).max() / np.abs(field).max()
    )
    far = rng.normal(size=(50, 3)) + 5.0
    exact_far = np.einsum(
        "tjk,tj->tk",
        far[:, None] - sources[None],
        charge / (4 * np.pi * np.linalg.norm(far[:, None] - sources[None], axis=2) ** 3),
    )
    target_error = (
        np.abs(impl.field_at(far, sources, charge) - exact_far).max() / np.abs(exact_far).max()
    )
    report(
        f"{backend} sums",
        [
            f"field {field_error:.1e}, potential {potential_error:.1e}, normal "
            f"{normal_error:.1e}, field at targets {target_error:.1e}"
        ],
    )
    assert max(field_error, potential_error, normal_error, target_error) < 1e-8


def test_direct_solution_matches_a_dense_solve():
    """Two charged dielectric ellipsoids and a point charge in a field, coarse mesh, no
    refinement: sigma, forces and torques of the direct backend equal a dense LU solve of the
    same equations, written from scratch (electrostatics_helpers.dense_reference), to the
    accuracy of its near integrals (256 pieces against edem's adaptive subdivision). Measured:
    sigma 3.8e-5, force 2.6e-6, torque 1.1e-4 (of the largest)."""
    semi = np.array([[1.2, 1.0, 0.7], [1.0, 0.8, 0.6], [1e-4, 1e-4, 1e-4]]) * MM
    centres = np.array([[0.0, 0.0, 0.0], [2.9, 0.5, 0.2], [0.3, 2.2, -0.4]]) * MM
    quats = np.vstack([random_quaternions(2, 3), [0.0, 0.0, 0.0, 1.0]])
    charge = np.array([1e-12, -0.5e-12, 0.3e-12])
    perm = np.array([3.0, 5.0, KM])
    _, sol = solve(
        semi,
        charge,
        perm,
        KM,
        FIELD,
        centres,
        quats,
        backend="direct",
        patches_per_unit_sphere=150,
        refine=False,
        tolerance=1e-9,
    )
    sigma, force, torque = dense_reference(
        sol, semi[:2], centres[:2], quats[:2], perm[:2] / KM, KM, FIELD, centres[2:], charge[2:]
    )
    errors = (
        np.abs(sol.sigma - sigma).max() / np.abs(sigma).max(),
        np.abs(sol.force[:2] - force).max() / np.abs(force).max(),
        np.abs(sol.torque[:2] - torque).max() / np.abs(torque).max(),
    )
    report(
        f"direct vs dense LU, {sol.patches.count} patches",
        ["sigma {:.1e}, force {:.1e}, torque {:.1e}".format(*errors)],
    )
    assert max(errors) < 5e-4
    # the point charge feels what the dense solution's charges and the field exert on it
    d = centres[2] - sol.patches.source
    e = (
        np.repeat(sigma * sol.patches.area / 3, 3)[:, None]
        * d
        / (4 * np.pi * EPS0 * KM * np.linalg.norm(d, axis=1)[:, None] ** 3)
    )
    expected = charge[2] * (e.sum(axis=0) + FIELD)
    assert np.abs(sol.force[2] - expected).max() < 1e-6 * np.abs(expected).max()


@pytest.mark.slow
@pytest.mark.parametrize("backend", BACKENDS.names())
def test_backends_agree_with_direct_on_a_multi_body_case(all_backends, backend):
    """Every registered backend (bem/registry.py) gives the direct backend's solution: to
    1e-5 for exact sums, to 1e-4 for two-level ones (bem/clusters.py: the lumped coarse
    patches and the tree nodes' moments have errors of quadrupole and hexadecapole order,
    measured 1.2e-5 in force and 2.7e-5 in torque here) and the octree (expansions of order 6
    at the default tolerance, bem/fmm.py: 4.0e-5 in force here)."""
    direct, other = all_backends["direct"], all_backends[backend]
    bound = 1e-4 if backend in APPROXIMATE else 1e-5
    assert direct.report.converged and other.report.converged
    assert direct.patches.count == other.patches.count
    errors = {
        "force": np.abs(direct.force - other.force).max() / np.abs(direct.force).max(),
        "torque": np.abs(direct.torque - other.torque).max() / np.abs(direct.torque).max(),
        "energy": abs(direct.energy - other.energy) / abs(direct.energy),
        "sigma": np.abs(direct.sigma - other.sigma).max() / np.abs(direct.sigma).max(),
    }
    report(
        f"direct vs {backend}, {direct.patches.count} patches",
        [f"{k}: {v:.2e}" for k, v in errors.items()],
    )
    for name, error in errors.items():
        assert error < bound, f"{name} differs by {error:.2e}"
