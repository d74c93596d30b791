"""Narrow phase for two ellipsoids: separation test, contact points, normal, overlap, curvature.

Geometry (docs/physics.md sections 2-3). Work in the scaled frame of ellipsoid 1,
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

from edem_cli.kernels.quaternion import rotation_rows, to_body_frame, to_inertial_frame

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
    m0, m1, m2 = to_body_frame(r2, d)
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
def symmetry_axis(s):
    """Index of the odd semi-axis of a spheroid (two equal semi-axes in s), 0 for a sphere,
    -1 for a triaxial ellipsoid."""
    if s[1] == s[2]:
        return 0
    if s[0] == s[2]:
        return 1
    if s[0] == s[1]:
        return 2
    return -1


@njit(cache=True, inline="always")
def _scaled_quadric_spheroid(r1, s1, r2, i2, axis2, d, rd):
    """_scaled_quadric for a spheroid 2 with symmetry axis index axis2; rd = R1 d.

    In the inertial frame ellipsoid 2 is (x - c2)^T Q2 (x - c2) = 1 with
    Q2 = beta I + kappa e e^T, e = R2^T e_axis2 (its symmetry axis, a row of R2),
    beta = 1/b^2 (b the equal semi-axes), kappa = 1/a^2 - beta (a the odd one). With
    x = c1 + R1^T S1 y and v = S1 R1 e:
        A = beta S1^2 + kappa v v^T,  u = -(beta S1 R1 d + kappa (e.d) v),
        w = beta |d|^2 + kappa (e.d)^2 - 1,
    about a third of the general build's arithmetic."""
    k = 3 * axis2
    e0, e1, e2 = r2[k], r2[k + 1], r2[k + 2]
    perpendicular = i2[1] if axis2 == 0 else i2[0]
    beta = perpendicular * perpendicular
    kappa = i2[axis2] * i2[axis2] - beta
    t = to_body_frame(r1, (e0, e1, e2))
    v0, v1, v2 = s1[0] * t[0], s1[1] * t[1], s1[2] * t[2]
    ed = e0 * d[0] + e1 * d[1] + e2 * d[2]
    kv0, kv1, kv2 = kappa * v0, kappa * v1, kappa * v2
    a = (
        beta * s1[0] * s1[0] + kv0 * v0,
        kv0 * v1,
        kv0 * v2,
        beta * s1[1] * s1[1] + kv1 * v1,
        kv1 * v2,
        beta * s1[2] * s1[2] + kv2 * v2,
    )
    u = (
        -(beta * s1[0] * rd[0] + ed * kv0),
        -(beta * s1[1] * rd[1] + ed * kv1),
        -(beta * s1[2] * rd[2] + ed * kv2),
    )
    w = beta * (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) + kappa * ed * ed - 1.0
    return a, u, w


@njit(cache=True, inline="always")
def _shifted_cofactors(a, tau):
    """Cofactors C of A + tau I (symmetric 3x3 as 6-tuples) and 1 / det(A + tau I), so that
    (A + tau I)^-1 = C / det."""
    a11, a12, a13 = a[0] + tau, a[1], a[2]
    a22, a23, a33 = a[3] + tau, a[4], a[5] + tau
    c11 = a22 * a33 - a23 * a23
    c12 = a13 * a23 - a12 * a33
    c13 = a12 * a23 - a13 * a22
    c22 = a11 * a33 - a13 * a13
    c23 = a12 * a13 - a11 * a23
    c33 = a11 * a22 - a12 * a12
    return (c11, c12, c13, c22, c23, c33), 1.0 / (a11 * c11 + a12 * c12 + a13 * c13)


@njit(cache=True, inline="always")
def _sym_apply(m, v):
    return (
        m[0] * v[0] + m[1] * v[1] + m[2] * v[2],
        m[1] * v[0] + m[3] * v[1] + m[4] * v[2],
        m[2] * v[0] + m[4] * v[1] + m[5] * v[2],
    )


