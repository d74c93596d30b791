"""Case -> initial state (edem_cli/build.py): generated shapes, orientations, seeds, explicit
particles. References: the population shape rule of config/models.py (a b c = r^3, a/b = s,
b/c = f), the Haar measure on SO(3), and the frame conventions of docs/physics.md section 1."""

import copy
import math

import numpy as np
import pytest
from scipy import stats

from edem_cli import derived
from edem_cli.build import build, random_rotations
from edem_cli.config import validate_case
from edem_cli.errors import CaseError
from edem_cli.kernels.quaternion import rotation_matrices

GLASS = {
    "name": "glass",
    "density": 2500.0,
    "youngs_modulus": 1e7,
    "poisson_ratio": 0.25,
    "permittivity": 5.0,
}


def make_case(**sections):
    data = {"name": "unit", "time": {"dt": 1e-5, "steps": 10}, "material": [GLASS]}
    data.update(sections)
    return validate_case(copy.deepcopy(data), "test")


def population(**overrides):
    pop = {
        "count": 200,
        "material": "glass",
        "region": {"min": [0.0, 0.0, 0.0], "max": [0.05, 0.05, 0.05]},
        "radius": {"distribution": "uniform", "min": 4e-4, "max": 6e-4},
        "aspect_ratio": {"distribution": "uniform", "min": 1.0, "max": 3.0},
        "flatness": {"distribution": "uniform", "min": 1.0, "max": 2.0},
        "seed": 7,
    }
    pop.update(overrides)
    return pop


def passive(q):
    e, eta = np.asarray(q[:3], float), float(q[3])
    sk = np.array([[0.0, -e[2], e[1]], [e[2], 0.0, -e[0]], [-e[1], e[0], 0.0]])
    return (eta * eta - e @ e) * np.eye(3) + 2.0 * np.outer(e, e) - 2.0 * eta * sk


# ---------------------------------------------------------------------------------------------
# Population shapes
# ---------------------------------------------------------------------------------------------


def test_population_constant_shape_rule():
    r, s, f = 5e-4, 2.5, 1.6
    state, _ = build(
        make_case(population=[population(radius=r, aspect_ratio=s, flatness=f, count=50)])
    )
    a, b, c = state.semi_axes.T
    np.testing.assert_allclose(a * b * c, r**3, rtol=1e-13)
    np.testing.assert_allclose(a / b, s, rtol=1e-13)
    np.testing.assert_allclose(b / c, f, rtol=1e-13)
    assert np.all(a >= b) and np.all(b >= c)


def test_population_distributed_shape_rule():
    """Per particle the volume-equivalent radius cbrt(abc), a/b and b/c are the draws: they
    must fill their uniform ranges (KS test), not just lie inside them."""
    pop = population(count=1000, region={"min": [0, 0, 0], "max": [0.1, 0.1, 0.1]})
    state, _ = build(make_case(population=[pop]))
    a, b, c = state.semi_axes.T
    radius, aspect, flatness = np.cbrt(a * b * c), a / b, b / c
    for values, lo, hi in ((radius, 4e-4, 6e-4), (aspect, 1.0, 3.0), (flatness, 1.0, 2.0)):
        assert values.min() >= lo * (1 - 1e-12) and values.max() <= hi * (1 + 1e-12)
        assert stats.kstest(values, "uniform", args=(lo, hi - lo)).pvalue > 1e-3


def test_population_mass_and_inertia_follow_the_shape():
    state, _ = build(make_case(population=[population(count=30)]))
    a, b, c = state.semi_axes.T
    m = 4 / 3 * math.pi * a * b * c * 2500.0
    np.testing.assert_allclose(state.mass, m, rtol=1e-13)
    np.testing.assert_allclose(
        state.inertia,
        np.column_stack((m * (b**2 + c**2) / 5, m * (c**2 + a**2) / 5, m * (a**2 + b**2) / 5)),
        rtol=1e-13,
    )


def test_population_particles_inside_region_and_apart():
    pop = population(count=300)
    state, _ = build(make_case(population=[pop]))
    bounding = state.semi_axes.max(axis=1)
    lo, hi = np.zeros(3), np.full(3, 0.05)
    assert np.all(state.position - bounding[:, None] >= lo)
    assert np.all(state.position + bounding[:, None] <= hi)
    d = np.linalg.norm(state.position[:, None] - state.position[None], axis=-1)
    iu = np.triu_indices(len(bounding), 1)
    assert np.all(d[iu] >= (bounding[:, None] + bounding[None])[iu])


