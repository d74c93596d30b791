"""Hertz normal force with damping and no tension, and Coulomb friction (docs/physics.md
section 4).

Normal (overlap delta > 0, unit normal n from body i to body j, v_n = (v_C,i - v_C,j) . n,
positive when approaching):
    k_N = (4/3) E* sqrt(R* delta)  (secant),   eta_N = alpha sqrt(m* k_N),
    F_n = max(0, k_N delta + eta_N v_n'),      F_i = -F_n n + F_t,   F_j = -F_i.
The force is never attractive: where the damped force would pull, the contact has ended and
the bodies part freely. alpha realises the restitution e of this law (restitution.py).
v_n' is the approach speed at the end of the step: the stepper gives half-step velocities,
and v_n' = v_n + (v_n - v_n,last) / 2 (velocity Verlet: the change over a step is dt a_n,
all forces included); at first touch, with the dashpot's own deceleration of the pair,
v_n' = v_n / (1 + eta_N dt / (2 m*)). With v_n itself the realised e would be off by a
first-order term in dt (0.7% at e = 0.2 and 200 steps per contact).

Tangential, "spring" model (incremental Mindlin-Deresiewicz), with the stored elastic force
F_s = -k_t u kept as the spring's displacement u (k_t is proportional to the contact radius
a = sqrt(R* delta)):
    k_t = 8 G* sqrt(R* delta),  eta_t = alpha sqrt((2/3) m* k_t) = eta_N sqrt(4 G*/E*);
    u turned into the current tangent plane (length kept); when the contact grows (v_n > 0)
    u is scaled by a' / a = sqrt(delta' / delta), so that F_s stays, with the overlap of the
    last step delta' = delta - v_n dt (the overlap changes at the contact points' approach
    speed: first order in dt, like the update of u itself); when it shrinks u stays, so that
    F_s is scaled by a / a'; then u <- u + v_t dt (F_s <- F_s - k_t v_t dt);
    slip when |F_s| > mu F_n: F_s scaled to mu F_n and F_t = F_s (the spring alone);
    else F_t = F_s - eta_t v_t, scaled to mu F_n if longer.
"sliding" model (the draft's eq. 2.36, regularised at small slip):
    F_t = -min(mu F_n, sqrt(m* k_t) |v_t|) v_t / |v_t|.
Friction needs F_n > 0 in both. Units: m, m/s, Pa, kg, N.
"""

import numpy as np
from numba import njit

HERTZ = 0
"""Normal law code (contact_laws.NORMAL_LAWS "hertz"): the only normal law, so contact_force
has no branch for it."""
SPRING = 0
"""Friction law codes (contact_laws.FRICTION_LAWS): "spring" and "sliding"."""
SLIDING = 1
HISTORY = 4
"""Numbers kept per contact between steps: three of the friction law's own (the spring's
displacement u, m, for "spring"), then the approach speed v_n of the last step (m/s; zero: a
new contact). Four, not more: the history is read and written for every contact at every
step, so the contact radius of the last step is derived (from v_n), not stored."""


def law_table(e_star, g_star, damping, friction):
    """(M, M, 5) per material pair: E*, G* (Pa), sqrt(4 G*/E*) = eta_T / eta_N of the spring
    model, the damping ratio alpha and the friction coefficient mu (dimensionless), from
    (M, M) arrays. One table with a pair's five numbers side by side: the kernels find them
    with one index computation (five separate tables cost about 5% of a sphere contact in
    index arithmetic)."""
    columns = (e_star, g_star, np.sqrt(4.0 * g_star / e_star), damping, friction)
    return np.stack(columns, axis=-1).astype(float)


@njit(cache=True, inline="always")
def pair_law(law, a, b):
    """The law's numbers of materials a and b (law_table's row), as the tuple contact_force
    takes: (E*, G*, sqrt(4 G*/E*), alpha, mu)."""
    return (law[a, b, 0], law[a, b, 1], law[a, b, 2], law[a, b, 3], law[a, b, 4])


@njit(cache=True, inline="always")
def _turned(s, n):
    """s (3-tuple) turned into the plane normal to the unit n, its length kept. The normal
    turns little per step: the projection keeps the fraction 1 - r of |s|^2, r = (s . n)^2 /
    |s|^2, and for r < 1e-4 the series 1 + r/2 + 3r^2/8 + 5r^3/16 gives (1 - r)^(-1/2) to
    rounding (next term 35 r^4 / 128 < 3e-17) and spares a square root."""
    sn = s[0] * n[0] + s[1] * n[1] + s[2] * n[2]
    old2 = s[0] * s[0] + s[1] * s[1] + s[2] * s[2]
    if sn == 0.0 or old2 == 0.0:
        return s
    x0, x1, x2 = s[0] - sn * n[0], s[1] - sn * n[1], s[2] - sn * n[2]
    r = sn * sn / old2
    if r < 1e-4:
        scale = 1.0 + r * (0.5 + r * (0.375 + r * 0.3125))
    else:
        new2 = x0 * x0 + x1 * x1 + x2 * x2
        scale = np.sqrt(old2 / new2) if new2 > 0.0 else 0.0
    return (x0 * scale, x1 * scale, x2 * scale)