@njit(cache=True, inline="always")
def _halley_terms(a, u, tau):
    """The arithmetic of one Halley iteration at tau (see level_surface_root), without
    branches, so that two solves can overlap: y = -(A + tau I)^-1 u, g = |y|^2 - 1,
    z = (A + tau I)^-1 y, v = (A + tau I)^-1 z and Halley's step (Newton's where Halley's
    denominator is not positive). Each product is taken with the cofactors and scaled by
    1/det afterwards, so the division runs alongside the first product instead of before it:
    the iteration is a chain of dependent operations, and its latency is the cost."""
    cofactors, inverse_det = _shifted_cofactors(a, tau)
    x = _sym_apply(cofactors, u)
    y = (-x[0] * inverse_det, -x[1] * inverse_det, -x[2] * inverse_det)
    g = y[0] * y[0] + y[1] * y[1] + y[2] * y[2] - 1.0
    x = _sym_apply(cofactors, y)
    z = (x[0] * inverse_det, x[1] * inverse_det, x[2] * inverse_det)
    x = _sym_apply(cofactors, z)
    v = (x[0] * inverse_det, x[1] * inverse_det, x[2] * inverse_det)
    slope = -2.0 * (y[0] * z[0] + y[1] * z[1] + y[2] * z[2])
    bend = 6.0 * (z[0] * z[0] + z[1] * z[1] + z[2] * z[2])
    denominator = 2.0 * slope * slope - g * bend
    step = -2.0 * g * slope / denominator if denominator > 0.0 else -g / slope
    return y, g, z, v, step


@njit(cache=True, inline="always")
def _halley_update(terms, u, w, tau, lo, hi, certify):
    """The decisions of one bracketed Halley iteration from tau with the bracket (lo, hi),
    given _halley_terms at tau. Returns (tau, y, lo, hi, finished, separated): finished when
    g = 0 or the step fell below 1e-5 tau (tau and y are then final); separated (and
    finished) when `certify` and h(tau) = w - tau + u.y > 0. Unfinished, tau is the next
    iterate and y that of the old one."""
    y, g, z, v, step = terms
    if certify and w - tau + u[0] * y[0] + u[1] * y[1] + u[2] * y[2] > 0.0:
        return tau, y, lo, hi, True, True
    if g == 0.0:
        return tau, y, lo, hi, True, False
    if g > 0.0:
        lo = tau
    else:
        hi = tau
    new = tau + step
    if lo < new < hi and abs(step) <= 1e-5 * tau:
        s2 = step * step
        y = (
            y[0] - step * z[0] + s2 * v[0],
            y[1] - step * z[1] + s2 * v[1],
            y[2] - step * z[2] + s2 * v[2],
        )
        return new, y, lo, hi, True, False
    if not (lo < new < hi):
        new = 0.5 * (lo + hi) if hi < np.inf else 2.0 * tau + 1.0
    return new, y, lo, hi, False, False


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
        tau, y, lo, hi, finished, separated = _halley_update(
            _halley_terms(a, u, tau),
            u,
            w,
            tau,
            lo,
            hi,
            certify and iteration == 0 and tau_guess > 0.0,
        )
        if finished:
            break
    return tau, y, separated


@njit(cache=True, inline="always")
def mean_curvature(p, s):
    """Mean curvature (1/m) of the ellipsoid surface at particle-frame point p (draft
    eq. 2.32 in the form of docs/physics.md section 4):
    H = h^3 (a^2 + b^2 + c^2 - x^2 - y^2 - z^2) / (2 a^2 b^2 c^2),
    h = (x^2/a^4 + y^2/b^4 + z^2/c^4)^(-1/2)."""
    a2, b2, c2 = s[0] * s[0], s[1] * s[1], s[2] * s[2]
    h = 1.0 / np.sqrt(p[0] * p[0] / (a2 * a2) + p[1] * p[1] / (b2 * b2) + p[2] * p[2] / (c2 * c2))
    return (
        h * h * h * (a2 + b2 + c2 - p[0] * p[0] - p[1] * p[1] - p[2] * p[2]) / (2.0 * a2 * b2 * c2)
    )


