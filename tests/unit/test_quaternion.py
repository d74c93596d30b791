"""Quaternion algebra of kernels/quaternion.py against conventions written out in the test
(docs/physics.md section 1, draft eqs. 2.4-2.6).

Every reference here is built from first principles in numpy: the vector form of the passive
rotation matrix, elementary passive rotations about z and x, the skew-matrix kinematics
dR/dt = -[Omega]_x R of a body rate given in the particle frame, and an RK4 integration of
eq. 2.6 that does not use the code's own rate function.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

from edem_cli.kernels.quaternion import (
    from_euler,
    multiply,
    rate,
    rotate_about_body_axis,
    rotation_matrices,
    rotation_matrix,
)

# ---------------------------------------------------------------------------------------------
# Independent references
# ---------------------------------------------------------------------------------------------


def skew(v):
    """[v]_x with [v]_x w = v x w."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def passive_from_quaternion(q):
    """Passive (inertial -> particle) matrix of a unit quaternion (x, y, z, w), vector form:
    R = (eta^2 - e.e) 1 + 2 e e^T - 2 eta [e]_x. This is the transpose of the active
    Rodrigues rotation by angle 2 acos(eta) about e/|e|."""
    e = np.asarray(q[:3], float)
    eta = float(q[3])
    return (eta * eta - e @ e) * np.eye(3) + 2.0 * np.outer(e, e) - 2.0 * eta * skew(e)


def draft_eq_2_4(q):
    """Draft eq. 2.4 typed out element by element from the manuscript."""
    e1, e2, e3, eta = q
    return np.array(
        [
            [1 - 2 * (e2**2 + e3**2), 2 * (e1 * e2 + e3 * eta), 2 * (e1 * e3 - e2 * eta)],
            [2 * (e2 * e1 - e3 * eta), 1 - 2 * (e3**2 + e1**2), 2 * (e2 * e3 + e1 * eta)],
            [2 * (e3 * e1 + e2 * eta), 2 * (e3 * e2 - e1 * eta), 1 - 2 * (e1**2 + e2**2)],
        ]
    )


def rz_passive(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def ry_passive(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def rx_passive(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])


def hamilton_reference(p, q):
    """Hamilton product from the scalar/vector form (s1, v1)(s2, v2) =
    (s1 s2 - v1.v2, s1 v2 + s2 v1 + v1 x v2), returned as (x, y, z, w)."""
    v1, s1 = np.asarray(p[:3]), p[3]
    v2, s2 = np.asarray(q[:3]), q[3]
    return np.concatenate((s1 * v2 + s2 * v1 + np.cross(v1, v2), [s1 * s2 - v1 @ v2]))


def eq_2_6_matrix(omega):
    """The 4x4 matrix of draft eq. 2.6 typed from the manuscript: dq/dt = W(Omega) q / 2,
    with q ordered (e1, e2, e3, eta)."""
    wx, wy, wz = omega
    return np.array(
        [
            [0.0, wz, -wy, wx],  # d e1 = eta wx - e3 wy + e2 wz
            [-wz, 0.0, wx, wy],  # d e2 = e3 wx + eta wy - e1 wz
            [wy, -wx, 0.0, wz],  # d e3 = -e2 wx + e1 wy + eta wz
            [-wx, -wy, -wz, 0.0],  # d eta = -e1 wx - e2 wy - e3 wz
        ]
    )


def rk4_eq_2_6(q, omega, duration, steps):
    """Fine RK4 integration of eq. 2.6 at constant body rate, using eq_2_6_matrix only."""
    w = 0.5 * eq_2_6_matrix(omega)
    h = duration / steps
    q = np.asarray(q, float).copy()
    for _ in range(steps):
        k1 = w @ q
        k2 = w @ (q + 0.5 * h * k1)
        k3 = w @ (q + 0.5 * h * k2)
        k4 = w @ (q + h * k3)
        q = q + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return q


# ---------------------------------------------------------------------------------------------
# Strategies
# ---------------------------------------------------------------------------------------------

component = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


@st.composite
def unit_quaternions(draw):
    v = np.array([draw(component) for _ in range(4)])
    n = np.linalg.norm(v)
    if n < 1e-3:
        v = np.array([0.3, -0.2, 0.5, 0.7])
        n = np.linalg.norm(v)
    return v / n


angles = st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False, allow_infinity=False)
rates = st.floats(-50.0, 50.0, allow_nan=False, allow_infinity=False)

SETTINGS = settings(max_examples=200, deadline=None)

# ---------------------------------------------------------------------------------------------
# rotation_matrix
# ---------------------------------------------------------------------------------------------


