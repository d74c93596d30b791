"""Quantities derived from particle shapes and materials: mass, inertia, time scales."""

from __future__ import annotations

import math

import numpy as np

RAYLEIGH_FRACTION = 1.0 / 20.0
"""dt = "auto" takes at most this fraction of the Rayleigh time (docs/physics.md section 4) ..."""
CONTACT_FRACTION = 1.0 / 50.0
"""... and at most this fraction of the Hertz contact time at the largest impact speed, times
damping_fraction for damped contacts."""


def ellipsoid_mass(semi_axes: np.ndarray, density: np.ndarray) -> np.ndarray:
    """m = (4/3) pi a b c rho (kg); semi_axes (N, 3) m, density (N,) kg/m^3."""
    return 4.0 / 3.0 * np.pi * np.prod(semi_axes, axis=1) * density


def ellipsoid_inertia(semi_axes: np.ndarray, mass: np.ndarray) -> np.ndarray:
    """Principal moments (N, 3) kg m^2: I_x = m (b^2 + c^2)/5 and cyclic (draft eq. 2.10)."""
    s2 = semi_axes**2
    return (
        mass[:, None]
        / 5.0
        * np.column_stack((s2[:, 1] + s2[:, 2], s2[:, 2] + s2[:, 0], s2[:, 0] + s2[:, 1]))
    )


def rayleigh_time(smallest_semi_axis, density, youngs_modulus, poisson_ratio):
    """Rayleigh-wave crossing time pi R sqrt(rho/G) / (0.1631 nu + 0.8766) (s), with the shear
    modulus G = E / (2 (1 + nu)) and R the smallest semi-axis (docs/physics.md section 4). Scalars
    or arrays of one shape."""
    shear = youngs_modulus / (2.0 * (1.0 + poisson_ratio))
    return np.pi * smallest_semi_axis * np.sqrt(density / shear) / (0.1631 * poisson_ratio + 0.8766)


def effective_moduli(
    youngs_modulus: np.ndarray, poisson_ratio: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Pair tables (M, M) of E* and G* (Pa) for M materials:
    1/E* = (1 - nu_i^2)/E_i + (1 - nu_j^2)/E_j (docs/physics.md section 4);
    1/G* = (2 - nu_i)/G_i + (2 - nu_j)/G_j with G = E / (2 (1 + nu)) (Mindlin)."""
    e_term = (1.0 - poisson_ratio**2) / youngs_modulus
    g_term = (2.0 - poisson_ratio) * 2.0 * (1.0 + poisson_ratio) / youngs_modulus
    return (1.0 / (e_term[:, None] + e_term[None, :]), 1.0 / (g_term[:, None] + g_term[None, :]))


def smallest_mean_curvature(semi_axes: np.ndarray) -> np.ndarray:
    """Mean curvature at the end of the shortest axis, c (a^2 + b^2) / (2 a^2 b^2) (1/m), the
    smallest on the surface (the flattest point); (N,) for semi_axes (N, 3)."""
    s = np.sort(semi_axes, axis=1)[:, ::-1]
    a, b, c = s[:, 0], s[:, 1], s[:, 2]
    return c * (a**2 + b**2) / (2.0 * a**2 * b**2)


def hertz_contact_time(m_star: float, r_star: float, e_star: float, speed: float) -> float:
    """Elastic head-on contact duration 2.868 (m*^2 / (R* E*^2 v0))^(1/5) (s)."""
    return 2.868 * (m_star**2 / (r_star * e_star**2 * speed)) ** 0.2


def impact_speed_estimate(
    velocity: np.ndarray, position: np.ndarray, wall_point: np.ndarray, gravity: np.ndarray
) -> float:
    """2 max |v| + sqrt(2 |g| H) (m/s), H the extent of particles and walls along g."""
    speed = 2.0 * float(np.sqrt((velocity**2).sum(axis=1)).max()) if len(velocity) else 0.0
    g = float(np.linalg.norm(gravity))
    if g > 0.0:
        points = np.concatenate([position, wall_point]) @ (gravity / g)
        speed += float(np.sqrt(2.0 * g * (points.max() - points.min())))
    return speed


def safe_time_step(
    semi_axes: np.ndarray,
    density: np.ndarray,
    youngs_modulus: np.ndarray,
    poisson_ratio: np.ndarray,
    mass: np.ndarray | None = None,
    e_star_max: float = 0.0,
    impact_speed: float = 0.0,
    largest_damping: float = 0.0,
) -> float:
    """min(RAYLEIGH_FRACTION x the smallest Rayleigh time, CONTACT_FRACTION x
    damping_fraction(largest_damping) x the shortest Hertz contact time at `impact_speed`)
    (s). t_c ~ (m*^2 / (R* E*^2 v))^(1/5) is shortest
    for light, flat, stiff contacts; the bound takes, for every particle, a collision with its
    own kind at its flattest point (m* = m/2, R* = 1/(2 H_min), H_min the smallest mean
    curvature, on its flat sides), and the largest E*. Without an impact speed only the
    Rayleigh bound applies."""
    times = rayleigh_time(semi_axes.min(axis=1), density, youngs_modulus, poisson_ratio)
    dt = RAYLEIGH_FRACTION * float(times.min())
    if impact_speed > 0.0:
        r_star = 1.0 / (2.0 * smallest_mean_curvature(semi_axes))
        contact = hertz_contact_time(0.5 * mass, r_star, e_star_max, impact_speed)
        fraction = CONTACT_FRACTION * damping_fraction(largest_damping)
        dt = min(dt, fraction * float(np.min(contact)))
    return dt


def damping_fraction(alpha: float) -> float:
    """1 / (1 + 0.6 max(alpha - 0.1, 0) + 1.5 max(alpha - 0.5, 0)) for a damping ratio alpha
    (1 for restitution above 0.87): a damped contact is shorter and its force rises faster
    at first touch, so it needs more steps for the same accuracy. The realised restitution
    then depends on where in a step the first touch falls; with this factor it is within
    0.33% of the configured value for every phase of the first touch (12 phases, e = 0.05 to
    0.4, three materials; at the plain 1/50 e = 0.05 is up to 2.9% off, with the first term
    alone 0.9%), docs/physics.md section 4.6. The second term costs 8% more steps at
    e = 0.5 and 57% more at e = 0.3, none above e = 0.54."""
    return 1.0 / (1.0 + 0.6 * max(alpha - 0.1, 0.0) + 1.5 * max(alpha - 0.5, 0.0))


def step_count(steps: int | None, duration: float | None, dt: float) -> int:
    """Steps to run: `steps`, or ceil(duration / dt), where a ratio within 1e-6 of a whole
    number counts as that number (so that a duration that is a multiple of dt is not rounded
    up by one step through round-off)."""
    if steps is not None:
        return steps
    ratio = duration / dt
    nearest = round(ratio)
    return nearest if abs(ratio - nearest) <= 1e-6 else math.ceil(ratio)
