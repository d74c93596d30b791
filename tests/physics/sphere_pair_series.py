"""Converged multipole-series reference for two charged dielectric spheres (numpy/scipy only).

This is an independent reference for the tests: it does not import edem_cli. It solves the
axisymmetric problem of two dielectric spheres carrying free charge by multipole re-expansion
(the Legendre / bispherical-addition series of Bichoutskaia, Boatwright, Khachatourian and Stace,
J. Chem. Phys. 133, 024105 (2010); written as a linear system for the multipole coefficients as
in Lindgren et al., Phys. Chem. Chem. Phys. 18, 5883 (2016) and J. Comput. Phys. 371, 712
(2018)).

Geometry and conventions (SI units throughout)
-----------------------------------------------
* Sphere i has radius a_i (m), relative permittivity k_i and free charge q_i (C) spread
  *uniformly* over its surface (edem's model of free charge). The medium has relative
  permittivity km, eps = eps0 * km, eps0 = 8.8541878128e-12 F/m. Only k_i / km matters;
  k_i = numpy.inf gives a perfect conductor (total charge q_i fixed).
* Centre 1 is at the origin, centre 2 at z = R (m), R >= a1 + a2 (R = a1 + a2 is touching).
* Local spherical coordinates (r_i, theta_i) about centre i. theta_1 is measured from +z and
  theta_2 from -z, i.e. **each sphere's polar axis points towards the other sphere**. With this
  choice the re-expansion has no sign factors and the two spheres' equations are mirror images.
* ``force`` is the z-component of the force on sphere 2 in newtons. Positive = repulsion
  (sphere 2 pushed away from sphere 1); the force on sphere 1 is minus that vector, so swapping
  the labels of the spheres gives the same number.

Equations
---------
Outside sphere i the potential of its own (free + polarisation) charge is

    phi_i(r_i, theta_i) = sum_{l>=0} A_il r_i^-(l+1) P_l(cos theta_i),

and inside sphere i the potential is regular, sum_n B_in r_i^n P_n(cos theta_i). With the axes
above the addition theorem reads, for r_i < R,

    r_j^-(l+1) P_l(cos theta_j) = sum_{n>=0} C(n+l, n) r_i^n / R^(n+l+1) P_n(cos theta_i),

so near sphere i the other sphere contributes sum_n V_in r_i^n P_n with
V_in = sum_l C(n+l, n) A_jl / R^(n+l+1). Continuity of phi and
eps dphi/dr|out - eps0 k_i dphi/dr|in = -sigma_free at r_i = a_i (sigma_free uniform) give

    n = 0:   A_i0 = q_i / (4 pi eps),
    n >= 1:  A_in = -alpha_in a_i^(2n+1) V_in,   alpha_in = n (kt_i - 1) / (n kt_i + n + 1),

with kt_i = k_i / km (alpha_in = 1 for a conductor). Scaled unknowns
y_il = 4 pi eps A_il / (R^l t_i^(l+1/2)), t_i = a_i / R, are in coulombs (y_i0 = q_i/sqrt(t_i))
and obey

    y_1n + alpha_1n sum_l K_nl y_2l = 0,    y_2n + alpha_2n sum_l K_ln y_1l = 0   (n >= 1),
    K_nl = C(n+l, n) t_1^(n+1/2) t_2^(l+1/2).

Every K_nl <= 1 (the sum over n + l = N is sqrt(t1 t2) (t1 + t2)^N), so nothing overflows for
any number of terms. K is built row by row from Pascal's rule K_nl = t1 K_(n-1)l + t2 K_n(l-1)
(sums of positive numbers only, so no cancellation); entries below 1e-150 are set to zero to keep
subnormal numbers out of the products. Truncating at order L per sphere leaves 2L unknowns
(n = 1..L); they are eliminated to the L x L system
(I - D1 K' D2 K'^T) y_1 = r_1 - D1 K' r_2 (D_i = diag(alpha_in), K' = K without row/column 0),
which is solved by GMRES to a relative residual of 1e-14 (its spectrum lies in
(1 - rho^2, 1 + rho^2) with rho < 1 the coupling strength, so it converges in tens of
iterations even at contact).

Force and energy
----------------
The force is computed **directly from the multipole coefficients**, as the force between the two
(free + polarisation) charge distributions. Their interaction energy at fixed multipoles is
W = 4 pi eps sum_{n,l} A_2n A_1l C(n+l, n) / R^(n+l+1), and a rigid translation of sphere 2 with
its charge gives

    F = -dW/dR|_A = 4 pi eps sum_{n,l} (n+l+1) C(n+l, n) A_1l A_2n / R^(n+l+2)
      = (1 / (4 pi eps R^2)) sum_{l,n} (n + l + 1) K_ln y_1l y_2n.

(In a fluid medium the Maxwell stress eps (E E - E^2/2 I) gives the vacuum formula with eps0 ->
eps.) For like-signed charges with no polarisation this is the Coulomb force
q1 q2 / (4 pi eps R^2).

The energy at fixed free charge is U = 1/2 sum_i q_i <phi>_i, with <phi>_i the potential on
surface i averaged over the sphere (the free charge is uniform), i.e.

    U = q1^2 / (8 pi eps a1) + q2^2 / (8 pi eps a2) + (q1 V_10 + q2 V_20) / 2,

where the first two terms are the (R-independent) self energies of the isolated spheres and
V_i0 = sum_l A_jl / R^(l+1) is the mean potential on sphere i due to sphere j's charge. F = -dU/dR
at fixed free charges; tests check this by finite differences, which is the check of the force
formula "the other way".

Convergence
-----------
Without ``terms`` the order L is doubled from 16 until both the force and the energy change by
less than ``rtol`` times the Coulomb scale |q1 q2| / (4 pi eps R^2) (times R for the energy); if
one charge is zero the scale is max(q1^2, q2^2) / (4 pi eps R^2). ``atol`` (N) replaces that
scale. RuntimeError is raised if this fails by ``max_terms`` (default 4096, where the dense
kernel takes 134 MB).

Terms L returned and wall time of the whole doubling sequence with the default rtol = 1e-10,
equal radii, q2 = 0.2 q1 (measured on 2 shared cores; the series converges faster than
exponentially in sqrt(L), so the returned value is typically orders of magnitude more accurate
than the last L/2 -> L change):

    gap / a     k = 2          k = 10         k = 50         k = 100        conductor
    0.01        128 (<0.01 s)  256 (0.01 s)   512 (0.01 s)   512 (0.02 s)   512 (0.01 s)
    0.001       128 (<0.01 s)  512 (0.02 s)  1024 (0.04 s)  1024 (0.04 s)  1024 (0.04 s)
    0 (touch)   128 (<0.01 s) 1024 (0.04 s)  4096 (0.7 s)   not converged  diverges

The hardest case the edem tests rely on, touching spheres with k = 10, needs L = 1024 and takes
about 0.05 s; near-contact gaps >= 0.001 a work for any k including conductors; touching spheres
work up to k of about 50 with the default max_terms (k = 30 needs L = 4096, about 1 s).
A very small sphere (a point charge) at distance d from the surface of a sphere of radius a
converges only like (a / (a + d))^(2L): it needs L of about a ln(1/rtol) / (2 d) terms (4096 at
d = 0.01 a, about 1 s), so such point charges closer than about 0.005 a are not supported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq
from scipy.signal import lfilter
from scipy.sparse.linalg import LinearOperator, gmres

EPS0 = 8.8541878128e-12
"""Vacuum permittivity, F/m (CODATA 2018)."""

_TINY = 1e-150
"""Kernel entries below this are set to zero (their total effect is < L^2 * 1e-150)."""

START_TERMS = 16
DEFAULT_MAX_TERMS = 4096


@dataclass(frozen=True)
class PairSolution:
    """Solution of the truncated series for one configuration.

    force: z-force on sphere 2, N (positive = repulsion). energy: total electrostatic energy at
    fixed free charge, J, including the self energies q_i^2 / (8 pi eps a_i). interaction_energy:
    energy minus the self energies, J (tends to q1 q2 / (4 pi eps R) far apart). terms: order L
    used. change: |force(L) - force(L/2)| in N (nan when ``terms`` was given). y1, y2: scaled
    multipole coefficients y_il (C), l = 0..L, defined in the module docstring.
    """

    force: float
    energy: float
    interaction_energy: float
    terms: int
    change: float
    y1: np.ndarray
    y2: np.ndarray


def coulomb_scale(q1: float, q2: float, R: float, km: float = 1.0) -> float:
    """Signed Coulomb force q1 q2 / (4 pi eps0 km R^2) between point charges, N."""
    return q1 * q2 / (4.0 * math.pi * EPS0 * km * R * R)


def _alpha(k: float, km: float, terms: int) -> np.ndarray:
    """alpha_n = n (kt - 1) / (n kt + n + 1), n = 1..terms, kt = k / km (1 for a conductor)."""
    if math.isinf(k):
        return np.ones(terms)
    kt = k / km
    n = np.arange(1, terms + 1, dtype=float)
    return n * (kt - 1.0) / (n * kt + n + 1.0)


def _kernel(t1: float, t2: float, terms: int) -> np.ndarray:
    """K_nl = C(n+l, n) t1^(n+1/2) t2^(l+1/2), n, l = 0..terms, by Pascal's rule."""
    size = terms + 1
    kernel = np.empty((size, size))
    row = t2 ** np.arange(size, dtype=float)
    row[row < _TINY] = 0.0
    kernel[0] = row
    for n in range(1, size):
        # K_nl = t2 K_n(l-1) + t1 K_(n-1)l, with K_n0 = t1 K_(n-1)0: a first-order filter in l.
        row = lfilter([t1], [1.0, -t2], row)
        row[row < _TINY] = 0.0
        kernel[n] = row
    kernel *= math.sqrt(t1 * t2)
    return kernel


