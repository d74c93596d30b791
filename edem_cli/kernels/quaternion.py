"""Quaternion algebra (docs/physics.md section 1). Quaternions are (x, y, z, w), scalar last.

Conventions: R(q) is the PASSIVE inertial-to-particle matrix of draft eq. 2.4,
x_p = R (x_in - x_c); its transpose is the active rotation taking particle axes to the
inertial frame. The Hamilton product satisfies R(p * q) = R(q) R(p).
"""

import numpy as np
from numba import njit


@njit(cache=True)
def rotation_matrix(q):
    """Passive rotation matrix R(q), draft eq. 2.4 (q normalised, (x, y, z, w))."""
    e1, e2, e3, eta = q[0], q[1], q[2], q[3]
    r = np.empty((3, 3))
    r[0, 0] = 1.0 - 2.0 * (e2 * e2 + e3 * e3)
    r[0, 1] = 2.0 * (e1 * e2 + e3 * eta)
    r[0, 2] = 2.0 * (e1 * e3 - e2 * eta)
    r[1, 0] = 2.0 * (e2 * e1 - e3 * eta)
    r[1, 1] = 1.0 - 2.0 * (e3 * e3 + e1 * e1)
    r[1, 2] = 2.0 * (e2 * e3 + e1 * eta)
    r[2, 0] = 2.0 * (e3 * e1 + e2 * eta)
    r[2, 1] = 2.0 * (e3 * e2 - e1 * eta)
    r[2, 2] = 1.0 - 2.0 * (e1 * e1 + e2 * e2)
    return r


@njit(cache=True, inline="always")
def rotation_rows(q):
    """Rows of the passive rotation R(q) (draft eq. 2.4) as a 9-tuple, row-major."""
    e1, e2, e3, eta = q[0], q[1], q[2], q[3]
    return (
        1.0 - 2.0 * (e2 * e2 + e3 * e3),
        2.0 * (e1 * e2 + e3 * eta),
        2.0 * (e1 * e3 - e2 * eta),
        2.0 * (e2 * e1 - e3 * eta),
        1.0 - 2.0 * (e3 * e3 + e1 * e1),
        2.0 * (e2 * e3 + e1 * eta),
        2.0 * (e3 * e1 + e2 * eta),
        2.0 * (e3 * e2 - e1 * eta),
        1.0 - 2.0 * (e1 * e1 + e2 * e2),
    )


@njit(cache=True, inline="always")
def to_body_frame(r, v):
    """R v for rotation rows r (9-tuple): an inertial vector in the particle frame."""
    return (
        r[0] * v[0] + r[1] * v[1] + r[2] * v[2],
        r[3] * v[0] + r[4] * v[1] + r[5] * v[2],
        r[6] * v[0] + r[7] * v[1] + r[8] * v[2],
    )


@njit(cache=True, inline="always")
def to_inertial_frame(r, v):
    """R^T v for rotation rows r (9-tuple): a particle-frame vector in the inertial frame."""
    return (
        r[0] * v[0] + r[3] * v[1] + r[6] * v[2],
        r[1] * v[0] + r[4] * v[1] + r[7] * v[2],
        r[2] * v[0] + r[5] * v[1] + r[8] * v[2],
    )


@njit(cache=True)
def multiply(p, q):
    """Hamilton product p * q of (x, y, z, w) quaternions."""
    px, py, pz, pw = p[0], p[1], p[2], p[3]
    qx, qy, qz, qw = q[0], q[1], q[2], q[3]
    out = np.empty(4)
    out[0] = pw * qx + px * qw + py * qz - pz * qy
    out[1] = pw * qy - px * qz + py * qw + pz * qx
    out[2] = pw * qz + px * qy - py * qx + pz * qw
    out[3] = pw * qw - px * qx - py * qy - pz * qz
    return out


@njit(cache=True)
def from_euler(phi, theta, psi):
    """Quaternion of z-x-z Euler angles (rad), draft eq. 2.5:
    R(q) = Rz(psi) Rx(theta) Rz(phi) with passive elementary rotations."""
    out = np.empty(4)
    out[0] = np.cos(0.5 * (phi - psi)) * np.sin(0.5 * theta)
    out[1] = np.sin(0.5 * (phi - psi)) * np.sin(0.5 * theta)
    out[2] = np.sin(0.5 * (phi + psi)) * np.cos(0.5 * theta)
    out[3] = np.cos(0.5 * (phi + psi)) * np.cos(0.5 * theta)
    return out


@njit(cache=True)
def rate(q, omega_body):
    """dq/dt for body-frame angular velocity Omega, draft eq. 2.6 (1/s)."""
    e1, e2, e3, eta = q[0], q[1], q[2], q[3]
    wx, wy, wz = omega_body[0], omega_body[1], omega_body[2]
    out = np.empty(4)
    out[0] = 0.5 * (eta * wx - e3 * wy + e2 * wz)
    out[1] = 0.5 * (e3 * wx + eta * wy - e1 * wz)
    out[2] = 0.5 * (-e2 * wx + e1 * wy + eta * wz)
    out[3] = 0.5 * (-e1 * wx - e2 * wy - e3 * wz)
    return out


@njit(cache=True)
def rotate_about_body_axis(q, axis, angle):
    """Exact solution of eq. 2.6 for a constant body rate along one principal axis over
    which the body turns by `angle` (rad): q(t) = cos(angle/2) q + sin(angle/2) B_axis q,
    where B_axis q is eq. 2.6's column for a unit rate about `axis` (B^2 = -1)."""
    unit = np.zeros(3)
    unit[axis] = 1.0
    direction = 2.0 * rate(q, unit)
    c = np.cos(0.5 * angle)
    s = np.sin(0.5 * angle)
    out = np.empty(4)
    for k in range(4):
        out[k] = c * q[k] + s * direction[k]
    return out


@njit(cache=True)
def rotation_matrices(quaternions):
    """R(q) for each row of a (N, 4) array: (N, 3, 3)."""
    out = np.empty((quaternions.shape[0], 3, 3))
    for n in range(quaternions.shape[0]):
        out[n] = rotation_matrix(quaternions[n])
    return out


@njit(cache=True)
def to_inertial(quaternions, body_vectors):
    """R(q)^T v for each row: body-frame vectors (N, 3) to the inertial frame."""
    out = np.empty_like(body_vectors)
    for n in range(quaternions.shape[0]):
        r = rotation_rows(quaternions[n])
        for k in range(3):
            out[n, k] = (
                r[k] * body_vectors[n, 0]
                + r[3 + k] * body_vectors[n, 1]
                + r[6 + k] * body_vectors[n, 2]
            )
    return out
