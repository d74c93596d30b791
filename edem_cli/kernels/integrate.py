"""Velocity Verlet for translation and a symplectic splitting for rotation (docs/physics.md
section 1).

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
take the exact rotation about the constant Omega in one step. Bodies with two equal moments
(spheroids: I_perp twice, I_s about the symmetry axis s) take the exact free rotation in two:
T = |Pi|^2 / (2 I_perp) + (1/I_s - 1/I_perp) Pi_s^2 / 2, and the flows of the two terms
commute (|Pi|^2 is a Casimir), so the sub-flow about s with rate (1/I_s - 1/I_perp) Pi_s
followed by the rotation about the then body-fixed Pi at |Pi| / I_perp is exact.
Translation: v += (h/2) a; x += h v.
"""

import numpy as np
from numba import njit

from edem_cli.kernels.quaternion import rotation_rows, to_body_frame

# Scalar code throughout: these run for every particle every step, and small temporary arrays
# would cost a heap allocation each.


@njit(cache=True, inline="always")
def _cos_sin(x):
    """(cos x, sin x); Taylor polynomials for |x| <= 0.1, where the first omitted terms
    (x^12/12!, x^11/11!) are below 1e-20 of the result, shortened to x^4 and x^5 for
    x^2 < 1e-6 (omitted terms below 2e-21), else the library functions. Rotation angles per
    step are tiny in DEM, and this is several times cheaper. The coefficients are
    reciprocals folded at compile time: a division would cost as much as the whole rest."""
    if abs(x) > 0.1:
        c, s = np.cos(x), np.sin(x)
    elif x * x < 1e-6:
        x2 = x * x
        c = 1.0 - x2 * (0.5 - x2 * (1.0 / 24.0))
        s = x * (1.0 - x2 * ((1.0 / 6.0) - x2 * (1.0 / 120.0)))
    else:
        x2 = x * x
        c = 1.0 - x2 * (1.0 / 2.0) * (
            1.0
            - x2
            * (1.0 / 12.0)
            * (1.0 - x2 * (1.0 / 30.0) * (1.0 - x2 * (1.0 / 56.0) * (1.0 - x2 * (1.0 / 90.0))))
        )
        s = x * (
            1.0
            - x2
            * (1.0 / 6.0)
            * (
                1.0
                - x2
                * (1.0 / 20.0)
                * (1.0 - x2 * (1.0 / 42.0) * (1.0 - x2 * (1.0 / 72.0) * (1.0 - x2 * (1.0 / 110.0))))
            )
        )
    return c, s


@njit(cache=True, inline="always")
def _substep(qx, qy, qz, qw, px, py, pz, jx, jy, jz, axis, h):
    """Exact flow of Pi_axis^2 / (2 I_axis) over time h: the body turns by
    phi = h Pi_axis / I_axis about its principal axis (j = 1/I). Returns the new (q, Pi)."""
    if axis == 0:
        angle = h * px * jx
    elif axis == 1:
        angle = h * py * jy
    else:
        angle = h * pz * jz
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
    return (ch * qx + sh * bx, ch * qy + sh * by, ch * qz + sh * bz, ch * qw + sh * bw, px, py, pz)


@njit(cache=True, inline="always")
def _free_flow(qx, qy, qz, qw, px, py, pz, jx, jy, jz, h):
    """Symmetric splitting X(h/2) Y(h/2) Z(h) Y(h/2) X(h/2) of the free rotation (j = 1/I);
    returns the renormalised quaternion and the new body angular momentum."""
    qx, qy, qz, qw, px, py, pz = _substep(qx, qy, qz, qw, px, py, pz, jx, jy, jz, 0, 0.5 * h)
    qx, qy, qz, qw, px, py, pz = _substep(qx, qy, qz, qw, px, py, pz, jx, jy, jz, 1, 0.5 * h)
    qx, qy, qz, qw, px, py, pz = _substep(qx, qy, qz, qw, px, py, pz, jx, jy, jz, 2, h)
    qx, qy, qz, qw, px, py, pz = _substep(qx, qy, qz, qw, px, py, pz, jx, jy, jz, 1, 0.5 * h)
    qx, qy, qz, qw, px, py, pz = _substep(qx, qy, qz, qw, px, py, pz, jx, jy, jz, 0, 0.5 * h)
    qx, qy, qz, qw = _unit(qx, qy, qz, qw)
    return qx, qy, qz, qw, px, py, pz


