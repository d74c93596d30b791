"""The two-sphere multipole-series reference (tests/physics/sphere_pair_series.py) against
independent facts: Coulomb's law without polarisation, the image series of a point charge near a
dielectric sphere, the charge-induced-dipole force far apart, F = -dU/dR by finite differences,
convergence in the number of terms, attraction of like charges, Newton's third law, and Kelvin's
image charges for two equal conducting spheres."""

import itertools
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "physics"))
import sphere_pair_series as sps

EPS0 = 8.8541878128e-12  # F/m, typed out independently of the module under test
A = 1.0e-3  # m
Q = 1.0e-12  # C


def coulomb(q1, q2, R, km=1.0):
    return q1 * q2 / (4.0 * math.pi * EPS0 * km * R * R)


# --- no polarisation: Coulomb's law exactly -------------------------------------------------


@pytest.mark.parametrize("km", [1.0, 2.5, 80.0])
@pytest.mark.parametrize("gap", [0.0, 0.01, 1.0, 10.0])
def test_unpolarisable_spheres_obey_coulomb(km, gap):
    a1, a2, q1, q2 = A, 0.4 * A, 3.0 * Q, -0.7 * Q
    R = a1 + a2 + gap * a2
    f = sps.force(a1, a2, km, km, q1, q2, R, km)
    assert abs(f - coulomb(q1, q2, R, km)) <= 1e-12 * abs(coulomb(q1, q2, R, km))
    assert f == pytest.approx(sps.coulomb_scale(q1, q2, R, km), rel=1e-14)
    u_int = sps.energy(a1, a2, km, km, q1, q2, R, km, include_self=False)
    expected = q1 * q2 / (4.0 * math.pi * EPS0 * km * R)
    assert abs(u_int - expected) <= 1e-12 * abs(expected)
    u = sps.energy(a1, a2, km, km, q1, q2, R, km)
    self_energy = (q1**2 / a1 + q2**2 / a2) / (8.0 * math.pi * EPS0 * km)
    assert u == pytest.approx(expected + self_energy, rel=1e-12)


# --- point charge near a neutral dielectric sphere: image series ----------------------------


def image_series(q, a, kt, d, km):
    """Energy and force on the sphere for a point charge q at distance d from the surface of a
    neutral sphere (radius a, relative permittivity kt * km):
    U = q^2/(8 pi eps a) sum_{n>=1} n (1 - kt)/((1 + kt) n + 1) (a/(a + d))^(2n+2),
    F = -dU/dR with R = a + d (positive = repulsion)."""
    eps = EPS0 * km
    R = a + d
    n = np.arange(1, 400_001, dtype=float)
    c = n * (1.0 - kt) / ((1.0 + kt) * n + 1.0)
    x = (a / R) ** (2.0 * n + 2.0)
    u = q * q / (8.0 * math.pi * eps * a) * np.sum(c * x)
    f = q * q / (8.0 * math.pi * eps * a * R) * np.sum(c * (2.0 * n + 2.0) * x)
    return u, f


@pytest.mark.parametrize("k2, km", [(2.0, 1.0), (10.0, 1.0), (80.0, 2.0), (0.5, 1.0)])
@pytest.mark.parametrize("d", [1.0, 0.1, 0.01])
def test_point_charge_near_dielectric_sphere_matches_image_series(k2, km, d):
    a1 = 1e-6 * A
    R = A + d * A
    sol = sps.solve(a1, A, km, k2, Q, 0.0, R, km)
    u_ref, f_ref = image_series(Q, A, k2 / km, d * A, km)
    assert sol.interaction_energy == pytest.approx(u_ref, rel=1e-9)
    assert sol.force == pytest.approx(f_ref, rel=1e-9)
    if k2 > km:
        assert sol.force < 0.0  # a polarisable sphere is attracted to the charge


# --- far apart: charge - induced dipole ------------------------------------------------------


@pytest.mark.parametrize("k, km", [(2.0, 1.0), (10.0, 1.0), (10.0, 2.5)])
def test_far_force_is_charge_induced_dipole(k, km):
    eps = EPS0 * km
    kt = k / km
    alpha = 4.0 * math.pi * eps * A**3 * (kt - 1.0) / (kt + 2.0)
    errors = []
    for ratio in (5.0, 10.0, 20.0, 40.0):
        R = ratio * A
        f = sps.force(1e-6 * A, A, km, k, Q, 0.0, R, km)
        dipole = -2.0 * Q * Q * alpha / ((4.0 * math.pi * eps) ** 2 * R**5)
        errors.append(abs(f / dipole - 1.0))
    assert all(e2 < e1 for e1, e2 in itertools.pairwise(errors))
    assert errors[2] < 1e-2  # R = 20 a
    # the first correction is the induced quadrupole, relative size ~ (a/R)^2
    assert errors[3] < 0.3 * errors[2]


# --- F = -dU/dR -------------------------------------------------------------------------------

FD_CASES = [
    # a1, a2, k1, k2, q1, q2, km
    (A, A, 10.0, 10.0, Q, 0.2 * Q, 1.0),
    (A, 0.5 * A, 3.0, 7.0, Q, -0.3 * Q, 2.0),
    (0.7 * A, A, np.inf, 4.0, 0.0, Q, 1.0),
]


