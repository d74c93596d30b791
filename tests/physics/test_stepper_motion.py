"""Whole time steps through the real pipeline (validate_case -> build -> Stepper) against
closed-form ballistic motion and energy conservation. No contacts or charges interact here
(the particles are far apart), so the only force is gravity.

Run with `pytest -s` to see the measured errors.
"""

import copy

import numba
import numpy as np
import pytest

from edem_cli.build import build
from edem_cli.config import validate_case
from edem_cli.stepper import Stepper

GLASS = {
    "name": "glass",
    "density": 2500.0,
    "youngs_modulus": 1e7,
    "poisson_ratio": 0.25,
    "permittivity": 5.0,
}

PARTICLES = [
    # asymmetric, tumbling about all three axes (inertial angular velocity)
    {
        "material": "glass",
        "semi_axes": [1.5e-3, 1.0e-3, 0.5e-3],
        "position": [0.01, 0.02, 0.5],
        "velocity": [0.05, 0.1, 0.2],
        "angular_velocity": [30.0, 1.0, 0.5],
    },
    # prolate, Euler-angle orientation, thrown upwards
    {
        "material": "glass",
        "semi_axes": [2.0e-3, 0.5e-3, 0.5e-3],
        "position": [0.1, -0.03, 0.2],
        "euler": [0.3, 1.1, -0.7],
        "velocity": [-0.5, 0.0, 3.0],
        "angular_velocity": [0.0, 5.0, 40.0],
    },
    # sphere at rest, quaternion orientation, no spin
    {
        "material": "glass",
        "semi_axes": [1.0e-3, 1.0e-3, 1.0e-3],
        "position": [-0.2, 0.3, 1.0],
        "orientation": [0.0, 0.0, 0.3826834, 0.9238795],
    },
]


@pytest.fixture(scope="module", autouse=True)
def single_numba_thread():
    """The contact kernels are numba-parallel; for three particles the thread-pool launch
    costs ~1 ms per step on a busy 2-core machine, ~5x the step itself. Results may not depend
    on the thread count (docs/architecture.md, rule 8), so run these long loops on one thread."""
    previous = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(previous)


def make_stepper(gravity, dt=1e-5, steps=10_000, particles=PARTICLES):
    data = {
        "name": "physics",
        "field": {"gravity": list(gravity)},
        "time": {"dt": dt, "steps": steps},
        "material": [GLASS],
        "particle": copy.deepcopy(particles),
    }
    state, sim = build(validate_case(data, "test"))
    stepper = Stepper(state, sim)
    stepper.evaluate_forces()
    return stepper


def ballistic_errors(stepper, x0, v0, g, t):
    """Relative errors against x0 + v0 t + g t^2 / 2 and v0 + g t; each particle's error is
    measured against the size of the terms that build it (|x0| + |v0| t + |g| t^2/2 and
    |v0| + |g| t), the natural scale of accumulated round-off."""
    state = stepper.state
    x_exact = x0 + v0 * t + 0.5 * g * t * t
    v_exact = v0 + g * t
    gn = np.linalg.norm(g)
    x_scale = np.linalg.norm(x0, axis=1) + np.linalg.norm(v0, axis=1) * t + 0.5 * gn * t * t
    v_scale = np.linalg.norm(v0, axis=1) + gn * t
    x_err = np.linalg.norm(state.position - x_exact, axis=1) / x_scale
    v_err = np.linalg.norm(state.velocity - v_exact, axis=1) / np.maximum(v_scale, 1e-300)
    return x_err.max(), v_err.max()


GRAVITY = (0.3, -0.2, -9.81)
STEPS = 10_000
ROUND_OFF_FLOOR = 2.0 * STEPS * 2.0**-53
"""Worst-case systematic round-off of 10^4 sequential additions x += h v (each rounds by up to
half an ulp, in the same direction when the increment is constant): about 2.2e-12."""


@pytest.fixture(scope="module")
def gravity_run():
    """One 10,000-step run under gravity (each Stepper step costs ~1 ms, so the ballistic and
    energy tests share it). Records the energies after every step."""
    stepper = make_stepper(GRAVITY, steps=STEPS)
    state = stepper.state
    x0, v0 = state.position.copy(), state.velocity.copy()
    energies = [stepper.energies()]
    for _ in range(stepper.sim.steps):
        stepper.step()
        energies.append(stepper.energies())
    return stepper, x0, v0, energies