@njit(cache=True, inline="always")
def contact_force(
    delta, n, v_rel, history, r_star, constants, m_star, dt, model,
):  # fmt: skip
    """Force on body i (3-tuple), the updated history (HISTORY-tuple), the elastic energy
    (8/15) E* sqrt(R*) delta^(5/2) + k_t |u|^2 / 2 (J) and whether the contact slides, of one
    contact.

    delta m; n unit 3-tuple from i to j; v_rel = v_C,i - v_C,j (m/s); history (HISTORY), zeros
    for a new contact; r_star m; constants = (E*, G* Pa, sqrt(4 G*/E*), alpha, mu) of the
    pair's materials (pair_law); m_star kg (the caller's, so that no division is spent on it
    here); dt s; model SPRING or SLIDING.
    Divisions and square roots are the cost of a contact: one square root, one more for the
    damping, one division for the growth of the contact, and a square root more only in its
    first steps (x >= 1e-2)."""
    e_star, g_star, tangential_damping, alpha, mu = constants
    root = np.sqrt(r_star * delta)  # the contact radius a = sqrt(R* delta)
    k_n = 4.0 / 3.0 * e_star * root
    k_t = 8.0 * g_star * root
    v_n = v_rel[0] * n[0] + v_rel[1] * n[1] + v_rel[2] * n[2]
    eta_n = alpha * np.sqrt(m_star * k_n)
    if history[3] != 0.0:
        # The approach speed at the end of the step, from the step's change of v_n (velocity
        # Verlet: v_n - v_n(last step) = dt a_n, every force included).
        f_n = max(k_n * delta + eta_n * (1.5 * v_n - 0.5 * history[3]), 0.0)
    else:
        # First touch: the dashpot's own deceleration of the pair, implicitly (the elastic
        # force is still small; leaving it out keeps a pair that starts at rest exact).
        f_n = max(k_n * delta + eta_n * v_n / (1.0 + 0.5 * dt * eta_n / m_star), 0.0)
    vt0, vt1, vt2 = v_rel[0] - v_n * n[0], v_rel[1] - v_n * n[1], v_rel[2] - v_n * n[2]
    limit = mu * f_n
    energy = 8.0 / 15.0 * e_star * root * delta * delta
    sliding = False
    if model == SPRING:
        # The spring's displacement u (F_s = -k_t u), turned into the tangent plane.
        u0, u1, u2 = _turned((history[0], history[1], history[2]), n)
        # When the contact grows the stored force stays (new ground enters unstressed): u is
        # scaled by a' / a = sqrt(1 - x), x = v_n dt / delta. When it shrinks (x = 0) u
        # stays and the force follows the stiffness (the contact radius), as in Mindlin &
        # Deresiewicz's unloading at constant displacement. Most steps have x < 1e-2, where
        # the series to x^3 is exact to 4e-10 and spares a square root; no branch on the
        # sign of v_n, which flips unpredictably in a packing (a branch on it with the square
        # root made a sphere contact 7% slower).
        x = max(v_n, 0.0) * dt / delta
        if x < 1e-2:
            grow = 1.0 - x * (0.5 + x * (0.125 + x * 0.0625))
        else:
            grow = np.sqrt(max(1.0 - x, 0.0))
        u0, u1, u2 = u0 * grow, u1 * grow, u2 * grow
        u0, u1, u2 = u0 + vt0 * dt, u1 + vt1 * dt, u2 + vt2 * dt
        size2 = k_t * k_t * (u0 * u0 + u1 * u1 + u2 * u2)
        if size2 > limit * limit:
            # Slip: the spring alone is held at the Coulomb limit (the dashpot is not part
            # of it, so the force keeps pointing against the slip).
            scale = limit / np.sqrt(size2)
            u0, u1, u2 = u0 * scale, u1 * scale, u2 * scale
            ft0, ft1, ft2 = -k_t * u0, -k_t * u1, -k_t * u2
            sliding = limit > 0.0
        else:
            # alpha sqrt((2/3) m* k_t) = eta_N sqrt(4 G*/E*), since k_t/k_N = 6 G*/E*.
            eta_t = eta_n * tangential_damping
            ft0 = -k_t * u0 - eta_t * vt0
            ft1 = -k_t * u1 - eta_t * vt1
            ft2 = -k_t * u2 - eta_t * vt2
            total2 = ft0 * ft0 + ft1 * ft1 + ft2 * ft2
            if total2 > limit * limit:
                scale = limit / np.sqrt(total2)
                ft0, ft1, ft2 = ft0 * scale, ft1 * scale, ft2 * scale
        energy += 0.5 * k_t * (u0 * u0 + u1 * u1 + u2 * u2)
        kept = (u0, u1, u2)
    elif model == SLIDING:
        speed = np.sqrt(vt0 * vt0 + vt1 * vt1 + vt2 * vt2)
        ft0 = ft1 = ft2 = 0.0
        if speed > 0.0:
            ramp = np.sqrt(m_star * k_t) * speed
            sliding = limit > 0.0 and ramp >= limit
            along = -min(limit, ramp) / speed
            ft0, ft1, ft2 = along * vt0, along * vt1, along * vt2
        kept = (0.0, 0.0, 0.0)
    else:
        # A code no branch implements (contact_laws.py and this function disagree): a
        # non-finite force, which stops the run as diverged rather than run a wrong law.
        ft0 = ft1 = ft2 = np.nan
        kept = (0.0, 0.0, 0.0)
    force = (-f_n * n[0] + ft0, -f_n * n[1] + ft1, -f_n * n[2] + ft2)
    return force, (kept[0], kept[1], kept[2], v_n), energy, sliding