@SETTINGS
@given(unit_quaternions())
def test_rotation_matrix_is_orthonormal_with_det_plus_one(q):
    r = rotation_matrix(q)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-13)
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-13)
    assert abs(np.linalg.det(r) - 1.0) < 1e-13


@SETTINGS
@given(unit_quaternions())
def test_rotation_matrix_matches_draft_eq_2_4_and_vector_form(q):
    r = rotation_matrix(q)
    np.testing.assert_allclose(r, draft_eq_2_4(q), atol=1e-14)
    np.testing.assert_allclose(r, passive_from_quaternion(q), atol=1e-14)


@SETTINGS
@given(angles)
def test_rotation_about_z_is_the_passive_matrix(a):
    q = np.array([0.0, 0.0, math.sin(a / 2), math.cos(a / 2)])
    expected = np.array(
        [[math.cos(a), math.sin(a), 0.0], [-math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]]
    )
    np.testing.assert_allclose(rotation_matrix(q), expected, atol=1e-14)


def test_passive_matrix_maps_inertial_vector_into_particle_frame():
    # Body turned by +90 degrees about z (active): its x-axis points along inertial +y.
    # A vector along inertial +y therefore has particle coordinates (1, 0, 0).
    a = math.pi / 2
    q = np.array([0.0, 0.0, math.sin(a / 2), math.cos(a / 2)])
    np.testing.assert_allclose(
        rotation_matrix(q) @ np.array([0.0, 1.0, 0.0]), [1.0, 0.0, 0.0], atol=1e-15
    )


@SETTINGS
@given(unit_quaternions())
def test_q_and_minus_q_give_the_same_rotation(q):
    np.testing.assert_allclose(rotation_matrix(q), rotation_matrix(-q), atol=0.0)


def test_rotation_matrices_vectorised_matches_single():
    rng = np.random.default_rng(3)
    qs = rng.normal(size=(50, 4))
    qs /= np.linalg.norm(qs, axis=1, keepdims=True)
    rs = rotation_matrices(qs)
    assert rs.shape == (50, 3, 3)
    for q, r in zip(qs, rs):
        np.testing.assert_allclose(r, passive_from_quaternion(q), atol=1e-14)


# ---------------------------------------------------------------------------------------------
# Hamilton product
# ---------------------------------------------------------------------------------------------


@SETTINGS
@given(unit_quaternions(), unit_quaternions())
def test_multiply_matches_scalar_vector_form(p, q):
    np.testing.assert_allclose(multiply(p, q), hamilton_reference(p, q), atol=1e-15)


@SETTINGS
@given(unit_quaternions(), unit_quaternions())
def test_rotation_of_product_composes_in_reverse_order(p, q):
    # Passive matrices: R(p * q) = R(q) R(p).
    np.testing.assert_allclose(
        rotation_matrix(multiply(p, q)), rotation_matrix(q) @ rotation_matrix(p), atol=1e-13
    )


@SETTINGS
@given(unit_quaternions(), unit_quaternions(), unit_quaternions())
def test_multiply_is_associative(p, q, r):
    np.testing.assert_allclose(multiply(multiply(p, q), r), multiply(p, multiply(q, r)), atol=1e-14)