@njit(cache=True, inline="always")
def _unit(qx, qy, qz, qw):
    """q / |q|. Rotations keep |q| = 1 up to rounding, so with |q|^2 = 1 + eps the series
    1/sqrt(1 + eps) = 1 - eps/2 + 3 eps^2/8 - ... replaces a square root and a division:
    two terms for |eps| < 1e-9 (next 3 eps^2/8 < 4e-19), three for |eps| < 1e-6 (next
    5 eps^3/16 < 1e-18). Each step's rounding leaves |eps| near 1e-16, so the short form is
    the one taken; the sum of squares is a tree to keep the dependency chain short."""
    eps = (qx * qx + qy * qy) + (qz * qz + qw * qw) - 1.0
    if abs(eps) < 1e-9:
        scale = 1.0 - 0.5 * eps
    elif abs(eps) < 1e-6:
        scale = 1.0 - eps * (0.5 - 0.375 * eps)
    else:
        scale = 1.0 / np.sqrt(1.0 + eps)
    return qx * scale, qy * scale, qz * scale, qw * scale


@njit(cache=True, inline="always")
def _cos_sinc_half(rate2, h):
    """(cos(phi/2), sin(phi/2) / |Omega|) for the angle phi = |Omega| h, from |Omega|^2
    (rad^2/s^2) and h (s), without the square root of rate2 or a division while
    x = (phi/2)^2 <= 0.01: Taylor polynomials in x, to x^2 for x < 1e-6 (first omitted terms
    x^3/720 and x^3/5040, below 2e-21) and to x^5 above (below 1e-20 as in _cos_sin).
    DEM steps turn a body by far less than 1e-3 rad, so the short form is the usual one."""
    half2 = 0.25 * h * h * rate2
    if half2 > 0.01:
        rate = np.sqrt(rate2)
        return np.cos(0.5 * rate * h), np.sin(0.5 * rate * h) / rate
    if half2 < 1e-6:
        return (
            1.0 - half2 * (0.5 - half2 * (1.0 / 24.0)),
            0.5 * h * (1.0 - half2 * ((1.0 / 6.0) - half2 * (1.0 / 120.0))),
        )
    c = 1.0 - half2 * (1.0 / 2.0) * (
        1.0
        - half2
        * (1.0 / 12.0)
        * (1.0 - half2 * (1.0 / 30.0) * (1.0 - half2 * (1.0 / 56.0) * (1.0 - half2 * (1.0 / 90.0))))
    )
    sinc = 1.0 - half2 * (1.0 / 6.0) * (
        1.0
        - half2
        * (1.0 / 20.0)
        * (
            1.0
            - half2 * (1.0 / 42.0) * (1.0 - half2 * (1.0 / 72.0) * (1.0 - half2 * (1.0 / 110.0)))
        )
    )
    return c, 0.5 * h * sinc


@njit(cache=True, inline="always")
def _spherical_rotation(qx, qy, qz, qw, wx, wy, wz, h):
    """Exact torque-free rotation of a body with equal principal moments: Omega is constant
    and the body turns by phi = |Omega| h about it, q <- cos(phi/2) q + sin(phi/2) B(e) q
    with B(e) q the eq. 2.6 column for the unit rate e = Omega/|Omega|. B is linear in e, so
    sin(phi/2) B(e) q = (sin(phi/2)/|Omega|) B(Omega) q. Returns the unit q."""
    return _rotation_at_rate(qx, qy, qz, qw, wx, wy, wz, wx * wx + wy * wy + wz * wz, h)