def _check(a1: float, a2: float, k1: float, k2: float, R: float, km: float) -> None:
    if not (a1 > 0 and a2 > 0):
        raise ValueError("radii must be positive")
    if not (k1 > 0 and k2 > 0 and km > 0):
        raise ValueError("permittivities must be positive")
    contact = a1 + a2
    if contact * (1.0 - 1e-14) > R:
        raise ValueError(f"spheres overlap: R = {R!r} < a1 + a2 = {contact!r}")


def _solve_fixed(a1, a2, k1, k2, q1, q2, R, km, terms):
    """Solve the truncated system at order ``terms``; return (force, U_int, y1, y2)."""
    R = max(R, a1 + a2)  # touching within rounding
    eps = EPS0 * km
    t1, t2 = a1 / R, a2 / R
    if t1 + t2 > 1.0:  # rounding at contact: keep t1 + t2 <= 1
        t2 = 1.0 - t1
    L = int(terms)
    kern = _kernel(t1, t2, L)
    al1 = _alpha(k1, km, L)
    al2 = _alpha(k2, km, L)
    y10 = q1 / math.sqrt(t1)
    y20 = q2 / math.sqrt(t2)
    core = kern[1:, 1:]
    r1 = -al1 * kern[1:, 0] * y20
    r2 = -al2 * kern[0, 1:] * y10
    if not (np.any(al1) and np.any(al2)):
        # at least one sphere does not polarise: no mutual coupling beyond the monopoles
        y1 = r1 - al1 * (core @ r2)
        y2 = r2 - al2 * (core.T @ y1)
    else:
        rhs = r1 - al1 * (core @ r2)

        def matvec(v):
            return v - al1 * (core @ (al2 * (core.T @ v)))

        op = LinearOperator((L, L), matvec=matvec, dtype=float)
        y1, info = gmres(op, rhs, rtol=1e-14, atol=0.0, restart=min(L, 200), maxiter=20)
        residual = np.linalg.norm(matvec(y1) - rhs)
        scale = max(np.linalg.norm(rhs), abs(y10) + abs(y20)) or 1.0
        if not np.isfinite(residual) or residual > 1e-11 * scale:
            raise RuntimeError(f"GMRES failed (info={info}, residual {residual:.3g})")
        y2 = r2 - al2 * (core.T @ y1)
    Y1 = np.concatenate(([y10], y1))
    Y2 = np.concatenate(([y20], y2))
    orders = np.arange(L + 1, dtype=float)
    kY2 = kern @ Y2
    # sum_{l,n} (l + n + 1) K_ln y1_l y2_n
    bilinear = (orders * Y1) @ kY2 + Y1 @ (kern @ (orders * Y2)) + Y1 @ kY2
    force = bilinear / (4.0 * math.pi * eps * R * R)
    u_int = (y10 * kY2[0] + y20 * (kern[:, 0] @ Y1)) / (8.0 * math.pi * eps * R)
    return force, u_int, Y1, Y2


