"""Quantities derived from particle shapes and materials: mass, inertia, time scales."""

from __future__ import annotations

import math

import numpy as np

RAYLEIGH_FRACTION = 1.0 / 20.0
"""dt = "auto" takes this fraction of the Rayleigh time (PHYSICS.md section 4)."""


def ellipsoid_mass(semi_axes: np.ndarray, density: np.ndarray) -> np.ndarray:
    """m = (4/3) pi a b c rho (kg); semi_axes (N, 3) m, density (N,) kg/m^3."""
    return 4.0 / 3.0 * np.pi * np.prod(semi_axes, axis=1) * density


def ellipsoid_inertia(semi_axes: np.ndarray, mass: np.ndarray) -> np.ndarray:
    """Principal moments (N, 3) kg m^2: I_x = m (b^2 + c^2)/5 and cyclic (draft eq. 2.10)."""
    s2 = semi_axes**2
    return mass[:, None] / 5.0 * np.column_stack((s2[:, 1] + s2[:, 2], s2[:, 2] + s2[:, 0],
                                                  s2[:, 0] + s2[:, 1]))


def rayleigh_time(smallest_semi_axis: float, density: float, youngs_modulus: float,
                  poisson_ratio: float) -> float:
    """Rayleigh-wave crossing time pi R sqrt(rho/G) / (0.1631 nu + 0.8766) (s), with the shear
    modulus G = E / (2 (1 + nu)) and R the smallest semi-axis (PHYSICS.md section 4)."""
    shear = youngs_modulus / (2.0 * (1.0 + poisson_ratio))
    return math.pi * smallest_semi_axis * math.sqrt(density / shear) / (
        0.1631 * poisson_ratio + 0.8766)


def safe_time_step(semi_axes: np.ndarray, density: np.ndarray, youngs_modulus: np.ndarray,
                   poisson_ratio: np.ndarray) -> float:
    """Smallest RAYLEIGH_FRACTION x Rayleigh time over all particles (s)."""
    shear = youngs_modulus / (2.0 * (1.0 + poisson_ratio))
    times = np.pi * semi_axes.min(axis=1) * np.sqrt(density / shear) / (
        0.1631 * poisson_ratio + 0.8766)
    return float(RAYLEIGH_FRACTION * times.min())


def step_count(steps: int | None, duration: float | None, dt: float) -> int:
    """Steps to run: `steps`, or ceil(duration / dt) with a relative slack of 1e-9 so that a
    duration that is a whole multiple of dt is not rounded up by one step."""
    if steps is not None:
        return steps
    return int(math.ceil(duration / dt * (1.0 - 1e-9)))