@SETTINGS
@given(unit_quaternions())
def test_identity_and_conjugate_inverse(q):
    one = np.array([0.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(multiply(one, q), q, atol=0.0)
    np.testing.assert_allclose(multiply(q, one), q, atol=0.0)
    conj = np.array([-q[0], -q[1], -q[2], q[3]])
    np.testing.assert_allclose(multiply(q, conj), one, atol=1e-15)
    np.testing.assert_allclose(multiply(conj, q), one, atol=1e-15)
    np.testing.assert_allclose(rotation_matrix(conj), rotation_matrix(q).T, atol=1e-15)


def test_multiply_is_not_commutative():
    i = np.array([1.0, 0.0, 0.0, 0.0])
    j = np.array([0.0, 1.0, 0.0, 0.0])
    np.testing.assert_allclose(multiply(i, j), [0.0, 0.0, 1.0, 0.0])  # i j = k
    np.testing.assert_allclose(multiply(j, i), [0.0, 0.0, -1.0, 0.0])  # j i = -k


# ---------------------------------------------------------------------------------------------
# z-x-z Euler angles (eq. 2.5)
# ---------------------------------------------------------------------------------------------


@SETTINGS
@given(angles, st.floats(0.0, math.pi, allow_nan=False), angles)
def test_from_euler_is_z_x_z_passive(phi, theta, psi):
    q = from_euler(phi, theta, psi)
    assert abs(np.linalg.norm(q) - 1.0) < 1e-14
    expected = rz_passive(psi) @ rx_passive(theta) @ rz_passive(phi)
    np.testing.assert_allclose(rotation_matrix(q), expected, atol=1e-13)


def test_from_euler_matches_draft_eq_2_5():
    phi, theta, psi = 0.3, 1.1, -0.7
    expected = [
        math.cos((phi - psi) / 2) * math.sin(theta / 2),
        math.sin((phi - psi) / 2) * math.sin(theta / 2),
        math.sin((phi + psi) / 2) * math.cos(theta / 2),
        math.cos((phi + psi) / 2) * math.cos(theta / 2),
    ]
    np.testing.assert_allclose(from_euler(phi, theta, psi), expected, atol=1e-15)


# ---------------------------------------------------------------------------------------------
# Eq. 2.6: Omega is the particle-frame rate
# ---------------------------------------------------------------------------------------------


@SETTINGS
@given(unit_quaternions(), rates, rates, rates)
def test_rate_matches_draft_eq_2_6(q, wx, wy, wz):
    omega = np.array([wx, wy, wz])
    np.testing.assert_allclose(rate(q, omega), 0.5 * eq_2_6_matrix(omega) @ q, atol=1e-13)


@settings(max_examples=100, deadline=None)
@given(unit_quaternions(), rates, rates, rates)
def test_eq_2_6_means_dR_dt_is_minus_skew_omega_body_times_R(q, wx, wy, wz):
    """Central difference of R(q(t)) with dq/dt = rate(q, Omega) equals -[Omega]_x R: Omega
    is the PARTICLE-frame rate, and the inertial rate is R^T Omega."""
    omega = np.array([wx, wy, wz])
    h = 1e-6
    # q(t +- h): exact flow of dq/dt = rate(q, Omega) for constant Omega (linear ODE).
    generator = np.column_stack([rate(np.eye(4)[k], omega) for k in range(4)])
    q_plus = expm(generator * h) @ q
    q_minus = expm(-generator * h) @ q
    derivative = (passive_from_quaternion(q_plus) - passive_from_quaternion(q_minus)) / (2 * h)
    r = passive_from_quaternion(q)
    scale = max(1.0, np.linalg.norm(omega))
    np.testing.assert_allclose(derivative, -skew(omega) @ r, atol=1e-7 * scale)
    # Equivalently, with the inertial rate omega_in = R^T Omega, dR/dt = -R [omega_in]_x.
    omega_in = r.T @ omega
    np.testing.assert_allclose(derivative, -r @ skew(omega_in), atol=1e-7 * scale)


def test_body_rate_about_particle_axis_spins_that_axis_in_place():
    """A rate along the particle x-axis leaves the body x-axis (row 0 of R) fixed in the
    inertial frame, whatever the orientation."""
    q = np.array([0.2, -0.4, 0.1, 0.8])
    q /= np.linalg.norm(q)
    omega = np.array([7.0, 0.0, 0.0])
    q1 = rk4_eq_2_6(q, omega, 0.3, 3000)
    np.testing.assert_allclose(rotation_matrix(q1)[0], rotation_matrix(q)[0], atol=1e-12)
    assert np.linalg.norm(rotation_matrix(q1)[1] - rotation_matrix(q)[1]) > 0.5


def test_rate_preserves_the_norm_to_first_order():
    rng = np.random.default_rng(5)
    for _ in range(50):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        assert abs(q @ rate(q, rng.normal(size=3) * 10)) < 1e-14


# ---------------------------------------------------------------------------------------------
# rotate_about_body_axis
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("angle", [0.37, -1.9, 3.5, 12.0])
def test_rotate_about_body_axis_matches_rk4_of_eq_2_6(axis, angle):
    rng = np.random.default_rng(10 + axis)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    rate_value = 4.0
    omega = np.zeros(3)
    omega[axis] = rate_value
    duration = angle / rate_value
    reference = rk4_eq_2_6(q, omega, duration, 4000)
    result = rotate_about_body_axis(q, axis, angle)
    np.testing.assert_allclose(result, reference, atol=1e-12)
    assert abs(np.linalg.norm(result) - 1.0) < 1e-14
    # And it is a rotation about the particle axis by `angle`: R_new = R_axis(angle) R_old.
    elementary = (rx_passive, ry_passive, rz_passive)[axis]
    np.testing.assert_allclose(
        rotation_matrix(result), elementary(angle) @ rotation_matrix(q), atol=1e-13
    )