def solve(
    a1: float,
    a2: float,
    k1: float,
    k2: float,
    q1: float,
    q2: float,
    R: float,
    km: float = 1.0,
    *,
    terms: int | None = None,
    rtol: float = 1e-10,
    atol: float | None = None,
    max_terms: int = DEFAULT_MAX_TERMS,
) -> PairSolution:
    """Solve the two-sphere problem (arguments as in ``force``) and return a PairSolution."""
    _check(a1, a2, k1, k2, R, km)
    eps = EPS0 * km
    self_energy = (q1 * q1 / a1 + q2 * q2 / a2) / (8.0 * math.pi * eps)
    if terms is not None:
        if terms < 1:
            raise ValueError("terms must be >= 1")
        f, u, y1, y2 = _solve_fixed(a1, a2, k1, k2, q1, q2, R, km, terms)
        return PairSolution(f, u + self_energy, u, int(terms), math.nan, y1, y2)
    if atol is None:
        charge2 = abs(q1 * q2) if q1 != 0.0 and q2 != 0.0 else max(q1 * q1, q2 * q2)
        atol = rtol * charge2 / (4.0 * math.pi * eps * R * R)
    if atol == 0.0:  # both charges zero: everything vanishes
        f, u, y1, y2 = _solve_fixed(a1, a2, k1, k2, q1, q2, R, km, 1)
        return PairSolution(f, u + self_energy, u, 1, 0.0, y1, y2)
    L = START_TERMS
    f_prev, u_prev, _, _ = _solve_fixed(a1, a2, k1, k2, q1, q2, R, km, L)
    change = math.inf
    while max_terms >= 2 * L:
        L *= 2
        f, u, y1, y2 = _solve_fixed(a1, a2, k1, k2, q1, q2, R, km, L)
        change = abs(f - f_prev)
        if change < atol and abs(u - u_prev) < atol * R:
            return PairSolution(f, u + self_energy, u, L, change, y1, y2)
        f_prev, u_prev = f, u
    raise RuntimeError(
        f"series not converged at {L} terms (last force change {change:.3g} N, "
        f"tolerance {atol:.3g} N); gap/a = {(R - a1 - a2) / min(a1, a2):.3g}"
    )