@njit(cache=True, inline="always")
def _surface_geometry(r1, s1, i1, y, tau, u, w):
    """At the point y of the scaled unit sphere of ellipsoid 1 (solution tau of
    level_surface_root for the quadric (A, u, w) of 2): the inertial offset R1^T S1 y from c1,
    the outward unit normal, the mean curvature, and P2 there (= h(tau)).

    The gradient direction in the particle frame is g = y / s1 (componentwise), and with
    p = s1 y, p / s1^2 = g, so mean_curvature's h is 1/|g|, the normal's own scale, and its
    1 / (2 a^2 b^2 c^2) is (i1_0 i1_1 i1_2)^2 / 2: one square root and one division."""
    p2_value = w - tau + u[0] * y[0] + u[1] * y[1] + u[2] * y[2]
    p = (s1[0] * y[0], s1[1] * y[1], s1[2] * y[2])
    g = (y[0] * i1[0], y[1] * i1[1], y[2] * i1[2])
    offset = to_inertial_frame(r1, p)
    h = 1.0 / np.sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2])
    normal = to_inertial_frame(r1, g)
    n = (normal[0] * h, normal[1] * h, normal[2] * h)
    volume = i1[0] * i1[1] * i1[2]
    curvature = (
        h
        * h
        * h
        * (s1[0] * s1[0] + s1[1] * s1[1] + s1[2] * s1[2] - p[0] * p[0] - p[1] * p[1] - p[2] * p[2])
        * 0.5
        * volume
        * volume
    )
    return offset, n, curvature, p2_value


@njit(cache=True, inline="always")
def _quadric_in_frame_of(r1, s1, r2, i2, axis2, d, rd):
    """(A, u, w) of ellipsoid 2 in the scaled frame of 1; rd = R1 d."""
    if axis2 >= 0:
        return _scaled_quadric_spheroid(r1, s1, r2, i2, axis2, d, rd)
    return _scaled_quadric(r1, s1, r2, i2, d)


@njit(cache=True)
def deepest_point(r1, s1, r2, s2, d, tau_guess):
    """Point of ellipsoid 1's surface deepest in ellipsoid 2 (inertial offset from c1),
    the outward unit normal of 1 there, 1's mean curvature there, tau*, P2 at the point
    and whether centre 2 lies outside 1. r1, r2: rows of R; s1, s2: semi-axes."""
    s1 = (s1[0], s1[1], s1[2])
    i1 = (1.0 / s1[0], 1.0 / s1[1], 1.0 / s1[2])
    i2 = (1.0 / s2[0], 1.0 / s2[1], 1.0 / s2[2])
    rd = to_body_frame(r1, d)
    # Centre of 2 in the scaled frame of 1: outside 1 iff g(0) > 0.
    centre = (rd[0] * i1[0], rd[1] * i1[1], rd[2] * i1[2])
    outside = centre[0] * centre[0] + centre[1] * centre[1] + centre[2] * centre[2] > 1.0
    a, u, w = _quadric_in_frame_of(r1, s1, r2, i2, symmetry_axis(s2), d, rd)
    if outside:
        tau, y, _ = level_surface_root(a, u, w, tau_guess, False)
    else:
        tau, y = 0.0, (-centre[0], -centre[1], -centre[2])
    offset, n, curvature, p2_value = _surface_geometry(r1, s1, i1, y, tau, u, w)
    return offset, n, curvature, tau, p2_value, outside


@njit(cache=True)
def pair_contact(q1, s1, q2, s2, d, tau1_guess, tau2_guess):
    """Contact geometry of ellipsoids 1, 2 (quaternions q, semi-axes s) whose centres differ
    by d = c2 - c1 (m, minimum image).

    Returns (status, overlap delta (m), normal n from 1 to 2, contact point x_C - c1 (m),
    H1, H2 (1/m), tau1, tau2). status is OVERLAPPING, SEPARATED, or PATHOLOGICAL (a centre
    inside the other body); the geometry is only meaningful when OVERLAPPING.
    x_C = (x_C,1 + x_C,2)/2 and delta = |x_C,1 - x_C,2| (docs/physics.md section 3)."""
    return pair_contact_rows(
        rotation_rows(q1), s1, rotation_rows(q2), s2, d, tau1_guess, tau2_guess
    )


@njit(cache=True, error_model="numpy")
def pair_contact_rows(r1, s1, r2, s2, d, tau1_guess, tau2_guess):
    """pair_contact with the rotations R(q1), R(q2) given as row-major 9-tuples."""
    return pair_contact_inverse(
        r1,
        s1,
        (1.0 / s1[0], 1.0 / s1[1], 1.0 / s1[2]),
        r2,
        s2,
        (1.0 / s2[0], 1.0 / s2[1], 1.0 / s2[2]),
        d,
        tau1_guess,
        tau2_guess,
    )


