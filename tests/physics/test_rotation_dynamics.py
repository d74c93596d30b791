"""Rigid-body rotation of kernels/integrate.py against conservation laws, closed forms and an
independent high-accuracy ODE solution of Euler's equations (draft eqs. 2.8-2.10) with the
quaternion kinematics of eq. 2.6 (both typed out here, not taken from the code).

Run with `pytest -s` to see the measured drifts.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from edem_cli import derived
from edem_cli.kernels.integrate import drift, free_rotation, kick
from edem_cli.kernels.quaternion import rotation_matrices

DENSITY = 2500.0


def body(semi_axes):
    semi = np.array([semi_axes], float)
    mass = derived.ellipsoid_mass(semi, np.array([DENSITY]))
    return mass, derived.ellipsoid_inertia(semi, mass)


def passive(q):
    e, eta = np.asarray(q[:3], float), float(q[3])
    sk = np.array([[0.0, -e[2], e[1]], [e[2], 0.0, -e[0]], [-e[1], e[0], 0.0]])
    return (eta * eta - e @ e) * np.eye(3) + 2.0 * np.outer(e, e) - 2.0 * eta * sk


def unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def euler_rhs(inertia, torque_body=np.zeros(3)):
    """d/dt (q, Omega): eq. 2.6 and Euler's equations I dOmega/dt = (I Omega) x Omega + M."""
    ix, iy, iz = inertia

    def rhs(_t, y):
        e1, e2, e3, eta, wx, wy, wz = y
        dq = 0.5 * np.array(
            [
                eta * wx - e3 * wy + e2 * wz,
                e3 * wx + eta * wy - e1 * wz,
                -e2 * wx + e1 * wy + eta * wz,
                -e1 * wx - e2 * wy - e3 * wz,
            ]
        )
        dw = np.array(
            [
                ((iy - iz) * wy * wz + torque_body[0]) / ix,
                ((iz - ix) * wz * wx + torque_body[1]) / iy,
                ((ix - iy) * wx * wy + torque_body[2]) / iz,
            ]
        )
        return np.concatenate((dq, dw))

    return rhs


def reference_solution(q0, omega0, inertia, duration):
    sol = solve_ivp(
        euler_rhs(inertia),
        (0.0, duration),
        np.concatenate((q0, omega0)),
        method="DOP853",
        rtol=1e-13,
        atol=1e-14,
    )
    y = sol.y[:, -1]
    return unit(y[:4]), y[4:]


def run_drift(q0, omega0, inertia, h, steps, record=False):
    q = np.array([q0], float)
    om = np.array([omega0], float)
    pos = np.zeros((1, 3))
    vel = np.zeros((1, 3))
    inertia = np.asarray(inertia, float).reshape(1, 3)
    if record:
        qs = np.empty((steps + 1, 4))
        ws = np.empty((steps + 1, 3))
        qs[0], ws[0] = q[0], om[0]
    for n in range(steps):
        drift(h, pos, q, vel, om, inertia)
        if record:
            qs[n + 1], ws[n + 1] = q[0], om[0]
    if record:
        return qs, ws
    return q[0].copy(), om[0].copy()


def orientation_error(qa, qb):
    return np.linalg.norm(passive(qa) - passive(qb))


# ---------------------------------------------------------------------------------------------
# Torque-free asymmetric body: conservation over 1e5 steps
# ---------------------------------------------------------------------------------------------


def test_torque_free_asymmetric_body_conserves_energy_and_angular_momentum():
    _, inertia = body([3e-3, 2e-3, 1e-3])
    i3 = inertia[0]
    assert len(set(np.round(i3 / i3.min(), 6))) == 3  # truly asymmetric
    omega0 = np.array([60.0, -40.0, 25.0])
    h = 3e-3 / np.linalg.norm(omega0)
    q0 = unit([0.1, 0.2, 0.3, 0.9])
    steps = 100_000
    qs, ws = run_drift(q0, omega0, i3, h, steps, record=True)

    energy = 0.5 * np.sum(i3 * ws**2, axis=1)
    r = rotation_matrices(qs)
    l_in = np.einsum("nki,nk->ni", r, i3 * ws)  # L = R^T I Omega, inertial frame
    e_drift = np.max(np.abs(energy / energy[0] - 1.0))
    l_norm_drift = np.max(np.abs(np.linalg.norm(l_in, axis=1) / np.linalg.norm(l_in[0]) - 1.0))
    l_vec_drift = np.max(np.linalg.norm(l_in - l_in[0], axis=1)) / np.linalg.norm(l_in[0])
    q_norm = np.max(np.abs(np.linalg.norm(qs, axis=1) - 1.0))
    print(
        f"\n[torque-free asymmetric, {steps} steps, |Omega| h = 3e-3] "
        f"max |dE/E| = {e_drift:.3e}, max |d|L|/|L|| = {l_norm_drift:.3e}, "
        f"max |dL|/|L| = {l_vec_drift:.3e}, max ||q| - 1| = {q_norm:.1e}"
    )

    # The motion is a genuine tumble: the body rate wanders far from its start.
    assert np.max(np.linalg.norm(ws - omega0, axis=1)) > 0.5 * np.linalg.norm(omega0)
    assert e_drift < 1e-6
    assert l_norm_drift < 1e-6
    assert l_vec_drift < 1e-9
    assert q_norm < 1e-13


