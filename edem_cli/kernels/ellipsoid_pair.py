"""Narrow phase for two ellipsoids: separation test, contact points, normal, overlap, curvature.

Geometry (PHYSICS.md sections 2-3). Work in the scaled frame of ellipsoid 1,
y = diag(1/a1) R1 (x - c1), where ellipsoid 1 is the unit sphere, Q1 = diag(1, 1, 1, -1), and
ellipsoid 2 is P2(y) = y^T A y + 2 u^T y + w (A positive definite). The map is affine, so the
signs of det(lambda Q1 + Q2) and the tangency of level surfaces are unchanged by it.

Separation (Wang, Wang & Kim 2001): with f(lambda) = det(lambda Q1 + Q2), the ellipsoids are
separated iff f has two distinct positive roots. By the Schur complement
    f(lambda) = det(lambda I + A) h(lambda),   h(lambda) = w - lambda - u^T (lambda I + A)^-1 u,
and det(lambda I + A) > 0 for lambda > 0, so the positive roots of f are those of h. h is
concave on lambda > 0, so f has two distinct positive roots iff max h > 0, one double root
(external touching) iff max h = 0, and none (overlap) otherwise.

Contact point (level surfaces, draft eqs. 2.19-2.22): y(tau) = -(A + tau I)^-1 u and
g(tau) = |y(tau)|^2 - 1 = P1(y(tau)). g falls monotonically from g(0) = |centre of 2|^2 - 1 to
-1; its unique positive root tau* gives the point of ellipsoid 1's surface where the level
surfaces of P2 touch it (the point of 1 deepest in 2). Since h'(lambda) = g(lambda), tau*
also maximises h, and max h = P2(y(tau*)): one root solve decides separation and gives the
contact point. g(0) <= 0 (the centre of 2 inside 1) is a pathological deep overlap.

Everything is scalar code on tuples: it runs for every candidate pair every step.
"""

import numpy as np
from numba import njit

from edem_cli.kernels.quaternion import rotation_rows

MAX_NEWTON = 60
PATHOLOGICAL = -1
SEPARATED = 0
OVERLAPPING = 1


@njit(cache=True, inline="always")
def _scaled_quadric(r1, s1, r2, i2, d):
    """A (6-tuple a11 a12 a13 a22 a23 a33), u, w of ellipsoid 2 in the scaled frame of 1.
    r1, r2: 9-tuples of R; s1: semi-axes of 1; i2: inverse semi-axes of 2;
    d = c2 - c1 (inertial)."""
    # M = R2 R1^T diag(s1) (row-major 9-tuple), m = R2 d, D2 = diag(1/s2^2).
    mk0 = (r2[0] * r1[0] + r2[1] * r1[1] + r2[2] * r1[2]) * s1[0]
    mk1 = (r2[0] * r1[3] + r2[1] * r1[4] + r2[2] * r1[5]) * s1[1]
    mk2 = (r2[0] * r1[6] + r2[1] * r1[7] + r2[2] * r1[8]) * s1[2]
    mk3 = (r2[3] * r1[0] + r2[4] * r1[1] + r2[5] * r1[2]) * s1[0]
    mk4 = (r2[3] * r1[3] + r2[4] * r1[4] + r2[5] * r1[5]) * s1[1]
    mk5 = (r2[3] * r1[6] + r2[4] * r1[7] + r2[5] * r1[8]) * s1[2]
    mk6 = (r2[6] * r1[0] + r2[7] * r1[1] + r2[8] * r1[2]) * s1[0]
    mk7 = (r2[6] * r1[3] + r2[7] * r1[4] + r2[8] * r1[5]) * s1[1]
    mk8 = (r2[6] * r1[6] + r2[7] * r1[7] + r2[8] * r1[8]) * s1[2]
    mk = (mk0, mk1, mk2, mk3, mk4, mk5, mk6, mk7, mk8)
    m0 = r2[0] * d[0] + r2[1] * d[1] + r2[2] * d[2]
    m1 = r2[3] * d[0] + r2[4] * d[1] + r2[5] * d[2]
    m2 = r2[6] * d[0] + r2[7] * d[1] + r2[8] * d[2]
    i0, i1, i2 = i2[0] * i2[0], i2[1] * i2[1], i2[2] * i2[2]
    a11 = i0 * mk[0] * mk[0] + i1 * mk[3] * mk[3] + i2 * mk[6] * mk[6]
    a12 = i0 * mk[0] * mk[1] + i1 * mk[3] * mk[4] + i2 * mk[6] * mk[7]
    a13 = i0 * mk[0] * mk[2] + i1 * mk[3] * mk[5] + i2 * mk[6] * mk[8]
    a22 = i0 * mk[1] * mk[1] + i1 * mk[4] * mk[4] + i2 * mk[7] * mk[7]
    a23 = i0 * mk[1] * mk[2] + i1 * mk[4] * mk[5] + i2 * mk[7] * mk[8]
    a33 = i0 * mk[2] * mk[2] + i1 * mk[5] * mk[5] + i2 * mk[8] * mk[8]
    u0 = -(i0 * mk[0] * m0 + i1 * mk[3] * m1 + i2 * mk[6] * m2)
    u1 = -(i0 * mk[1] * m0 + i1 * mk[4] * m1 + i2 * mk[7] * m2)
    u2 = -(i0 * mk[2] * m0 + i1 * mk[5] * m1 + i2 * mk[8] * m2)
    w = i0 * m0 * m0 + i1 * m1 * m1 + i2 * m2 * m2 - 1.0
    return (a11, a12, a13, a22, a23, a33), (u0, u1, u2), w


