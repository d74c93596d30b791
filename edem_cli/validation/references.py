"""Closed-form references for the electrostatics benchmarks (docs/physics.md sections 5 and 7).

Independent of the rest of edem (numpy and scipy, and the constant eps0). SI units throughout.
"""

import numpy as np
from scipy.special import elliprd

from edem_cli.constants import VACUUM_PERMITTIVITY

_SERIES_TOL = 1e-15  # relative bound on the truncated tail (asked for: 1e-12)
_BLOCK = 4096  # series terms evaluated per pass (bounds memory for d/R -> 0)


def _sphere_series(d, radius, kappa_p, kappa_m):
    """Sums S_U = sum c_n x^(n+1) and S_F = sum (2n+2) c_n x^(n+1), n >= 1.

    c_n = n (1 - kt)/((1 + kt) n + 1), x = (R/(R + d))^2. Since |c_n| <= 2 |c_1|, the tail
    after N terms is below 2 (N + 2) x^N / (1 - x)^2 of the sum (force series; the energy tail
    is smaller), which fixes N per distance. Summed in blocks over n, vectorised over d.
    """
    d = np.asarray(d, dtype=float)
    if np.any(d <= 0.0) or radius <= 0.0:
        raise ValueError("need d > 0 (distance from the surface) and radius > 0")
    kt = kappa_p / kappa_m
    x = (radius / (radius + d.ravel())) ** 2
    log_x = np.log(x)
    n_terms = np.ones_like(x)
    for _ in range(4):  # fixed point of N = log(tol (1-x)^2 / (2 (N+2))) / log x
        n_terms = np.log(_SERIES_TOL * (1.0 - x) ** 2 / (2.0 * (n_terms + 2.0))) / log_x
    n_max = int(np.ceil(n_terms.max())) + 1
    s_u = np.zeros_like(x)
    s_f = np.zeros_like(x)
    for start in range(1, n_max + 1, _BLOCK):
        n = np.arange(start, min(start + _BLOCK, n_max + 1), dtype=float)
        c = n * (1.0 - kt) / ((1.0 + kt) * n + 1.0)
        terms = c * np.exp(np.outer(log_x, n + 1.0))
        s_u += terms.sum(axis=1)
        s_f += (terms * (2.0 * n + 2.0)).sum(axis=1)
    return s_u.reshape(d.shape), s_f.reshape(d.shape)


def point_charge_sphere_energy(q, d, radius, kappa_p, kappa_m):
    """Interaction energy U (J) of a point charge and a neutral dielectric sphere.

    U = q^2/(8 pi eps0 kappa_m R) sum_{n>=1} n (1 - kt)/((1 + kt) n + 1) (R/(R + d))^(2n+2),
    kt = kappa_p/kappa_m; q (C), d (m) from the sphere SURFACE (scalar or array), R (m).
    U = (1/2) q phi_induced at the charge (Legendre expansion of the exterior problem);
    docs/physics.md section 7, benchmark A.1 (corrected series). Relative truncation < 1e-12.
    """
    s_u, _ = _sphere_series(d, radius, kappa_p, kappa_m)
    u = q**2 / (8.0 * np.pi * VACUUM_PERMITTIVITY * kappa_m * radius) * s_u
    return float(u) if u.ndim == 0 else u


def point_charge_sphere_force(q, d, radius, kappa_p, kappa_m):
    """Radial force F (N) on the point charge of `point_charge_sphere_energy`; > 0 repulsive.

    F = -dU/dd = q^2/(8 pi eps0 kappa_m R (R + d)) sum_{n>=1} (2n+2) n (1 - kt)/((1 + kt) n + 1)
    (R/(R + d))^(2n+2), the series differentiated term by term (docs/physics.md section 7, A.1).
    Attractive (F < 0) for kappa_p > kappa_m.
    """
    _, s_f = _sphere_series(d, radius, kappa_p, kappa_m)
    r = radius + np.asarray(d, dtype=float)
    f = q**2 / (8.0 * np.pi * VACUUM_PERMITTIVITY * kappa_m * radius * r) * s_f
    return float(f) if f.ndim == 0 else f


def depolarization_factors(semi_axes):
    """Depolarisation factors (L_x, L_y, L_z), dimensionless, of an ellipsoid (a, b, c) in m.

    L_k = (abc/2) int_0^inf ds / ((s + a_k^2) R_s), R_s = sqrt((s+a^2)(s+b^2)(s+c^2));
    with Carlson's R_D: L_x = (abc/3) R_D(b^2, c^2, a^2) and cyclic; L_x + L_y + L_z = 1.
    Osborn, Phys. Rev. 67, 351 (1945); Carlson, Numer. Algorithms 10, 13 (1995).
    """
    a, b, c = (float(s) for s in semi_axes)
    if min(a, b, c) <= 0.0:
        raise ValueError(f"semi-axes must be positive, got {tuple(semi_axes)}")
    sq = np.array([a, b, c]) ** 2
    return np.array(
        [a * b * c / 3.0 * elliprd(sq[(k + 1) % 3], sq[(k + 2) % 3], sq[k]) for k in range(3)]
    )


def ellipsoid_dipole(semi_axes, kappa_p, kappa_m, field):
    """Induced dipole p (C m), principal frame, of a neutral dielectric ellipsoid in a field E.

    p_k = 4 pi eps_m (abc/3) (kt - 1)/(1 + (kt - 1) L_k) E_k, eps_m = eps0 kappa_m,
    kt = kappa_p/kappa_m, E (V/m) in the particle frame. T. B. Jones, Electromechanics of
    Particles (Cambridge, 1995); docs/physics.md section 7, A.2.
    """
    kt = kappa_p / kappa_m
    abc = float(np.prod(semi_axes))
    lk = depolarization_factors(semi_axes)
    eps_m = VACUUM_PERMITTIVITY * kappa_m
    factor = 4.0 * np.pi * eps_m * abc / 3.0 * (kt - 1.0) / (1.0 + (kt - 1.0) * lk)
    return factor * np.asarray(field, dtype=float)


def ellipsoid_torque(semi_axes, kappa_p, kappa_m, field):
    """Torque M = p x E (N m), principal frame, on a neutral dielectric ellipsoid in a field E.

    Component form M_x = (4 pi eps_m abc/3) (kt-1)^2 (L_z - L_y) E_y E_z /
    ([1 + (kt-1) L_y][1 + (kt-1) L_z]) and cyclic. Jones (1995); docs/physics.md section 7, A.2.
    """
    return np.cross(ellipsoid_dipole(semi_axes, kappa_p, kappa_m, field), np.asarray(field, float))


def dielectric_sphere_surface_charge(cos_theta, radius, kappa_p, kappa_m, field_magnitude):
    """Induced surface charge density (C/m^2) on a dielectric sphere in a uniform field E0 (V/m).

    sigma_b' = 3 eps0 kappa_m (kt - 1)/(kt + 2) E0 cos(theta), theta from the field direction,
    kt = kappa_p/kappa_m: the medium-scaled convention of docs/physics.md section 5 (free charges
    with their real values, eps = eps0 kappa_m; kappa_m times the vacuum-variable density).
    It equals eps_m [E_out.n - E_in.n] of the textbook solution (Jackson, 3rd ed., sec. 4.4);
    independent of the radius (kept for a uniform signature with the other sphere references).
    """
    kt = kappa_p / kappa_m
    if radius <= 0.0:
        raise ValueError("radius must be positive")
    amplitude = 3.0 * VACUUM_PERMITTIVITY * kappa_m * (kt - 1.0) / (kt + 2.0) * field_magnitude
    return amplitude * np.asarray(cos_theta, dtype=float)