def test_population_too_large_for_region_is_a_case_error():
    pop = population(count=50, radius=0.02, aspect_ratio=1.0, flatness=1.0)
    with pytest.raises(CaseError, match="placed only"):
        build(make_case(population=[pop]))


# ---------------------------------------------------------------------------------------------
# Random orientations
# ---------------------------------------------------------------------------------------------


def _check_uniform_rotations(q):
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    r = np.array([passive(x) for x in q])
    n = len(q)
    # E[R] = 0 for the Haar measure; each entry has variance 1/3.
    assert np.abs(r.mean(axis=0)).max() < 5.0 / math.sqrt(3 * n)
    # E[R_ij R_kl] = delta_ik delta_jl / 3.
    second = np.einsum("nij,nkl->ijkl", r, r) / n
    expected = np.einsum("ik,jl->ijkl", np.eye(3), np.eye(3)) / 3.0
    assert np.abs(second - expected).max() < 5.0 * math.sqrt(2 / 9 / n) + 1e-3
    # Direction of the particle z-axis in the inertial frame: R^T e_z = third row of R.
    # Uniform on the sphere: cos(polar angle) ~ U(-1, 1) and azimuth ~ U(-pi, pi).
    z_axis = r[:, 2, :]
    assert stats.kstest(z_axis[:, 2], "uniform", args=(-1.0, 2.0)).pvalue > 1e-3
    azimuth = np.arctan2(z_axis[:, 1], z_axis[:, 0])
    assert stats.kstest(azimuth, "uniform", args=(-math.pi, 2 * math.pi)).pvalue > 1e-3
    # Rotation angle omega in [0, pi] has density (1 - cos omega) / pi (Haar measure).
    angle = 2.0 * np.arccos(np.clip(np.abs(q[:, 3]), 0.0, 1.0))
    assert stats.kstest(angle, lambda w: (w - np.sin(w)) / math.pi).pvalue > 1e-3


def test_random_rotations_are_uniform_on_so3():
    q = random_rotations(np.random.default_rng(12345), 20000)
    assert q.shape == (20000, 4)
    _check_uniform_rotations(q)