@njit(cache=True, inline="always")
def _rotation_at_rate(qx, qy, qz, qw, wx, wy, wz, rate2, h):
    """_spherical_rotation given |Omega|^2 = rate2 as well, which a caller may know before
    Omega itself."""
    ch, k = _cos_sinc_half(rate2, h)
    bx = qw * wx - qz * wy + qy * wz
    by = qz * wx + qw * wy - qx * wz
    bz = -qy * wx + qx * wy + qw * wz
    bw = -qx * wx - qy * wy - qz * wz
    return _unit(ch * qx + k * bx, ch * qy + k * by, ch * qz + k * bz, ch * qw + k * bw)


@njit(cache=True, inline="always")
def _axisymmetric_flow(q, w, inertia, inverse_inertia, axis, h):
    """Exact torque-free rotation over h of a body whose two moments other than axis's are
    equal (module docstring): the sub-flow about the symmetry axis at rate
    (1/I_s - 1/I_perp) Pi_s, then the rotation about Pi at |Pi| / I_perp. Returns (q, Omega)."""
    j_s = inverse_inertia[axis]
    other = 1 if axis == 0 else 0
    j_perp = inverse_inertia[other]
    rate = j_s - j_perp
    px, py, pz = inertia[0] * w[0], inertia[1] * w[1], inertia[2] * w[2]
    # The sub-flow turns Pi about the symmetry axis and keeps |Pi|, so the rate of the second
    # rotation is known at the start: the two no longer wait on each other.
    rate2 = (px * px + py * py + pz * pz) * (j_perp * j_perp)
    qx, qy, qz, qw, px, py, pz = _substep(
        q[0], q[1], q[2], q[3], px, py, pz, rate, rate, rate, axis, h
    )
    q = _rotation_at_rate(qx, qy, qz, qw, px * j_perp, py * j_perp, pz * j_perp, rate2, h)
    return q, (px * inverse_inertia[0], py * inverse_inertia[1], pz * inverse_inertia[2])


@njit(cache=True)
def free_rotation(q, omega_body, inertia, h):
    """Advance one body's orientation and body rate through torque-free motion over h s, as
    the drift does. Returns (q_new (4,), omega_new (3,))."""
    _, q, w = drift_values(
        h,
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0),
        (q[0], q[1], q[2], q[3]),
        (omega_body[0], omega_body[1], omega_body[2]),
        (inertia[0], inertia[1], inertia[2]),
        (1.0 / inertia[0], 1.0 / inertia[1], 1.0 / inertia[2]),
    )
    return np.array([q[0], q[1], q[2], q[3]]), np.array([w[0], w[1], w[2]])


# The per-particle updates take and return tuples, never arrays: an inline function with
# array arguments and a branch makes numba reference-count those arrays on every call, which
# made the kick five times slower.
@njit(cache=True, inline="always")
def kick_translation(h, v, f, inverse_mass, gravity):
    """Half-kick of one particle's velocity: v += h (F/m + g). v (m/s), f = F (N) and gravity
    (m/s^2) as tuples, inverse_mass 1/kg, h s. Returns v."""
    return (
        v[0] + h * (f[0] * inverse_mass + gravity[0]),
        v[1] + h * (f[1] * inverse_mass + gravity[1]),
        v[2] + h * (f[2] * inverse_mass + gravity[2]),
    )


@njit(cache=True, inline="always")
def kick_rotation(h, w, r, t, inverse_inertia):
    """Half-kick of one particle's body rate: Omega += h (R(q) M) / I. w = Omega (rad/s,
    particle frame), r = rows of R(q) (draft eq. 2.4, row-major 9-tuple), t = M (N m,
    inertial frame), inverse_inertia (1/(kg m^2), principal) as tuples; h s. Returns w."""
    tx, ty, tz = t[0], t[1], t[2]
    if tx != 0.0 or ty != 0.0 or tz != 0.0:
        mx, my, mz = to_body_frame(r, (tx, ty, tz))
        w = (
            w[0] + h * mx * inverse_inertia[0],
            w[1] + h * my * inverse_inertia[1],
            w[2] + h * mz * inverse_inertia[2],
        )
    return w