@njit(cache=True, inline="always")
def _shifted_inverse(a, tau):
    """(A + tau I)^-1 of a symmetric positive definite 3x3 (6-tuples) by cofactors."""
    a11, a12, a13 = a[0] + tau, a[1], a[2]
    a22, a23, a33 = a[3] + tau, a[4], a[5] + tau
    c11 = a22 * a33 - a23 * a23
    c12 = a13 * a23 - a12 * a33
    c13 = a12 * a23 - a13 * a22
    c22 = a11 * a33 - a13 * a13
    c23 = a12 * a13 - a11 * a23
    c33 = a11 * a22 - a12 * a12
    inv_det = 1.0 / (a11 * c11 + a12 * c12 + a13 * c13)
    return (c11 * inv_det, c12 * inv_det, c13 * inv_det, c22 * inv_det, c23 * inv_det,
            c33 * inv_det)


@njit(cache=True, inline="always")
def _sym_apply(m, v):
    return (m[0] * v[0] + m[1] * v[1] + m[2] * v[2],
            m[1] * v[0] + m[3] * v[1] + m[4] * v[2],
            m[2] * v[0] + m[4] * v[1] + m[5] * v[2])


@njit(cache=True, inline="always")
def level_surface_root(a, u, w, tau_guess, certify):
    """Unique positive root tau* of g(tau) = |(A + tau I)^-1 u|^2 - 1 by bracketed Halley
    iteration (g is convex and decreasing; the caller has checked g(0) > 0). Returns (tau*,
    y(tau*) as a 3-tuple, separated).

    With B = A + tau I, y = -B^-1 u and z = B^-1 y: dy/dtau = -z, g' = -2 y.z and, B being
    symmetric, g'' = 6 |z|^2, so Halley's step -2 g g' / (2 g'^2 - g g'') costs no more than
    Newton's and converges cubically. A step s below 1e-5 tau leaves an error of order
    (s/tau)^3 tau < 1e-15 tau, so it is taken as the last one, and y moves with it to second
    order, y(tau + s) = y - s z + s^2 B^-1 z.

    With `certify` and a warm start tau_guess > 0, the first iteration also evaluates
    h(tau_guess) = w - tau + u . y (module docstring); h > 0 anywhere proves max h > 0, i.e.
    separation, and the solve stops at once with separated = True (tau is then tau_guess).
    This is the cheap rejection of near-but-not-touching pairs."""
    lo, hi = 0.0, np.inf
    tau = tau_guess if tau_guess > 0.0 else 1.0
    y = (0.0, 0.0, 0.0)
    separated = False
    for iteration in range(MAX_NEWTON):
        inv = _shifted_inverse(a, tau)
        x = _sym_apply(inv, u)
        y = (-x[0], -x[1], -x[2])
        if (certify and iteration == 0 and tau_guess > 0.0
                and w - tau + u[0] * y[0] + u[1] * y[1] + u[2] * y[2] > 0.0):
            separated = True
            break
        g = y[0] * y[0] + y[1] * y[1] + y[2] * y[2] - 1.0
        if g == 0.0:
            break
        if g > 0.0:
            lo = tau
        else:
            hi = tau
        z = _sym_apply(inv, y)
        slope = -2.0 * (y[0] * z[0] + y[1] * z[1] + y[2] * z[2])
        bend = 6.0 * (z[0] * z[0] + z[1] * z[1] + z[2] * z[2])
        denominator = 2.0 * slope * slope - g * bend
        if denominator > 0.0:
            step = -2.0 * g * slope / denominator
        else:
            step = -g / slope
        new = tau + step
        if lo < new < hi and abs(step) <= 1e-5 * tau:
            v = _sym_apply(inv, z)
            s2 = step * step
            y = (y[0] - step * z[0] + s2 * v[0], y[1] - step * z[1] + s2 * v[1],
                 y[2] - step * z[2] + s2 * v[2])
            tau = new
            break
        if not (lo < new < hi):
            new = 0.5 * (lo + hi) if hi < np.inf else 2.0 * tau + 1.0
        tau = new
    return tau, y, separated


