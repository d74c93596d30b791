"""Velocity Verlet for translation and a symplectic splitting for rotation (PHYSICS.md sec. 1).

Rotation follows the free-rigid-body splitting of NO_SQUISH (Miller et al. 2002, J. Chem.
Phys. 116, 8649) written for body angular momentum Pi = I Omega (particle frame):

    kick:   Pi += (h/2) M_p,  M_p = R(q) M_in                      (torque, particle frame)
    drift:  free rotation T = sum_k Pi_k^2 / (2 I_k) split symmetrically as
            X(h/2) Y(h/2) Z(h) Y(h/2) X(h/2),
            each sub-flow about principal axis k solved exactly: the body turns by
            phi = h_sub Pi_k / I_k (q <- cos(phi/2) q + sin(phi/2) B_k q, draft eq. 2.6), and
            Pi rotates by -phi about e_k (Euler's equations dPi/dt = Pi x Omega, eqs. 2.8-2.10).

Each sub-flow is an exact rotation, so |Pi| = |L| is conserved to round-off and the energy
error stays bounded at O((h |Omega|)^2) without drift. Bodies with three equal moments (spheres)
take the exact rotation about the constant Omega in one step. Translation: v += (h/2) a;
x += h v.
"""

import numpy as np
from numba import njit, prange

# Scalar code throughout: these run for every particle every step, and small temporary arrays
# would cost a heap allocation each.


@njit(cache=True, inline="always")
def _cos_sin(x):
    """(cos x, sin x); Taylor polynomials for |x| <= 0.1, where the first omitted terms
    (x^12/12!, x^11/11!) are below 1e-20 of the result, else the library functions. Rotation
    angles per step are tiny in DEM, and this is several times cheaper."""
    if abs(x) > 0.1:
        return np.cos(x), np.sin(x)
    x2 = x * x
    c = 1.0 - x2 / 2.0 * (1.0 - x2 / 12.0 * (1.0 - x2 / 30.0 * (1.0 - x2 / 56.0 * (
        1.0 - x2 / 90.0))))
    s = x * (1.0 - x2 / 6.0 * (1.0 - x2 / 20.0 * (1.0 - x2 / 42.0 * (1.0 - x2 / 72.0 * (
        1.0 - x2 / 110.0)))))
    return c, s


@njit(cache=True, inline="always")
def _substep(qx, qy, qz, qw, px, py, pz, ix, iy, iz, axis, h):
    """Exact flow of Pi_axis^2 / (2 I_axis) over time h: the body turns by
    phi = h Pi_axis / I_axis about its principal axis. Returns the new (q, Pi)."""
    if axis == 0:
        angle = h * px / ix
    elif axis == 1:
        angle = h * py / iy
    else:
        angle = h * pz / iz
    ch, sh = _cos_sin(0.5 * angle)
    c, s = ch * ch - sh * sh, 2.0 * sh * ch
    # q <- cos(phi/2) q + sin(phi/2) B_axis q, B_axis q = eq. 2.6's column for unit rate.
    if axis == 0:
        bx, by, bz, bw = qw, qz, -qy, -qx
        py, pz = c * py + s * pz, -s * py + c * pz
    elif axis == 1:
        bx, by, bz, bw = -qz, qw, qx, -qy
        pz, px = c * pz + s * px, -s * pz + c * px
    else:
        bx, by, bz, bw = qy, -qx, qw, -qz
        px, py = c * px + s * py, -s * px + c * py
    return (ch * qx + sh * bx, ch * qy + sh * by, ch * qz + sh * bz, ch * qw + sh * bw,
            px, py, pz)


@njit(cache=True, inline="always")
def _free_flow(qx, qy, qz, qw, px, py, pz, ix, iy, iz, h):
    """Symmetric splitting X(h/2) Y(h/2) Z(h) Y(h/2) X(h/2) of the free rotation; returns
    the renormalised quaternion and the new body angular momentum."""
    qx, qy, qz, qw, px, py, pz = _substep(qx, qy, qz, qw, px, py, pz, ix, iy, iz, 0, 0.5 * h)
    qx, qy, qz, qw, px, py, pz = _substep(qx, qy, qz, qw, px, py, pz, ix, iy, iz, 1, 0.5 * h)
    qx, qy, qz, qw, px, py, pz = _substep(qx, qy, qz, qw, px, py, pz, ix, iy, iz, 2, h)
    qx, qy, qz, qw, px, py, pz = _substep(qx, qy, qz, qw, px, py, pz, ix, iy, iz, 1, 0.5 * h)
    qx, qy, qz, qw, px, py, pz = _substep(qx, qy, qz, qw, px, py, pz, ix, iy, iz, 0, 0.5 * h)
    norm = np.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    return qx / norm, qy / norm, qz / norm, qw / norm, px, py, pz


@njit(cache=True, inline="always")
def _spherical_rotation(qx, qy, qz, qw, wx, wy, wz, h):
    """Exact torque-free rotation of a body with equal principal moments: Omega is constant
    and the body turns by |Omega| h about it, q <- cos(phi/2) q + sin(phi/2) B(e) q with
    B(e) q the eq. 2.6 column for the unit rate e = Omega/|Omega|. Returns the unit q."""
    rate = np.sqrt(wx * wx + wy * wy + wz * wz)
    ch, sh = _cos_sin(0.5 * rate * h)
    ex, ey, ez = wx / rate, wy / rate, wz / rate
    bx = qw * ex - qz * ey + qy * ez
    by = qz * ex + qw * ey - qx * ez
    bz = -qy * ex + qx * ey + qw * ez
    bw = -qx * ex - qy * ey - qz * ez
    qx, qy, qz, qw = ch * qx + sh * bx, ch * qy + sh * by, ch * qz + sh * bz, ch * qw + sh * bw
    norm = np.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    return qx / norm, qy / norm, qz / norm, qw / norm