@njit(cache=True, inline="always")
def kick_values(h, v, w, r, f, t, inverse_mass, inverse_inertia, gravity):
    """Half-kick of one particle: v += h (F/m + g); Omega += h (R(q) M) / I (kick_translation,
    kick_rotation). Returns (v, w)."""
    return (
        kick_translation(h, v, f, inverse_mass, gravity),
        kick_rotation(h, w, r, t, inverse_inertia),
    )


@njit(cache=True, inline="always")
def drift_rotation(h, q, w, inertia, inverse_inertia):
    """Torque-free rotation of one particle over h s: (q, Omega) advanced by the free-rotation
    splitting (exactly, for three or two equal moments). Tuples in (SI); returns (q, w)."""
    if w[0] != 0.0 or w[1] != 0.0 or w[2] != 0.0:
        ix, iy, iz = inertia[0], inertia[1], inertia[2]
        if ix == iy and iy == iz:
            q = _spherical_rotation(q[0], q[1], q[2], q[3], w[0], w[1], w[2], h)
        elif iy == iz or ix == iz or ix == iy:  # noqa: SIM109 (plain compares in the kernel)
            axis = 0 if iy == iz else (1 if ix == iz else 2)
            q, w = _axisymmetric_flow(q, w, inertia, inverse_inertia, axis, h)
        else:
            jx, jy, jz = inverse_inertia[0], inverse_inertia[1], inverse_inertia[2]
            qx, qy, qz, qw, px, py, pz = _free_flow(
                q[0], q[1], q[2], q[3], ix * w[0], iy * w[1], iz * w[2], jx, jy, jz, h
            )
            q = (qx, qy, qz, qw)
            w = (px * jx, py * jy, pz * jz)
    return q, w


@njit(cache=True, inline="always")
def drift_values(h, x, v, q, w, inertia, inverse_inertia):
    """Drift of one particle over h s: x += h v, and drift_rotation. Tuples in (SI); returns
    (x, q, w)."""
    q, w = drift_rotation(h, q, w, inertia, inverse_inertia)
    return (x[0] + h * v[0], x[1] + h * v[1], x[2] + h * v[2]), q, w


@njit(cache=True)
def kick(h, velocity, omega_body, quaternion, force, torque, mass, inertia, gravity):
    """Half-kick of every particle in place, one thread (see kick_values); mass (N,) kg,
    inertia (N, 3) kg m^2."""
    g = (gravity[0], gravity[1], gravity[2])
    for n in range(velocity.shape[0]):
        v, w = kick_values(
            h,
            (velocity[n, 0], velocity[n, 1], velocity[n, 2]),
            (omega_body[n, 0], omega_body[n, 1], omega_body[n, 2]),
            rotation_rows((quaternion[n, 0], quaternion[n, 1], quaternion[n, 2], quaternion[n, 3])),
            (force[n, 0], force[n, 1], force[n, 2]),
            (torque[n, 0], torque[n, 1], torque[n, 2]),
            1.0 / mass[n],
            (1.0 / inertia[n, 0], 1.0 / inertia[n, 1], 1.0 / inertia[n, 2]),
            g,
        )
        for k in range(3):
            velocity[n, k] = v[k]
            omega_body[n, k] = w[k]


@njit(cache=True)
def drift(h, position, quaternion, velocity, omega_body, inertia):
    """Drift of every particle in place, one thread (see drift_values)."""
    for n in range(position.shape[0]):
        x, q, w = drift_values(
            h,
            (position[n, 0], position[n, 1], position[n, 2]),
            (velocity[n, 0], velocity[n, 1], velocity[n, 2]),
            (quaternion[n, 0], quaternion[n, 1], quaternion[n, 2], quaternion[n, 3]),
            (omega_body[n, 0], omega_body[n, 1], omega_body[n, 2]),
            (inertia[n, 0], inertia[n, 1], inertia[n, 2]),
            (1.0 / inertia[n, 0], 1.0 / inertia[n, 1], 1.0 / inertia[n, 2]),
        )
        for k in range(3):
            position[n, k] = x[k]
            omega_body[n, k] = w[k]
        for k in range(4):
            quaternion[n, k] = q[k]
