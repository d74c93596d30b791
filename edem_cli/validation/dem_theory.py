"""Independent references for the DEM impact benchmarks (`edem validate dem`, docs/physics.md
section 7.4): Hertz theory, rigid-body Coulomb impact theory, and the elastic theory of
oblique impact with tangential compliance and microslip (Mindlin & Deresiewicz, solved by
the method of dimensionality reduction). numpy and scipy only; SI units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.special import beta


@dataclass(frozen=True)
class Hertz:
    """Elastic head-on Hertz impact of reduced mass m* (kg), radius R* (m), modulus E* (Pa)
    at approach speed v (m/s):

        delta_max = (15 m* v^2 / (16 E* sqrt R*))^(2/5),
        F_max = (4/3) E* sqrt(R*) delta_max^(3/2),
        t_c = (4/5) B(2/5, 1/2) delta_max / v   (= 2.9432 delta_max / v),

    the last from t_c = 2 int_0^delta_max d(delta) / v(delta) with energy conservation."""

    m_star: float
    r_star: float
    e_star: float
    speed: float

    @property
    def largest_overlap(self) -> float:
        return (
            15.0 * self.m_star * self.speed**2 / (16.0 * self.e_star * math.sqrt(self.r_star))
        ) ** 0.4

    @property
    def largest_force(self) -> float:
        return 4.0 / 3.0 * self.e_star * math.sqrt(self.r_star) * self.largest_overlap**1.5

    @property
    def duration(self) -> float:
        return 0.8 * beta(0.4, 0.5) * self.largest_overlap / self.speed

    def force_history(self, times: np.ndarray) -> np.ndarray:
        """F(t) (N) from first touch at t = 0: m* delta'' = -(4/3) E* sqrt(R*) delta^(3/2)
        integrated by scipy (DOP853, rtol 1e-11), F = 0 after separation."""
        k = 4.0 / 3.0 * self.e_star * math.sqrt(self.r_star)

        def rhs(_, y):
            return [y[1], -k * max(y[0], 0.0) ** 1.5 / self.m_star]

        solution = solve_ivp(
            rhs, (0.0, float(times[-1])), [0.0, self.speed], method="DOP853",
            t_eval=times, rtol=1e-11, atol=1e-14 * self.largest_overlap,
            max_step=self.duration / 200.0,
        )  # fmt: skip
        return k * np.maximum(solution.y[0], 0.0) ** 1.5


def coulomb_tangential_impulse(
    normal_impulse: float, slip: float, friction: float, tangential_compliance: float
) -> tuple[float, bool]:
    """Rigid-body Coulomb impact theory (Brach; Maw, Barber & Fawcett's rigid limit):
    (J_t, sliding throughout). J_n (N s) the normal impulse, slip v_ct (m/s, >= 0) the
    tangential velocity of the contact points before, K = sum_i (1/m_i + R_i^2/I_i) (1/kg)
    over the free bodies (R_i the lever from the centre to the contact). Sliding throughout
    when v_ct >= mu J_n K: J_t = mu J_n; otherwise the contact points stop (rolling) with
    J_t = v_ct / K. The contact-point velocity after is v_ct - K J_t."""
    if slip >= friction * normal_impulse * tangential_compliance:
        return friction * normal_impulse, True
    return slip / tangential_compliance, False


@dataclass(frozen=True)
class MicroslipImpact:
    slip_ratio: float
    """Tangential velocity of the contact point after / before."""
    impulse_ratio: float
    """Tangential impulse / (mu x normal impulse)."""


def microslip_impact(
    friction: float,
    stiffness_ratio: float,
    incidence: float,
    lever_factor: float = 3.5,
    steps: int = 6000,
    springs: int = 600,
) -> MicroslipImpact:
    """Elastic oblique impact of a sphere on a flat (fixed) body: Hertz in the normal
    direction, Cattaneo-Mindlin tangential traction with local Coulomb microslip,
    quasi-static (the theory of Maw, Barber & Fawcett 1976, 1981). Solved by the method of
    dimensionality reduction (Popov & Hess), exact for this axisymmetric problem: the contact
    of radius a = sqrt(R delta) maps onto independent springs on |x| < a, each of normal
    stiffness E* dx (normal displacement delta - x^2/R) and tangential stiffness 4 G* dx
    (a uniform displacement u of the row gives Mindlin's 8 G* a u). A spring enters stuck at
    zero tangential force, slips when its tangential force would exceed mu times its normal
    force, and leaves with the contact edge.

    The result depends only on mu, stiffness_ratio = G*/E* (the pair's effective moduli),
    the incidence Psi = v_ct / (mu v_n) (tangential speed of the contact point over the
    normal speed, normalised) and lever_factor = m (1/m + R^2/I) (7/2 for a solid sphere).
    Velocity Verlet with `steps` per elastic contact time, `springs` on one half of the row
    (the other is its mirror image)."""
    radius, mass, e_star = 1.0, 1.0, 1.0
    g_star = stiffness_ratio * e_star
    tangential_mass = mass / lever_factor
    normal_speed = 1.0
    slip = incidence * friction * normal_speed
    hertz = Hertz(mass, radius, e_star, normal_speed)
    dt = hertz.duration / steps
    reach = 1.02 * math.sqrt(radius * hertz.largest_overlap)
    dx = reach / springs
    x = (np.arange(springs) + 0.5) * dx
    profile = x**2 / radius
    stuck_at = np.full(springs, np.nan)

    def forces(delta: float, xi: float) -> tuple[float, float]:
        inside = profile < delta
        entering = inside & np.isnan(stuck_at)
        stuck_at[entering] = xi
        stuck_at[~inside] = np.nan
        normal_each = e_star * dx * (delta - profile[inside])
        stretch = xi - stuck_at[inside]
        limit = friction * normal_each / (4.0 * g_star * dx)
        over = np.abs(stretch) > limit
        if over.any():
            stretch = np.where(over, np.sign(stretch) * limit, stretch)
            stuck_at[inside] = xi - stretch
        normal = 2.0 * normal_each.sum()
        return normal, -2.0 * 4.0 * g_star * dx * stretch.sum()

    delta, speed, xi = 0.0, normal_speed, 0.0
    normal = tangential = 0.0
    normal_impulse = tangential_impulse = 0.0
    for _ in range(4 * steps):
        speed -= 0.5 * dt * normal / mass
        slip += 0.5 * dt * tangential / tangential_mass
        delta += dt * speed
        xi += dt * slip
        normal, tangential = forces(delta, xi)
        normal_impulse += dt * normal
        tangential_impulse -= dt * tangential
        speed -= 0.5 * dt * normal / mass
        slip += 0.5 * dt * tangential / tangential_mass
        if delta < 0.0 and speed < 0.0:
            break
    else:
        raise RuntimeError("the reference impact did not end")
    initial = incidence * friction * normal_speed
    return MicroslipImpact(slip / initial, tangential_impulse / (friction * normal_impulse))