@pytest.mark.parametrize("case", FD_CASES)
@pytest.mark.parametrize("gap", [1.0, 0.1, 0.01, 0.001])
def test_force_is_minus_energy_gradient(case, gap):
    a1, a2, k1, k2, q1, q2, km = case
    amin = min(a1, a2)
    R = a1 + a2 + gap * amin
    sol = sps.solve(a1, a2, k1, k2, q1, q2, R, km)
    L = sol.terms  # fixed order, so that U(R) is one smooth function
    h = min(0.002, gap / 100.0) * amin

    def u(r):
        return sps.energy(a1, a2, k1, k2, q1, q2, r, km, include_self=False, terms=L)

    # five-point centred difference, error O(h^4)
    dudr = (u(R - 2 * h) - 8 * u(R - h) + 8 * u(R + h) - u(R + 2 * h)) / (12 * h)
    charge2 = abs(q1 * q2) or max(q1 * q1, q2 * q2)
    scale = max(abs(sol.force), 1e-3 * abs(coulomb(charge2, 1.0, R, km)))
    assert abs(-dudr - sol.force) < 1e-8 * scale


# --- convergence ------------------------------------------------------------------------------


@pytest.mark.parametrize("k", [2.0, 10.0])
@pytest.mark.parametrize("gap", [0.01, 0.001, 0.0])
def test_converged_force_is_stable_when_terms_double(k, gap):
    R = 2 * A + gap * A
    sol = sps.solve(A, A, k, k, Q, 0.2 * Q, R)
    doubled = sps.force(A, A, k, k, Q, 0.2 * Q, R, terms=2 * sol.terms)
    assert abs(doubled - sol.force) < 1e-10 * abs(coulomb(Q, 0.2 * Q, R))
    assert sol.terms <= 1024


def test_not_converged_raises():
    with pytest.raises(RuntimeError, match="not converged"):
        sps.force(A, A, np.inf, np.inf, Q, 0.2 * Q, 2 * A, max_terms=256)


def test_overlap_raises():
    with pytest.raises(ValueError, match="overlap"):
        sps.force(A, A, 2.0, 2.0, Q, Q, 1.99 * A)


# --- like charges attract near contact --------------------------------------------------------


def test_like_charges_attract_near_contact():
    args = (A, A, 10.0, 10.0, Q, 0.2 * Q)
    assert sps.force(*args, 3.0 * A) > 0.0  # gap 1 a: repulsive
    assert sps.force(*args, 2.02 * A) < 0.0  # gap 0.02 a: attractive
    onset = sps.attraction_onset_gap(*args, 1.0)
    assert 0.02 * A < onset < A
    assert sps.force(*args, 2 * A + onset * (1 + 1e-4)) > 0.0
    assert sps.force(*args, 2 * A + onset * (1 - 1e-4)) < 0.0


def test_equal_charges_on_equal_spheres_never_attract():
    with pytest.raises(ValueError, match="repulsive down to contact"):
        sps.attraction_onset_gap(A, A, 10.0, 10.0, Q, Q)


# --- Newton's third law -----------------------------------------------------------------------


@pytest.mark.parametrize("gap", [0.5, 0.01, 0.0])
def test_swapping_the_spheres_gives_the_reaction_force(gap):
    a1, a2, k1, k2, q1, q2, km = A, 0.6 * A, 12.0, 3.0, -0.4 * Q, 1.3 * Q, 1.5
    R = a1 + a2 + gap * a2
    f_on_2 = sps.force(a1, a2, k1, k2, q1, q2, R, km)
    # Force on sphere 1 (now labelled 2), measured along the line pointing away from the other
    # sphere: equal magnitude, opposite direction as a vector.
    f_on_1 = sps.force(a2, a1, k2, k1, q2, q1, R, km)
    assert f_on_1 == pytest.approx(f_on_2, rel=1e-9)
    u12 = sps.energy(a1, a2, k1, k2, q1, q2, R, km)
    u21 = sps.energy(a2, a1, k2, k1, q2, q1, R, km)
    assert u12 == pytest.approx(u21, rel=1e-12)


# --- conductor limit: Kelvin image charges ----------------------------------------------------


def kelvin_equal_spheres(Q_each, a, R, km):
    """Two equal conducting spheres with equal charge sit at one potential V. The images in
    sphere 1 (distance s from its centre towards sphere 2): q0 = 4 pi eps a V at s = 0, then
    q_(m+1) = -q_m a / (R - s_m) at s_(m+1) = a^2 / (R - s_m); sphere 2 holds the mirror image.
    Returns (force on sphere 2, total energy Q V)."""
    eps = EPS0 * km
    qs, ss = [1.0], [0.0]
    while abs(qs[-1]) > 1e-18:
        qs.append(-qs[-1] * a / (R - ss[-1]))
        ss.append(a * a / (R - ss[-1]))
    qs, ss = np.array(qs), np.array(ss)
    scale = Q_each / qs.sum()  # charges for total Q_each per sphere
    qs = qs * scale
    dist = R - ss[:, None] - ss[None, :]
    f = np.sum(qs[:, None] * qs[None, :] / dist**2) / (4.0 * math.pi * eps)
    V = scale / (4.0 * math.pi * eps * a)
    return f, Q_each * V  # U = (Q V + Q V) / 2


@pytest.mark.parametrize("gap", [1.0, 0.3, 0.1, 0.01])
def test_conductor_limit_matches_kelvin_images(gap):
    R = 2 * A + gap * A
    f_ref, u_ref = kelvin_equal_spheres(Q, A, R, 1.0)
    sol = sps.solve(A, A, np.inf, np.inf, Q, Q, R)
    assert sol.force == pytest.approx(f_ref, rel=1e-9)
    assert sol.energy == pytest.approx(u_ref, rel=1e-12)
    # a huge but finite permittivity approaches the conductor
    assert sps.force(A, A, 1e9, 1e9, Q, Q, R) == pytest.approx(f_ref, rel=1e-6)