def test_torque_free_asymmetric_body_tracks_the_exact_solution():
    """Over a few turns, the splitting follows an independent DOP853 solution of Euler's
    equations + eq. 2.6 to within its O(h^2) error."""
    _, inertia = body([3e-3, 2e-3, 1e-3])
    i3 = inertia[0]
    omega0 = np.array([6.0, -4.0, 2.5])
    q0 = unit([0.1, 0.2, 0.3, 0.9])
    w = np.linalg.norm(omega0)
    duration = 3.0 / w
    steps = 600
    q, om = run_drift(q0, omega0, i3, duration / steps, steps)
    q_ref, om_ref = reference_solution(q0, omega0, i3, duration)
    assert orientation_error(q, q_ref) < 1e-5
    np.testing.assert_allclose(om, om_ref, atol=1e-5 * w)


# ---------------------------------------------------------------------------------------------
# Second-order convergence
# ---------------------------------------------------------------------------------------------


def test_rotation_integrator_is_second_order():
    _, inertia = body([3e-3, 2e-3, 1e-3])
    i3 = inertia[0]
    omega0 = np.array([6.0, -4.0, 2.5])
    q0 = unit([0.1, 0.2, 0.3, 0.9])
    w = np.linalg.norm(omega0)
    duration = 3.0 / w
    base = 60  # |Omega| h = 0.05 at the coarsest step

    q_fine, _ = run_drift(q0, omega0, i3, duration / (64 * base), 64 * base)
    q_exact, _ = reference_solution(q0, omega0, i3, duration)
    errors, errors_exact = [], []
    for k in range(4):
        n = base * 2**k
        q, _ = run_drift(q0, omega0, i3, duration / n, n)
        errors.append(orientation_error(q, q_fine))
        errors_exact.append(orientation_error(q, q_exact))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    ratios_exact = np.array(errors_exact[:-1]) / np.array(errors_exact[1:])
    print(
        f"\n[convergence] errors vs 64x-finer run {np.array(errors)}, ratios {ratios}; "
        f"vs DOP853 ratios {ratios_exact}"
    )
    assert np.all((ratios > 3.6) & (ratios < 4.4))
    assert np.all((ratios_exact > 3.6) & (ratios_exact < 4.4))
    # The 64x-finer run itself agrees with the independent solution.
    assert orientation_error(q_fine, q_exact) < errors[-1] / 30


# ---------------------------------------------------------------------------------------------
# Symmetric top: closed form
# ---------------------------------------------------------------------------------------------


def rodrigues(v, axis, angle):
    return (
        v * math.cos(angle)
        + np.cross(axis, v) * math.sin(angle)
        + axis * (axis @ v) * (1.0 - math.cos(angle))
    )


@pytest.mark.parametrize("semi_axes", [[2e-3, 2e-3, 1e-3], [1e-3, 1e-3, 3e-3]])
def test_torque_free_symmetric_top_precession(semi_axes):
    """a = b != c: Omega_3 is constant and (Omega_1, Omega_2) turns about the body symmetry
    axis at lambda = (I3 - I1)/I1 Omega_3; in the inertial frame the symmetry axis cones
    about L at |L|/I1. The drift is exact for two equal moments, so only round-off (about
    1e-16 per step over 7e4 steps) remains; the five-stage splitting left 1e-5."""
    _, inertia = body(semi_axes)
    i1, i3 = inertia[0, 0], inertia[0, 2]
    assert inertia[0, 0] == pytest.approx(inertia[0, 1], rel=1e-15) and abs(i3 - i1) > 0.3 * i1
    omega0 = np.array([3.0, -1.0, 20.0])
    q0 = unit([0.1, 0.2, 0.3, 0.9])
    lam = (i3 - i1) / i1 * omega0[2]
    duration = 2 * (2 * math.pi / abs(lam))  # two body-frame precession periods
    w = np.linalg.norm(omega0)
    steps = math.ceil(duration * w / 1e-3)
    h = duration / steps
    qs, ws = run_drift(q0, omega0, inertia[0], h, steps, record=True)
    t = np.arange(steps + 1) * h

    transverse = ws[:, 0] + 1j * ws[:, 1]
    expected = (omega0[0] + 1j * omega0[1]) * np.exp(1j * lam * t)
    err_body = np.max(np.abs(transverse - expected)) / abs(omega0[0] + 1j * omega0[1])
    err_spin = np.max(np.abs(ws[:, 2] / omega0[2] - 1.0))

    r0 = passive(q0)
    l_in = r0.T @ (inertia[0] * omega0)
    axis_l = unit(l_in)
    rate_l = np.linalg.norm(l_in) / i1
    sym0 = r0[2]  # body z-axis in inertial frame: R^T e_z
    sym_expected = np.array([rodrigues(sym0, axis_l, rate_l * tt) for tt in t[::50]])
    sym = rotation_matrices(np.ascontiguousarray(qs[::50]))[:, 2, :]
    err_axis = np.max(np.linalg.norm(sym - sym_expected, axis=1))
    print(
        f"\n[symmetric top {semi_axes}] body precession rel. error {err_body:.2e}, "
        f"Omega_3 rel. error {err_spin:.2e}, inertial axis error {err_axis:.2e}"
    )
    assert err_body < 1e-10
    assert err_spin < 1e-13
    assert err_axis < 1e-10


