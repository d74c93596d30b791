"""Hertz normal force with damping, and regularised Coulomb friction (docs/physics.md section 4).

Normal (overlap delta > 0, unit normal n from body i to body j, v_n = (v_C,i - v_C,j) . n,
positive when approaching):
    F_ne = (4/3) E* sqrt(R*) delta^(3/2),     k_N = (4/3) E* sqrt(R* delta)  (secant)
    F_nd = eta_N v_n,                          eta_N = alpha sqrt(m* k_N)
    F_i  = -(F_ne + F_nd) n + F_t,             F_j = -F_i
with alpha = -sqrt(5) ln e / sqrt(pi^2 + ln^2 e), for which the restitution of a head-on
Hertz collision is exactly e (attractive normal forces at the end of contact are NOT clipped:
clipping would change e).

Tangential, "spring" model (Mindlin stiffness, history capped by Coulomb):
    k_t = 8 G* sqrt(R* delta), eta_t = alpha sqrt((2/3) m* k_t),
    xi <- xi projected on the tangent plane (length kept) + v_t dt,
    F_t = -k_t xi - eta_t v_t, and if |F_t| > mu |F_n|: F_t scaled to mu |F_n|,
    xi = -(F_t + eta_t v_t) / k_t.
"sliding" model (the draft's eq. 2.36, regularised at small slip):
    F_t = -min(mu |F_n|, sqrt(m* k_t) |v_t|) v_t / |v_t|.
Units: m, m/s, Pa, kg, N.
"""

import numpy as np
from numba import njit

HERTZ = 0
"""Normal law code (contact_laws.NORMAL_LAWS "hertz"): the only normal law, so contact_force
has no branch for it."""
SPRING = 0
"""Friction law codes (contact_laws.FRICTION_LAWS): "spring" and "sliding"."""
SLIDING = 1


@njit(cache=True)
def damping_ratio(restitution):
    """alpha(e) = -sqrt(5) ln e / sqrt(pi^2 + ln^2 e) (dimensionless)."""
    log_e = np.log(restitution)
    return -np.sqrt(5.0) * log_e / np.sqrt(np.pi * np.pi + log_e * log_e)


@njit(cache=True)
def tangential_damping_table(e_star, g_star):
    """sqrt(4 G*/E*) per material pair (dimensionless): eta_T / eta_N of the spring model."""
    return np.sqrt(4.0 * g_star / e_star)


@njit(cache=True, inline="always")
def contact_force(
    delta, n, v_rel, xi, r_star, e_star, g_star, tangential_damping, m_star, alpha, mu, dt, model
):
    """Force on body i (3-tuple), the updated tangential history (3-tuple) and the elastic
    energy (8/15) E* sqrt(R*) delta^(5/2) + k_t |xi|^2 / 2 (J) of one contact.

    delta m; n unit 3-tuple from i to j; v_rel = v_C,i - v_C,j (m/s); xi tangential spring
    displacement (m); r_star m; e_star, g_star Pa; tangential_damping = sqrt(4 G*/E*)
    (tangential_damping_table); m_star kg; dt s; model SPRING or SLIDING. Divisions and
    square roots are the cost of a contact, so each is done once."""
    root = np.sqrt(r_star * delta)
    k_n = 4.0 / 3.0 * e_star * root
    v_n = v_rel[0] * n[0] + v_rel[1] * n[1] + v_rel[2] * n[2]
    eta_n = alpha * np.sqrt(m_star * k_n)
    f_n = k_n * delta + eta_n * v_n
    vt0, vt1, vt2 = v_rel[0] - v_n * n[0], v_rel[1] - v_n * n[1], v_rel[2] - v_n * n[2]
    k_t = 8.0 * g_star * root
    limit = mu * abs(f_n)
    energy = 8.0 / 15.0 * e_star * root * delta * delta
    if model == SPRING:
        # Rotate the history into the current tangent plane, keeping its length: the
        # projection keeps the fraction 1 - r of |xi|^2, r = (xi . n)^2 / |xi|^2, so the
        # length comes back with (1 - r)^(-1/2). The normal turns little per step, and for
        # r < 1e-4 the series 1 + r/2 + 3r^2/8 + 5r^3/16 is exact to rounding (next term
        # 35 r^4 / 128 < 3e-17) and spares a square root.
        xn = xi[0] * n[0] + xi[1] * n[1] + xi[2] * n[2]
        x0, x1, x2 = xi[0], xi[1], xi[2]
        old2 = x0 * x0 + x1 * x1 + x2 * x2
        if xn != 0.0 and old2 > 0.0:
            x0, x1, x2 = x0 - xn * n[0], x1 - xn * n[1], x2 - xn * n[2]
            r = xn * xn / old2
            if r < 1e-4:
                scale = 1.0 + r * (0.5 + r * (0.375 + r * 0.3125))
                x0, x1, x2 = x0 * scale, x1 * scale, x2 * scale
            else:
                new2 = x0 * x0 + x1 * x1 + x2 * x2
                if new2 > 0.0:
                    scale = np.sqrt(old2 / new2)
                    x0, x1, x2 = x0 * scale, x1 * scale, x2 * scale
        x0, x1, x2 = x0 + vt0 * dt, x1 + vt1 * dt, x2 + vt2 * dt
        # alpha sqrt((2/3) m* k_t) = eta_N sqrt(4 G*/E*), since k_t/k_N = 6 G*/E*.
        eta_t = eta_n * tangential_damping
        ft0 = -k_t * x0 - eta_t * vt0
        ft1 = -k_t * x1 - eta_t * vt1
        ft2 = -k_t * x2 - eta_t * vt2
        size2 = ft0 * ft0 + ft1 * ft1 + ft2 * ft2
        if size2 > limit * limit:
            scale = limit / np.sqrt(size2)
            ft0, ft1, ft2 = ft0 * scale, ft1 * scale, ft2 * scale
            if k_t > 0.0:
                inverse_k_t = -1.0 / k_t
                x0 = (ft0 + eta_t * vt0) * inverse_k_t
                x1 = (ft1 + eta_t * vt1) * inverse_k_t
                x2 = (ft2 + eta_t * vt2) * inverse_k_t
        energy += 0.5 * k_t * (x0 * x0 + x1 * x1 + x2 * x2)
        history = (x0, x1, x2)
    elif model == SLIDING:
        speed = np.sqrt(vt0 * vt0 + vt1 * vt1 + vt2 * vt2)
        ft0 = ft1 = ft2 = 0.0
        if speed > 0.0:
            magnitude = min(limit, np.sqrt(m_star * k_t) * speed)
            along = -magnitude / speed
            ft0, ft1, ft2 = along * vt0, along * vt1, along * vt2
        history = (0.0, 0.0, 0.0)
    else:
        # A code no branch implements (contact_laws.py and this function disagree): a
        # non-finite force, which stops the run as diverged rather than run a wrong law.
        ft0 = ft1 = ft2 = np.nan
        history = (0.0, 0.0, 0.0)
    force = (-f_n * n[0] + ft0, -f_n * n[1] + ft1, -f_n * n[2] + ft2)
    return force, history, energy