def test_random_rotation_check_rejects_a_biased_sampler():
    """The uniformity check itself can fail: normalised uniform-cube quaternions are not
    Haar-distributed."""
    rng = np.random.default_rng(1)
    q = rng.uniform(-1.0, 1.0, (20000, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    with pytest.raises(AssertionError):
        _check_uniform_rotations(q)


def test_population_random_orientations_are_uniform():
    pop = population(
        count=4000,
        radius=2e-4,
        aspect_ratio=2.0,
        flatness=1.0,
        region={"min": [0, 0, 0], "max": [0.1, 0.1, 0.1]},
        seed=3,
    )
    state, _ = build(make_case(population=[pop]))
    _check_uniform_rotations(state.quaternion)


def test_population_aligned_orientation_is_identity():
    state, _ = build(make_case(population=[population(count=20, orientation="aligned")]))
    np.testing.assert_array_equal(state.quaternion, np.tile([0.0, 0.0, 0.0, 1.0], (20, 1)))


# ---------------------------------------------------------------------------------------------
# Seeds
# ---------------------------------------------------------------------------------------------


def test_same_seed_gives_identical_state_different_seed_differs():
    pop = population(count=100, charge={"distribution": "normal", "mean": 0.0, "std": 1e-14})
    s1, _ = build(make_case(population=[pop]))
    s2, _ = build(make_case(population=[pop]))
    for name, value in s1.arrays().items():
        assert np.array_equal(value, s2.arrays()[name]), name
    s3, _ = build(make_case(population=[dict(pop, seed=8)]))
    for name in ("position", "quaternion", "semi_axes", "charge"):
        assert not np.allclose(getattr(s1, name), getattr(s3, name), rtol=1e-6, atol=0.0), name


def test_two_populations_do_not_overlap_each_other_or_explicit_particles():
    explicit = [
        {"material": "glass", "semi_axes": [3e-3, 3e-3, 3e-3], "position": [0.025, 0.025, 0.025]}
    ]
    pops = [population(count=150, seed=1), population(count=150, seed=2)]
    state, _ = build(make_case(particle=explicit, population=pops))
    bounding = state.semi_axes.max(axis=1)
    d = np.linalg.norm(state.position[:, None] - state.position[None], axis=-1)
    iu = np.triu_indices(len(bounding), 1)
    assert np.all(d[iu] >= (bounding[:, None] + bounding[None])[iu])


# ---------------------------------------------------------------------------------------------
# Explicit particles: frames
# ---------------------------------------------------------------------------------------------


def test_explicit_particle_frames_and_rates():
    w_in = [30.0, 1.0, 0.5]
    particles = [
        {
            "material": "glass",
            "semi_axes": [1.5e-3, 1e-3, 5e-4],
            "position": [0, 0, 0],
            "angular_velocity": w_in,
        },
        {
            "material": "glass",
            "semi_axes": [2e-3, 5e-4, 5e-4],
            "position": [0.01, 0, 0],
            "euler": [0.3, 1.1, -0.7],
            "angular_velocity": w_in,
        },
        {
            "material": "glass",
            "semi_axes": [1e-3, 1e-3, 1e-3],
            "position": [0.02, 0, 0],
            "orientation": [0.0, 0.0, 2.0 * 0.3826834, 2.0 * 0.9238795],
            "angular_velocity": w_in,
        },
    ]
    state, sim = build(make_case(particle=particles))
    # Quaternions normalised; the euler one is z-x-z passive.
    np.testing.assert_allclose(np.linalg.norm(state.quaternion, axis=1), 1.0, atol=1e-15)
    phi, theta, psi = 0.3, 1.1, -0.7

    def rz(a):
        return np.array([[math.cos(a), math.sin(a), 0], [-math.sin(a), math.cos(a), 0], [0, 0, 1]])

    def rx(a):
        return np.array([[1, 0, 0], [0, math.cos(a), math.sin(a)], [0, -math.sin(a), math.cos(a)]])

    np.testing.assert_allclose(
        passive(state.quaternion[1]), rz(psi) @ rx(theta) @ rz(phi), atol=1e-14
    )
    # 45 degrees about z: the particle's x axis points along (1, 1, 0)/sqrt(2) inertially.
    np.testing.assert_allclose(
        passive(state.quaternion[2])[0], [math.sqrt(0.5), math.sqrt(0.5), 0.0], atol=1e-7
    )
    # Angular velocity is given in the inertial frame: Omega = R omega_in.
    for k in range(3):
        np.testing.assert_allclose(
            state.omega_body[k], passive(state.quaternion[k]) @ w_in, atol=1e-13
        )
    np.testing.assert_allclose(state.angular_velocity_inertial(), np.tile(w_in, (3, 1)), atol=1e-13)
    assert sim.dt == 1e-5 and sim.steps == 10


def test_auto_dt_is_a_twentieth_of_the_smallest_rayleigh_time():
    particles = [
        {"material": "glass", "semi_axes": [1.5e-3, 1e-3, 5e-4], "position": [0, 0, 0]},
        {"material": "glass", "semi_axes": [2e-3, 2e-3, 2e-3], "position": [0.01, 0, 0]},
    ]
    _, sim = build(make_case(particle=particles, time={"dt": "auto", "duration": 1e-3}))
    shear = 1e7 / (2 * 1.25)
    t_r = math.pi * 5e-4 * math.sqrt(2500.0 / shear) / (0.1631 * 0.25 + 0.8766)
    assert sim.dt == pytest.approx(t_r / 20, rel=1e-13)
    assert sim.steps == math.ceil(1e-3 / sim.dt)


def test_state_energies_closed_form():
    particles = [
        {
            "material": "glass",
            "semi_axes": [3e-3, 2e-3, 1e-3],
            "position": [0, 0, 1.0],
            "velocity": [1.0, 2.0, 2.0],
            "euler": [0.4, 0.9, 2.0],
            "angular_velocity": [3.0, -1.0, 2.0],
        }
    ]
    state, _ = build(make_case(particle=particles))
    m = derived.ellipsoid_mass(np.array([[3e-3, 2e-3, 1e-3]]), np.array([2500.0]))[0]
    assert state.kinetic_energy_translational() == pytest.approx(0.5 * m * 9.0, rel=1e-14)
    # Rotational energy is frame independent: omega_in^T (R^T I R) omega_in / 2.
    r = rotation_matrices(state.quaternion)[0]
    inertia_in = r.T @ np.diag(state.inertia[0]) @ r
    w = np.array([3.0, -1.0, 2.0])
    assert state.kinetic_energy_rotational() == pytest.approx(0.5 * w @ inertia_in @ w, rel=1e-12)
    assert state.gravitational_energy(np.array([0.0, 0.0, -9.81])) == pytest.approx(
        m * 9.81 * 1.0, rel=1e-14
    )
