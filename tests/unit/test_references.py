"""Closed-form electrostatics references of edem_cli/validation/references.py against
independent facts: docs/physics.md section 7 reference values, spheroid closed forms, quadrature,
image-charge limits and finite differences."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from edem_cli.validation import references as ref

EPS0 = 8.8541878128e-12  # F/m, CODATA 2018 (written out: the test checks the constant too)
Q = 1.0e-15  # C
R = 1.0e-4  # m


# --- A.2: torque on a dielectric ellipsoid (docs/physics.md section 7) -------------------------

TORQUE_REFERENCE = {
    1: 0.0,
    2: 2.21272,
    3: 4.90928,
    4: 7.73764,
    5: 10.59671,
    6: 13.45440,
    7: 16.30060,
    8: 19.13287,
}


@pytest.mark.parametrize("a", sorted(TORQUE_REFERENCE))
def test_torque_matches_physics_md_reference_values(a):
    # eps_m = eps0 kappa_m = 1 and E0 = 1, kt = 2.5, b = c = 1, E = (1, 1, 1).
    m = ref.ellipsoid_torque((a, 1.0, 1.0), 2.5 / EPS0, 1.0 / EPS0, (1.0, 1.0, 1.0))
    expected = TORQUE_REFERENCE[a]
    assert abs(m[0]) <= 1e-12 * max(expected, 1.0)
    if expected == 0.0:
        np.testing.assert_allclose(m, 0.0, atol=1e-12)
    else:
        np.testing.assert_allclose(np.abs(m[1:]), expected, rtol=1e-5)
        # the long (x) axis turns towards the field: M_z > 0, M_y < 0 for E = (1, 1, 1)
        assert m[2] > 0.0 > m[1]


def test_torque_component_form_and_medium_scaling():
    rng = np.random.default_rng(7)
    for _ in range(20):
        semi = rng.uniform(0.2, 3.0, 3) * 1e-4
        field = rng.normal(size=3) * 1e5
        kp, km = rng.uniform(1.0, 10.0), rng.uniform(1.0, 3.0)
        kt, lx = kp / km, ref.depolarization_factors(semi)
        pref = 4 * math.pi * EPS0 * km * np.prod(semi) / 3 * (kt - 1) ** 2
        m = ref.ellipsoid_torque(semi, kp, km, field)
        for k in range(3):
            i, j = (k + 1) % 3, (k + 2) % 3
            mk = (
                pref
                * (lx[j] - lx[i])
                * field[i]
                * field[j]
                / ((1 + (kt - 1) * lx[i]) * (1 + (kt - 1) * lx[j]))
            )
            assert m[k] == pytest.approx(mk, rel=1e-10, abs=1e-12 * np.abs(m).max())
        # at fixed kt the torque scales with eps_m
        np.testing.assert_allclose(
            ref.ellipsoid_torque(semi, 3 * kp, 3 * km, field), 3 * m, rtol=1e-12
        )


# --- depolarisation factors -------------------------------------------------------------


def test_sphere_depolarization_is_one_third():
    np.testing.assert_allclose(ref.depolarization_factors((2e-3, 2e-3, 2e-3)), 1 / 3, rtol=1e-14)


def test_depolarization_sums_to_one_and_orders_with_axes():
    rng = np.random.default_rng(3)
    for semi in rng.uniform(0.05, 5.0, (50, 3)):
        lk = ref.depolarization_factors(semi)
        assert lk.sum() == pytest.approx(1.0, abs=1e-13)
        # the longest axis has the smallest factor
        np.testing.assert_array_equal(np.argsort(lk), np.argsort(-semi))


@pytest.mark.parametrize("aspect", [1.01, 1.5, 2.0, 5.0, 20.0])
def test_prolate_spheroid_closed_form(aspect):
    e = math.sqrt(1 - 1 / aspect**2)
    la = (1 - e**2) / e**3 * (math.atanh(e) - e)
    lk = ref.depolarization_factors((aspect, 1.0, 1.0))
    np.testing.assert_allclose(lk, [la, (1 - la) / 2, (1 - la) / 2], rtol=1e-10)


@pytest.mark.parametrize("aspect", [1.5, 4.0, 20.0])
def test_oblate_spheroid_closed_form(aspect):
    e = math.sqrt(aspect**2 - 1)  # a = b = aspect, c = 1
    lc = (1 + e**2) / e**3 * (e - math.atan(e))
    lk = ref.depolarization_factors((aspect, aspect, 1.0))
    np.testing.assert_allclose(lk, [(1 - lc) / 2, (1 - lc) / 2, lc], rtol=1e-10)


def test_depolarization_against_quadrature():
    rng = np.random.default_rng(11)
    for semi in rng.uniform(0.2, 4.0, (6, 3)):
        sq = semi**2

        def integrand(s, k, sq=sq):
            return 1 / ((s + sq[k]) * math.sqrt((s + sq[0]) * (s + sq[1]) * (s + sq[2])))

        quad_l = [
            np.prod(semi)
            / 2
            * quad(integrand, 0, np.inf, args=(k,), epsabs=0, epsrel=1e-13, limit=200)[0]
            for k in range(3)
        ]
        np.testing.assert_allclose(ref.depolarization_factors(semi), quad_l, rtol=1e-10)


# --- A.1: point charge and a neutral dielectric sphere ----------------------------------


def _neutral_conductor(d, km):
    """Images -qR/r at R^2/r and +qR/r at the centre: U = (1/2) q phi_images, F = -dU/dr."""
    r, eps = R + d, EPS0 * km
    u = -(Q**2) * R**3 / (8 * math.pi * eps * r**2 * (r**2 - R**2))
    f = -(Q**2) * R**3 * (2 * r**2 - R**2) / (4 * math.pi * eps * r**3 * (r**2 - R**2) ** 2)
    return u, f


@pytest.mark.parametrize("km", [1.0, 2.0])
@pytest.mark.parametrize("kt", [0.3, 2.5, 10.0])
def test_energy_far_field_is_the_induced_dipole(km, kt):
    r = R + 30 * R
    u_dipole = -(Q**2) * R**3 * (kt - 1) / (kt + 2) / (8 * math.pi * EPS0 * km * r**4)
    u = ref.point_charge_sphere_energy(Q, 30 * R, R, kt * km, km)
    assert u == pytest.approx(u_dipole, rel=1e-2, abs=0.0)
    assert abs(u / u_dipole - 1) > 1e-5  # the n = 2 term is really there


def test_energy_vanishes_without_contrast():
    d = R * np.array([0.01, 0.3, 5.0])
    np.testing.assert_array_equal(ref.point_charge_sphere_energy(Q, d, R, 2.0, 2.0), 0.0)


@pytest.mark.parametrize("km", [1.0, 2.0])
def test_conducting_limit_matches_neutral_conductor_images(km):
    d = R * np.array([0.5, 0.2, 1.0, 3.0])
    u_img, f_img = _neutral_conductor(d, km)
    np.testing.assert_allclose(
        ref.point_charge_sphere_energy(Q, d, R, 1e8 * km, km), u_img, rtol=1e-5
    )
    np.testing.assert_allclose(
        ref.point_charge_sphere_force(Q, d, R, 1e8 * km, km), f_img, rtol=1e-5
    )


def test_close_approach_tends_to_the_plane_image():
    # d << R: image -q (kt-1)/(kt+1) at depth d, U = -q^2 (kt-1)/((kt+1) 16 pi eps_m d);
    # the curvature correction is O((d/R) ln(R/d)), so the error shrinks with d.
    kt, km = 2.5, 2.0
    errs = []
    for d in R * np.array([1e-2, 1e-3]):
        u_plane = -(Q**2) * (kt - 1) / (kt + 1) / (16 * math.pi * EPS0 * km * d)
        errs.append(abs(ref.point_charge_sphere_energy(Q, d, R, kt * km, km) / u_plane - 1))
    assert errs[1] < 1e-2 and errs[1] < errs[0] / 4


def test_series_converged_at_small_gap_and_vectorised():
    d = R * np.array([0.01, 0.02, 0.1, 1.0])
    kt = 4.0
    n = np.arange(1, 40001, dtype=float)
    x = (R / (R + d[:, None])) ** 2
    brute = (n * (1 - kt) / ((1 + kt) * n + 1) * x ** (n + 1)).sum(axis=1)
    brute *= Q**2 / (8 * math.pi * EPS0 * R)
    u = ref.point_charge_sphere_energy(Q, d, R, kt, 1.0)
    np.testing.assert_allclose(u, brute, rtol=1e-12)
    assert u.shape == d.shape
    u0 = ref.point_charge_sphere_energy(Q, d[0], R, kt, 1.0)
    assert isinstance(u0, float) and u0 == pytest.approx(u[0], rel=1e-14, abs=0.0)


@pytest.mark.parametrize("km", [1.0, 2.0])
@pytest.mark.parametrize("gap", [0.05, 0.1, 0.5, 2.0])
def test_force_is_minus_energy_derivative(gap, km):
    d, kp = gap * R, 5.0
    h = 1e-4 * d
    u_plus, u_minus = (ref.point_charge_sphere_energy(Q, d + s, R, kp, km) for s in (h, -h))
    f = ref.point_charge_sphere_force(Q, d, R, kp, km)
    assert f == pytest.approx(-(u_plus - u_minus) / (2 * h), rel=1e-7, abs=0.0)
    assert f < 0.0  # kappa_p > kappa_m attracts


def test_low_permittivity_sphere_repels():
    assert ref.point_charge_sphere_energy(Q, 0.3 * R, R, 1.0, 3.0) > 0.0
    assert ref.point_charge_sphere_force(Q, 0.3 * R, R, 1.0, 3.0) > 0.0


# --- section 5: dielectric sphere in a uniform field ------------------------------------


@pytest.mark.parametrize("km", [1.0, 2.0])
@pytest.mark.parametrize("kp", [1.0, 3.0, 80.0])
def test_sphere_surface_charge_dipole_equals_ellipsoid_dipole(kp, km):
    e0 = 2.0e5
    sigma = lambda t: ref.dielectric_sphere_surface_charge(math.cos(t), R, kp, km, e0)  # noqa
    # p = int sigma r dS; r dS = R^3 (sin t cos p, sin t sin p, cos t) sin t dt dp
    pz = (
        2
        * math.pi
        * R**3
        * quad(lambda t: sigma(t) * math.cos(t) * math.sin(t), 0, math.pi, epsabs=0, epsrel=1e-13)[
            0
        ]
    )
    amplitude = 3 * EPS0 * km * e0
    total = (
        2
        * math.pi
        * R**2
        * quad(
            lambda u: ref.dielectric_sphere_surface_charge(u, R, kp, km, e0),
            -1.0,
            1.0,
            epsabs=1e-10 * amplitude,
        )[0]
    )  # int sigma dS, dS = R^2 d(cos t) dp
    p = ref.ellipsoid_dipole((R, R, R), kp, km, (0.0, 0.0, e0))
    np.testing.assert_allclose(p[:2], 0.0, atol=0.0)
    assert pz == pytest.approx(p[2], rel=1e-8, abs=0.0)
    assert abs(total) <= 1e-12 * 4 * math.pi * R**2 * amplitude  # neutral


def test_sphere_surface_charge_conducting_limit():
    # perfect conductor in a uniform field: sigma = 3 eps_m E0 cos(theta)
    cos_t = np.linspace(-1, 1, 7)
    np.testing.assert_allclose(
        ref.dielectric_sphere_surface_charge(cos_t, R, 2e12, 2.0, 1e5),
        3 * EPS0 * 2.0 * 1e5 * cos_t,
        rtol=1e-10,
        atol=1e-30,
    )


@pytest.mark.parametrize("km", [1.0, 2.0])
@pytest.mark.parametrize("kp", [1.5, 3.0, 80.0])
def test_sphere_surface_charge_solves_the_section5_equation(kp, km):
    # medium-scaled form: kbar' sigma + eps dkappa' (E_sigma . n) = -eps dkappa' (E_ext . n),
    # E_sigma the principal-value field of sigma itself, here by quadrature at the pole
    e0, eps, kt = 1e5, EPS0 * km, kp / km
    sigma = lambda t: ref.dielectric_sphere_surface_charge(math.cos(t), R, kp, km, e0)  # noqa
    # n . (r_pole - r') = R (1 - cos t), |r_pole - r'| = 2 R sin(t/2), dS = 2 pi R^2 sin t dt
    en = quad(
        lambda t: (
            sigma(t)
            * R
            * (1 - math.cos(t))
            * 2
            * math.pi
            * R**2
            * math.sin(t)
            / (4 * math.pi * eps * (2 * R * math.sin(t / 2)) ** 3)
        ),
        0,
        math.pi,
        epsabs=0,
        epsrel=1e-12,
    )[0]
    lhs = (kt + 1) / 2 * sigma(0.0) + eps * (1 - kt) * en
    assert lhs == pytest.approx(-eps * (1 - kt) * e0, rel=1e-10, abs=0.0)