@njit(cache=True)
def free_rotation(q, omega_body, inertia, h):
    """Advance one body's orientation and body rate through torque-free motion over h s.
    Returns (q_new (4,), omega_new (3,))."""
    ix, iy, iz = inertia[0], inertia[1], inertia[2]
    qx, qy, qz, qw, px, py, pz = _free_flow(q[0], q[1], q[2], q[3], ix * omega_body[0],
                                            iy * omega_body[1], iz * omega_body[2],
                                            ix, iy, iz, h)
    return np.array([qx, qy, qz, qw]), np.array([px / ix, py / iy, pz / iz])


@njit(cache=True)
def _kick_range(lo, hi, h, velocity, omega_body, quaternion, force, torque, mass, inertia,
                gravity):
    """Half-kick of particles lo..hi-1 in place: v += h (F/m + g); Omega += h (R(q) M) / I.

    force, torque: (N, 3) totals in the inertial frame (N, N m); gravity (3,) m/s^2;
    mass (N,) kg; inertia (N, 3) principal moments kg m^2; h in s. R(q) of draft eq. 2.4."""
    for n in range(lo, hi):
        for k in range(3):
            velocity[n, k] += h * (force[n, k] / mass[n] + gravity[k])
        tx, ty, tz = torque[n, 0], torque[n, 1], torque[n, 2]
        if tx == 0.0 and ty == 0.0 and tz == 0.0:
            continue
        e1, e2, e3, eta = quaternion[n, 0], quaternion[n, 1], quaternion[n, 2], quaternion[n, 3]
        mx = ((1.0 - 2.0 * (e2 * e2 + e3 * e3)) * tx + 2.0 * (e1 * e2 + e3 * eta) * ty
              + 2.0 * (e1 * e3 - e2 * eta) * tz)
        my = (2.0 * (e2 * e1 - e3 * eta) * tx + (1.0 - 2.0 * (e3 * e3 + e1 * e1)) * ty
              + 2.0 * (e2 * e3 + e1 * eta) * tz)
        mz = (2.0 * (e3 * e1 + e2 * eta) * tx + 2.0 * (e3 * e2 - e1 * eta) * ty
              + (1.0 - 2.0 * (e1 * e1 + e2 * e2)) * tz)
        omega_body[n, 0] += h * mx / inertia[n, 0]
        omega_body[n, 1] += h * my / inertia[n, 1]
        omega_body[n, 2] += h * mz / inertia[n, 2]


@njit(cache=True)
def _drift_range(lo, hi, h, position, quaternion, velocity, omega_body, inertia):
    """Drift of particles lo..hi-1 in place over h s: x += h v; (q, Omega) advanced by the
    free-rotation splitting (or exactly, for equal moments)."""
    for n in range(lo, hi):
        for k in range(3):
            position[n, k] += h * velocity[n, k]
        ix, iy, iz = inertia[n, 0], inertia[n, 1], inertia[n, 2]
        px, py, pz = ix * omega_body[n, 0], iy * omega_body[n, 1], iz * omega_body[n, 2]
        if px == 0.0 and py == 0.0 and pz == 0.0:
            continue
        if ix == iy and iy == iz:
            qx, qy, qz, qw = _spherical_rotation(quaternion[n, 0], quaternion[n, 1],
                                                 quaternion[n, 2], quaternion[n, 3],
                                                 px / ix, py / ix, pz / ix, h)
        else:
            qx, qy, qz, qw, px, py, pz = _free_flow(quaternion[n, 0], quaternion[n, 1],
                                                    quaternion[n, 2], quaternion[n, 3],
                                                    px, py, pz, ix, iy, iz, h)
        quaternion[n, 0] = qx
        quaternion[n, 1] = qy
        quaternion[n, 2] = qz
        quaternion[n, 3] = qw
        omega_body[n, 0] = px / ix
        omega_body[n, 1] = py / iy
        omega_body[n, 2] = pz / iz


# Each particle is independent, so threads over contiguous chunks give the serial bits.
CHUNKS = 64


@njit(cache=True)
def kick(h, velocity, omega_body, quaternion, force, torque, mass, inertia, gravity):
    """Half-kick of every particle, one thread (see _kick_range)."""
    _kick_range(0, velocity.shape[0], h, velocity, omega_body, quaternion, force, torque,
                mass, inertia, gravity)


@njit(cache=True, parallel=True)
def kick_parallel(h, velocity, omega_body, quaternion, force, torque, mass, inertia, gravity):
    """Half-kick of every particle, threads over CHUNKS chunks (see _kick_range)."""
    n = velocity.shape[0]
    for c in prange(CHUNKS):
        _kick_range(c * n // CHUNKS, (c + 1) * n // CHUNKS, h, velocity, omega_body,
                    quaternion, force, torque, mass, inertia, gravity)


@njit(cache=True)
def drift(h, position, quaternion, velocity, omega_body, inertia):
    """Drift of every particle, one thread (see _drift_range)."""
    _drift_range(0, position.shape[0], h, position, quaternion, velocity, omega_body, inertia)


@njit(cache=True, parallel=True)
def drift_parallel(h, position, quaternion, velocity, omega_body, inertia):
    """Drift of every particle, threads over CHUNKS chunks (see _drift_range)."""
    n = position.shape[0]
    for c in prange(CHUNKS):
        _drift_range(c * n // CHUNKS, (c + 1) * n // CHUNKS, h, position, quaternion,
                     velocity, omega_body, inertia)