@njit(cache=True, inline="always")
def mean_curvature(p, s):
    """Mean curvature (1/m) of the ellipsoid surface at particle-frame point p (draft
    eq. 2.32 in the form of PHYSICS.md section 4):
    H = h^3 (a^2 + b^2 + c^2 - x^2 - y^2 - z^2) / (2 a^2 b^2 c^2),
    h = (x^2/a^4 + y^2/b^4 + z^2/c^4)^(-1/2)."""
    a2, b2, c2 = s[0] * s[0], s[1] * s[1], s[2] * s[2]
    h = 1.0 / np.sqrt(p[0] * p[0] / (a2 * a2) + p[1] * p[1] / (b2 * b2)
                      + p[2] * p[2] / (c2 * c2))
    return h * h * h * (a2 + b2 + c2 - p[0] * p[0] - p[1] * p[1] - p[2] * p[2]) / (
        2.0 * a2 * b2 * c2)


@njit(cache=True, inline="always")
def _deepest_point(r1, s1, i1, r2, i2, d, tau_guess, certify):
    """Point of ellipsoid 1's surface deepest in ellipsoid 2 (inertial offset from c1),
    the outward unit normal of 1 there, 1's mean curvature there, tau*, P2 at the point,
    whether centre 2 lies outside 1, and whether a warm start certified separation (see
    level_surface_root; the geometry is then zero). i1, i2: inverse semi-axes."""
    # Centre of 2 in the scaled frame of 1: outside 1 iff g(0) > 0.
    c0 = (r1[0] * d[0] + r1[1] * d[1] + r1[2] * d[2]) * i1[0]
    c1 = (r1[3] * d[0] + r1[4] * d[1] + r1[5] * d[2]) * i1[1]
    c2 = (r1[6] * d[0] + r1[7] * d[1] + r1[8] * d[2]) * i1[2]
    outside = c0 * c0 + c1 * c1 + c2 * c2 > 1.0
    a, u, w = _scaled_quadric(r1, s1, r2, i2, d)
    separated = False
    if outside:
        tau, y, separated = level_surface_root(a, u, w, tau_guess, certify)
    else:
        tau, y = 0.0, (-c0, -c1, -c2)
    offset = (0.0, 0.0, 0.0)
    n = (0.0, 0.0, 0.0)
    curvature = 0.0
    p2_value = 1.0
    if not separated:
        p2_value = w - tau + u[0] * y[0] + u[1] * y[1] + u[2] * y[2]
        p = (s1[0] * y[0], s1[1] * y[1], s1[2] * y[2])
        g = (y[0] * i1[0], y[1] * i1[1], y[2] * i1[2])
        offset = (r1[0] * p[0] + r1[3] * p[1] + r1[6] * p[2],
                  r1[1] * p[0] + r1[4] * p[1] + r1[7] * p[2],
                  r1[2] * p[0] + r1[5] * p[1] + r1[8] * p[2])
        n = (r1[0] * g[0] + r1[3] * g[1] + r1[6] * g[2],
             r1[1] * g[0] + r1[4] * g[1] + r1[7] * g[2],
             r1[2] * g[0] + r1[5] * g[1] + r1[8] * g[2])
        scale = 1.0 / np.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
        n = (n[0] * scale, n[1] * scale, n[2] * scale)
        curvature = mean_curvature(p, s1)
    return offset, n, curvature, tau, p2_value, outside, separated