def force(
    a1: float,
    a2: float,
    k1: float,
    k2: float,
    q1: float,
    q2: float,
    R: float,
    km: float = 1.0,
    *,
    terms: int | None = None,
    rtol: float = 1e-10,
    atol: float | None = None,
    max_terms: int = DEFAULT_MAX_TERMS,
) -> float:
    """z-force on sphere 2 (N); positive = repulsion, pushing sphere 2 away from sphere 1.

    a1, a2: radii (m); k1, k2: relative permittivities (numpy.inf = conductor); q1, q2: free
    charges (C), uniform on each surface; R: centre distance (m), R >= a1 + a2; km: relative
    permittivity of the medium. ``terms`` fixes the multipole order L per sphere; otherwise L is
    doubled until the force and energy change by less than rtol times the Coulomb scale (or
    atol, N); see the module docstring.
    """
    return solve(
        a1, a2, k1, k2, q1, q2, R, km, terms=terms, rtol=rtol, atol=atol, max_terms=max_terms
    ).force


def energy(
    a1: float,
    a2: float,
    k1: float,
    k2: float,
    q1: float,
    q2: float,
    R: float,
    km: float = 1.0,
    *,
    include_self: bool = True,
    terms: int | None = None,
    rtol: float = 1e-10,
    atol: float | None = None,
    max_terms: int = DEFAULT_MAX_TERMS,
) -> float:
    """Electrostatic energy (J) at fixed free charges, U = 1/2 sum_i q_i <phi>_i.

    With include_self=False the R-independent self energies q_i^2 / (8 pi eps a_i) are left out
    (the result then tends to q1 q2 / (4 pi eps R) far apart). F = -dU/dR. Other arguments as in
    ``force``.
    """
    sol = solve(
        a1, a2, k1, k2, q1, q2, R, km, terms=terms, rtol=rtol, atol=atol, max_terms=max_terms
    )
    return sol.energy if include_self else sol.interaction_energy


def attraction_onset_gap(
    a1: float,
    a2: float,
    k1: float,
    k2: float,
    q1: float,
    q2: float,
    km: float = 1.0,
    *,
    rtol: float = 1e-10,
    xtol: float = 1e-10,
) -> float:
    """Gap R - a1 - a2 (m) at which the force between like charges changes sign.

    Far apart like charges repel; with polarisable spheres and unequal charges the force turns
    attractive below this gap. The root of force / coulomb_scale is bracketed by halving the gap
    from min(a1, a2) (down to contact) and refined with Brent's method to xtol * min(a1, a2).
    Raises ValueError for unlike or zero charges or if the force is still repulsive at contact.
    """
    if not q1 * q2 > 0.0:
        raise ValueError("attraction_onset_gap needs like (same-sign, nonzero) charges")
    a = min(a1, a2)

    def ratio(gap: float) -> float:
        R = a1 + a2 + gap
        return force(a1, a2, k1, k2, q1, q2, R, km, rtol=rtol) / coulomb_scale(q1, q2, R, km)

    hi = a
    while ratio(hi) <= 0.0:
        hi *= 2.0
        if hi > 1e6 * a:
            raise ValueError("force is not repulsive at large separation")
    lo = hi
    while True:
        lo = lo / 2.0 if lo > 1e-3 * a else 0.0
        if ratio(lo) < 0.0:
            break
        if lo == 0.0:
            raise ValueError("force is repulsive down to contact: no attraction onset")
        hi = lo
    return brentq(ratio, lo, hi, xtol=xtol * a, rtol=4 * np.finfo(float).eps)