@njit(cache=True, error_model="numpy", inline="always")
def pair_contact_inverse(r1, s1, i1, r2, s2, i2, d, tau1_guess, tau2_guess):
    """pair_contact_rows with the inverse semi-axes i1, i2 (1/m) given too: six divisions
    cost as much as a fifth of the rest. A warm start tau1_guess > 0 that certifies
    separation returns SEPARATED with both taus unchanged.

    The two level-surface solves (the point of 1 deepest in 2, tau1, and of 2 deepest in 1,
    tau2) are independent, and each iteration is one long chain of dependent operations, so
    they run in lock step: the processor overlaps the two chains. The second solve is
    wasted only for a pair that the first finds separated without a certificate. Inlined
    into the pair kernel: a call would pass its 35 inputs through memory (8% of case (b))."""
    zero3 = (0.0, 0.0, 0.0)
    neg = (-d[0], -d[1], -d[2])
    rd1, rd2 = to_body_frame(r1, d), to_body_frame(r2, neg)
    # Each centre in the scaled frame of the other body: inside it is pathological.
    c1 = (rd1[0] * i1[0], rd1[1] * i1[1], rd1[2] * i1[2])
    c2 = (rd2[0] * i2[0], rd2[1] * i2[1], rd2[2] * i2[2])
    if (
        c1[0] * c1[0] + c1[1] * c1[1] + c1[2] * c1[2] <= 1.0
        or c2[0] * c2[0] + c2[1] * c2[1] + c2[2] * c2[2] <= 1.0
    ):
        return PATHOLOGICAL, 0.0, zero3, zero3, 0.0, 0.0, tau1_guess, tau2_guess
    a1, u1, w1 = _quadric_in_frame_of(r1, s1, r2, i2, symmetry_axis(s2), d, rd1)
    a2, u2, w2 = _quadric_in_frame_of(r2, s2, r1, i1, symmetry_axis(s1), neg, rd2)
    tau_1 = tau1_guess if tau1_guess > 0.0 else 1.0
    tau_2 = tau2_guess if tau2_guess > 0.0 else 1.0
    lo1, hi1, lo2, hi2 = 0.0, np.inf, 0.0, np.inf
    y1 = y2 = zero3
    done1 = done2 = separated = False
    for iteration in range(MAX_NEWTON):
        certify = iteration == 0 and tau1_guess > 0.0
        if not (done1 or done2):
            terms1, terms2 = _halley_terms(a1, u1, tau_1), _halley_terms(a2, u2, tau_2)
            tau_1, y1, lo1, hi1, done1, separated = _halley_update(
                terms1, u1, w1, tau_1, lo1, hi1, certify
            )
            if separated:
                return SEPARATED, 0.0, zero3, zero3, 0.0, 0.0, tau1_guess, tau2_guess
            tau_2, y2, lo2, hi2, done2, _ = _halley_update(terms2, u2, w2, tau_2, lo2, hi2, False)
        elif not done1:
            tau_1, y1, lo1, hi1, done1, _ = _halley_update(
                _halley_terms(a1, u1, tau_1), u1, w1, tau_1, lo1, hi1, False
            )
        elif not done2:
            tau_2, y2, lo2, hi2, done2, _ = _halley_update(
                _halley_terms(a2, u2, tau_2), u2, w2, tau_2, lo2, hi2, False
            )
        else:
            break
    off1, n1, h1, p2_at_1 = _surface_geometry(r1, s1, i1, y1, tau_1, u1, w1)
    off2, _, h2, _ = _surface_geometry(r2, s2, i2, y2, tau_2, u2, w2)
    if p2_at_1 >= 0.0:
        return SEPARATED, 0.0, n1, zero3, h1, 0.0, tau_1, tau_2
    # x_C,2 - c1 = d + off2
    e = (d[0] + off2[0] - off1[0], d[1] + off2[1] - off1[1], d[2] + off2[2] - off1[2])
    delta = np.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    mid = (off1[0] + 0.5 * e[0], off1[1] + 0.5 * e[1], off1[2] + 0.5 * e[2])
    return OVERLAPPING, delta, n1, mid, h1, h2, tau_1, tau_2