@njit(cache=True)
def deepest_point(r1, s1, r2, s2, d, tau_guess):
    """Point of ellipsoid 1's surface deepest in ellipsoid 2 (inertial offset from c1),
    the outward unit normal of 1 there, 1's mean curvature there, tau*, P2 at the point
    and whether centre 2 lies outside 1. r1, r2: rows of R; s1, s2: semi-axes."""
    i1 = (1.0 / s1[0], 1.0 / s1[1], 1.0 / s1[2])
    i2 = (1.0 / s2[0], 1.0 / s2[1], 1.0 / s2[2])
    offset, n, curvature, tau, p2_value, outside, _ = _deepest_point(
        r1, (s1[0], s1[1], s1[2]), i1, r2, i2, d, tau_guess, False)
    return offset, n, curvature, tau, p2_value, outside


@njit(cache=True)
def pair_contact(q1, s1, q2, s2, d, tau1_guess, tau2_guess):
    """Contact geometry of ellipsoids 1, 2 (quaternions q, semi-axes s) whose centres differ
    by d = c2 - c1 (m, minimum image).

    Returns (status, overlap delta (m), normal n from 1 to 2, contact point x_C - c1 (m),
    H1, H2 (1/m), tau1, tau2). status is OVERLAPPING, SEPARATED, or PATHOLOGICAL (a centre
    inside the other body); the geometry is only meaningful when OVERLAPPING.
    x_C = (x_C,1 + x_C,2)/2 and delta = |x_C,1 - x_C,2| (PHYSICS.md section 3)."""
    return pair_contact_rows(rotation_rows(q1), s1, rotation_rows(q2), s2, d, tau1_guess,
                             tau2_guess)


@njit(cache=True, error_model="numpy")
def pair_contact_rows(r1, s1, r2, s2, d, tau1_guess, tau2_guess):
    """pair_contact with the rotations R(q1), R(q2) given as row-major 9-tuples. A warm
    start tau1_guess > 0 that certifies separation returns SEPARATED with tau1 unchanged."""
    i1 = (1.0 / s1[0], 1.0 / s1[1], 1.0 / s1[2])
    i2 = (1.0 / s2[0], 1.0 / s2[1], 1.0 / s2[2])
    off1, n1, h1, tau1, p2_at_1, outside1, certified = _deepest_point(
        r1, s1, i1, r2, i2, d, tau1_guess, True)
    zero3 = (0.0, 0.0, 0.0)
    status, delta, mid, h2, tau2 = SEPARATED, 0.0, zero3, 0.0, tau2_guess
    if not outside1:
        status = PATHOLOGICAL
    elif not certified and p2_at_1 < 0.0:
        neg = (-d[0], -d[1], -d[2])
        off2, n2, h2, tau2, p1_at_2, outside2, _ = _deepest_point(r2, s2, i2, r1, i1, neg,
                                                                 tau2_guess, False)
        if not outside2:
            status = PATHOLOGICAL
        else:
            # x_C,2 - c1 = d + off2
            e = (d[0] + off2[0] - off1[0], d[1] + off2[1] - off1[1],
                 d[2] + off2[2] - off1[2])
            delta = np.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
            mid = (off1[0] + 0.5 * e[0], off1[1] + 0.5 * e[1], off1[2] + 0.5 * e[2])
            status = OVERLAPPING
    return status, delta, n1, mid, h1, h2, tau1, tau2