@pytest.fixture(scope="module")
def free_flight_run():
    """10,000 steps without gravity; every particle spins fast about all three axes."""
    particles = copy.deepcopy(PARTICLES)
    for p in particles:
        p["angular_velocity"] = [300.0, -200.0, 150.0]
    stepper = make_stepper((0.0, 0.0, 0.0), steps=STEPS, particles=particles)
    x0, v0, q0 = (
        stepper.state.position.copy(),
        stepper.state.velocity.copy(),
        stepper.state.quaternion.copy(),
    )
    for _ in range(stepper.sim.steps):
        stepper.step()
    return stepper, x0, v0, q0


def test_ballistic_motion_under_gravity(gravity_run):
    stepper, x0, v0, _ = gravity_run
    state, sim = stepper.state, stepper.sim
    g = np.asarray(GRAVITY)
    t = sim.steps * sim.dt
    assert state.step == STEPS
    x_err, v_err = ballistic_errors(stepper, x0, v0, g, t)
    print(
        f"\n[ballistic g={GRAVITY}, {STEPS} steps] rel. position error {x_err:.2e}, "
        f"rel. velocity error {v_err:.2e}"
    )
    # The fall is large compared with the tolerance: |g| t^2/2 = 0.049 m.
    assert np.linalg.norm(state.position - x0 - v0 * t, axis=1).min() > 0.04
    assert x_err < 1e-12
    assert v_err < 1e-12


def test_free_flight_without_gravity(free_flight_run):
    stepper, x0, v0, q0 = free_flight_run
    state, sim = stepper.state, stepper.sim
    t = sim.steps * sim.dt
    x_err, _ = ballistic_errors(stepper, x0, v0, np.zeros(3), t)
    print(
        f"\n[free flight, {STEPS} steps, spinning] rel. position error {x_err:.2e} "
        f"(round-off floor {ROUND_OFF_FLOOR:.1e}), "
        f"velocity change {np.abs(state.velocity - v0).max():.1e}"
    )
    # 1e-12 is below what 10^4 float additions can guarantee here (measured ~1e-12), so the
    # bound is the round-off floor; any modelling error would be orders of magnitude larger.
    assert x_err < ROUND_OFF_FLOOR
    np.testing.assert_array_equal(state.velocity, v0)  # nothing may change v
    # The particles did rotate a lot meanwhile.
    assert np.abs(state.quaternion - q0).max() > 0.1


def test_spinning_particles_do_not_drift_in_translation():
    """Identical starting translation, with and without fast spin: identical positions, to
    the bit."""
    spinning = copy.deepcopy(PARTICLES)
    still = copy.deepcopy(PARTICLES)
    for p in spinning:
        p["angular_velocity"] = [300.0, -200.0, 150.0]
    for p in still:
        p["angular_velocity"] = [0.0, 0.0, 0.0]
    a = make_stepper(GRAVITY, steps=1000, particles=spinning)
    b = make_stepper(GRAVITY, steps=1000, particles=still)
    for _ in range(1000):
        a.step()
        b.step()
    np.testing.assert_array_equal(a.state.position, b.state.position)
    np.testing.assert_array_equal(a.state.velocity, b.state.velocity)
    assert np.abs(a.state.quaternion - b.state.quaternion).max() > 0.1


def test_energy_conservation_with_gravity(gravity_run):
    """Kinetic (translational + rotational) + gravitational energy of Stepper.energies() is
    constant; translational + gravitational alone is conserved to round-off."""
    _, _, _, energies = gravity_run
    assert all(e["elastic"] == 0.0 and e["electrostatic"] == 0.0 for e in energies)
    kt = np.array([e["kinetic_translational"] for e in energies])
    kr = np.array([e["kinetic_rotational"] for e in energies])
    pg = np.array([e["gravitational"] for e in energies])
    total = kt + kr + pg
    worst = np.max(np.abs(total / total[0] - 1.0))
    worst_t = np.max(np.abs((kt + pg) / (kt[0] + pg[0]) - 1.0))
    worst_r = np.max(np.abs(kr / kr[0] - 1.0))
    print(
        f"\n[energy with gravity, {STEPS} steps] max |dE/E| total {worst:.2e}, "
        f"translational+gravitational {worst_t:.2e}, rotational {worst_r:.2e}"
    )
    # Energy really is exchanged between kinetic and potential forms (~4% of E here, 1e8
    # times the tolerance).
    assert kt.max() - kt.min() > 0.02 * abs(total[0])
    assert worst < 1e-10
    assert worst_t < 1e-10
    assert worst_r < 1e-6


def test_initial_forces_are_zero_and_step_counter_advances():
    stepper = make_stepper((0.0, 0.0, -9.81), steps=5)
    for name in ("force_contact", "force_electric", "torque_contact", "torque_electric"):
        np.testing.assert_array_equal(getattr(stepper.state, name), 0.0)
    for k in range(5):
        stepper.step()
        assert stepper.state.step == k + 1