@pytest.mark.parametrize("semi_axes", [[1e-3, 5e-4, 5e-4], [1e-3, 3e-3, 1e-3], [2e-3, 2e-3, 1e-3]])
def test_spheroid_drift_is_exact_at_a_coarse_step(semi_axes):
    """Two equal moments about any body axis: ten steps of |Omega| h = 0.3 land on the
    high-accuracy solution of Euler's equations, which a second-order splitting misses by
    about (|Omega| h)^2 = 0.1."""
    _, inertia = body(semi_axes)
    omega0 = np.array([4.0, -7.0, 5.0])
    q0 = unit([0.3, -0.1, 0.5, 0.8])
    steps = 10
    h = 0.3 / np.linalg.norm(omega0)
    q, om = run_drift(q0, omega0, inertia[0], h, steps)
    q_ref, om_ref = reference_solution(q0, omega0, inertia[0], steps * h)
    print(
        f"\n[spheroid {semi_axes}] orientation error {orientation_error(q, q_ref):.1e}, "
        f"Omega error {np.abs(om - om_ref).max() / np.abs(om_ref).max():.1e}"
    )
    assert orientation_error(q, q_ref) < 1e-11
    np.testing.assert_allclose(om, om_ref, rtol=0, atol=1e-11 * np.abs(om_ref).max())


# ---------------------------------------------------------------------------------------------
# Exactness of simple flows
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_spin_about_a_principal_axis_is_exact(axis):
    """Rotation about one principal axis is a steady state of Euler's equations; the
    splitting reproduces the rotation angle Omega t exactly (up to round-off)."""
    _, inertia = body([3e-3, 2e-3, 1e-3])
    omega0 = np.zeros(3)
    omega0[axis] = 37.0
    q0 = unit([0.3, -0.1, 0.5, 0.8])
    steps, h = 2000, 1e-3
    q, om = run_drift(q0, omega0, inertia[0], h, steps)
    angle = omega0[axis] * steps * h
    c, s = math.cos(angle), math.sin(angle)
    elementary = [
        np.array([[1, 0, 0], [0, c, s], [0, -s, c]]),
        np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]]),
        np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]]),
    ][axis]
    np.testing.assert_allclose(om, omega0, atol=1e-12)
    np.testing.assert_allclose(passive(q), elementary @ passive(q0), atol=1e-11)


def test_free_rotation_matches_drift():
    _, inertia = body([3e-3, 2e-3, 1e-3])
    q0 = unit([0.3, -0.1, 0.5, 0.8])
    omega0 = np.array([5.0, 6.0, -7.0])
    q1, w1 = free_rotation(q0, omega0, inertia[0], 1e-3)
    q2, w2 = run_drift(q0, omega0, inertia[0], 1e-3, 1)
    np.testing.assert_allclose(q1, q2, atol=1e-15)
    np.testing.assert_allclose(w1, w2, atol=1e-13)


def test_drift_moves_position_by_h_v():
    pos = np.array([[1.0, 2.0, 3.0], [-1.0, 0.0, 0.5]])
    vel = np.array([[0.5, -0.25, 2.0], [0.0, 0.0, 0.0]])
    q = np.tile([0.0, 0.0, 0.0, 1.0], (2, 1))
    om = np.zeros((2, 3))
    drift(0.125, pos, q, vel, om, np.ones((2, 3)))
    np.testing.assert_array_equal(pos, [[1.0625, 1.96875, 3.25], [-1.0, 0.0, 0.5]])
    np.testing.assert_array_equal(q, np.tile([0.0, 0.0, 0.0, 1.0], (2, 1)))


# ---------------------------------------------------------------------------------------------
# Constant torque through kick
# ---------------------------------------------------------------------------------------------


def test_constant_torque_on_a_sphere_gives_omega_equals_m_t_over_i():
    """Kick-drift-kick with a constant INERTIAL torque on a sphere (no gyroscopic term):
    omega_in(t) = omega_in(0) + M t / I exactly, whatever the orientation."""
    mass, inertia = body([1e-3, 1e-3, 1e-3])
    i_sphere = inertia[0, 0]
    assert i_sphere == pytest.approx(0.4 * mass[0] * 1e-6, rel=1e-14)
    torque = np.array([[3e-9, -1e-9, 2e-9]])
    force = np.zeros((1, 3))
    q = np.array([unit([0.4, -0.3, 0.2, 0.8])])
    r0 = passive(q[0])
    omega_in0 = np.array([1.0, 2.0, -0.5])
    om = np.array([r0 @ omega_in0])
    vel = np.zeros((1, 3))
    pos = np.zeros((1, 3))
    h, steps = 1e-5, 5000
    for _ in range(steps):
        kick(0.5 * h, vel, om, q, force, torque, mass, inertia, np.zeros(3))
        drift(h, pos, q, vel, om, inertia)
        kick(0.5 * h, vel, om, q, force, torque, mass, inertia, np.zeros(3))
    t = steps * h
    expected = omega_in0 + torque[0] * t / i_sphere
    omega_in = passive(q[0]).T @ om[0]
    rel = np.linalg.norm(omega_in - expected) / np.linalg.norm(expected)
    print(f"\n[constant torque, sphere] |omega - (omega0 + M t / I)| / |omega| = {rel:.2e}")
    assert np.linalg.norm(torque[0] * t / i_sphere) > 10 * np.linalg.norm(omega_in0)
    assert rel < 1e-12


def test_kick_rotates_the_torque_into_the_particle_frame():
    """From rest, kicks alone: Omega = t (R M_in) / I per principal axis; v = t (F/m + g)."""
    mass, inertia = body([3e-3, 2e-3, 1e-3])
    q = np.array([unit([0.2, 0.7, -0.1, 0.4])])
    torque = np.array([[1e-9, 2e-9, -3e-9]])
    force = np.array([[1e-6, 0.0, -2e-6]])
    g = np.array([0.0, -1.0, -9.81])
    om = np.zeros((1, 3))
    vel = np.zeros((1, 3))
    h, steps = 2e-4, 1000
    for _ in range(steps):
        kick(h, vel, om, q, force, torque, mass, inertia, g)
    t = h * steps
    np.testing.assert_allclose(om[0], t * (passive(q[0]) @ torque[0]) / inertia[0], rtol=1e-12)
    np.testing.assert_allclose(vel[0], t * (force[0] / mass[0] + g), rtol=1e-12)
    # The orientation is not changed by a kick.
    np.testing.assert_array_equal(q[0], unit([0.2, 0.7, -0.1, 0.4]))


def test_constant_body_torque_on_asymmetric_body_against_ode():
    """Kick-drift-kick with a torque that is constant in the PARTICLE frame (re-rotated each
    step) follows the forced Euler equations (DOP853 reference) to O(h^2)."""
    mass, inertia = body([3e-3, 2e-3, 1e-3])
    i3 = inertia[0]
    m_body = np.array([2e-9, -1e-9, 1.5e-9])
    q0 = unit([0.1, -0.4, 0.3, 0.8])
    omega0 = np.array([4.0, -2.0, 3.0])
    duration = 0.5
    sol = solve_ivp(
        euler_rhs(i3, m_body),
        (0.0, duration),
        np.concatenate((q0, omega0)),
        method="DOP853",
        rtol=1e-13,
        atol=1e-14,
    )
    q_ref, om_ref = unit(sol.y[:4, -1]), sol.y[4:, -1]

    def run(steps):
        h = duration / steps
        q = np.array([q0])
        om = np.array([omega0])
        vel, pos, force = np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3))
        for _ in range(steps):
            torque = np.array([passive(q[0]).T @ m_body])
            kick(0.5 * h, vel, om, q, force, torque, mass, inertia, np.zeros(3))
            drift(h, pos, q, vel, om, inertia)
            torque = np.array([passive(q[0]).T @ m_body])
            kick(0.5 * h, vel, om, q, force, torque, mass, inertia, np.zeros(3))
        return q[0], om[0]

    errors = []
    for steps in (500, 1000):
        q, om = run(steps)
        errors.append(
            orientation_error(q, q_ref) + np.linalg.norm(om - om_ref) / np.linalg.norm(om_ref)
        )
    # Not a trivial case: the torque changes the rate by far more than the error.
    assert np.linalg.norm(om_ref - omega0) > 1.0
    assert errors[0] < 1e-4
    assert 3.5 < errors[0] / errors[1] < 4.5
