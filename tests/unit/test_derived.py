"""Mass, inertia and time scales of edem_cli/derived.py against closed forms and quadrature."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from edem_cli import derived


def test_ellipsoid_mass_closed_form():
    semi = np.array([[3e-3, 2e-3, 1e-3], [1e-3, 1e-3, 1e-3], [5e-4, 2e-4, 1e-4]])
    rho = np.array([2500.0, 1000.0, 7800.0])
    expected = [
        4 / 3 * math.pi * 3e-3 * 2e-3 * 1e-3 * 2500.0,
        4 / 3 * math.pi * 1e-9 * 1000.0,
        4 / 3 * math.pi * 5e-4 * 2e-4 * 1e-4 * 7800.0,
    ]
    np.testing.assert_allclose(derived.ellipsoid_mass(semi, rho), expected, rtol=1e-14)


def test_ellipsoid_inertia_closed_form():
    semi = np.array([[3.0, 2.0, 1.0], [1.0, 4.0, 2.0]])
    mass = np.array([2.0, 0.5])
    expected = [
        [2.0 * (4 + 1) / 5, 2.0 * (1 + 9) / 5, 2.0 * (9 + 4) / 5],
        [0.5 * (16 + 4) / 5, 0.5 * (4 + 1) / 5, 0.5 * (1 + 16) / 5],
    ]
    np.testing.assert_allclose(derived.ellipsoid_inertia(semi, mass), expected, rtol=1e-14)


def test_sphere_inertia_is_two_fifths_m_r_squared():
    r = np.array([1e-3, 0.7, 12.0])
    semi = np.repeat(r[:, None], 3, axis=1)
    mass = derived.ellipsoid_mass(semi, np.full(3, 2500.0))
    inertia = derived.ellipsoid_inertia(semi, mass)
    np.testing.assert_allclose(
        inertia, np.repeat((0.4 * mass * r**2)[:, None], 3, axis=1), rtol=1e-14
    )


def test_mass_and_inertia_by_monte_carlo_integration():
    """Integrate rho and rho (y^2 + z^2) etc. over points sampled in the bounding box."""
    rng = np.random.default_rng(0)
    a, b, c = 3.0, 2.0, 1.0
    rho = 2.0
    pts = rng.uniform(-1.0, 1.0, (2_000_000, 3)) * [a, b, c]
    inside = (pts**2 / np.array([a, b, c]) ** 2).sum(axis=1) <= 1.0
    box_volume = 8 * a * b * c
    weight = rho * box_volume / len(pts)
    x, y, z = pts[inside].T
    mc_mass = weight * inside.sum()
    mc_inertia = weight * np.array([(y**2 + z**2).sum(), (z**2 + x**2).sum(), (x**2 + y**2).sum()])
    semi = np.array([[a, b, c]])
    mass = derived.ellipsoid_mass(semi, np.array([rho]))
    np.testing.assert_allclose(mass, [mc_mass], rtol=3e-3)
    np.testing.assert_allclose(derived.ellipsoid_inertia(semi, mass)[0], mc_inertia, rtol=5e-3)


def _rayleigh_reference(r, rho, e, nu):
    g = e / (2.0 * (1.0 + nu))
    return math.pi * r * math.sqrt(rho / g) / (0.1631 * nu + 0.8766)


@pytest.mark.parametrize(
    "r, rho, e, nu",
    [
        (1e-3, 2500.0, 1e7, 0.25),
        (5e-4, 7800.0, 2e11, 0.3),
        (2e-2, 1000.0, 1e6, 0.0),
        (1e-6, 3000.0, 7e10, 0.49),
    ],
)
def test_rayleigh_time_formula(r, rho, e, nu):
    assert derived.rayleigh_time(r, rho, e, nu) == pytest.approx(
        _rayleigh_reference(r, rho, e, nu), rel=1e-14
    )


def test_rayleigh_time_known_value():
    # Glass, R = 1 mm, rho = 2500, E = 1e7, nu = 0.25: G = 4e6 Pa,
    # T = pi 1e-3 sqrt(2500 / 4e6) / (0.040775 + 0.8766) = 8.5644e-5 s.
    assert derived.rayleigh_time(1e-3, 2500.0, 1e7, 0.25) == pytest.approx(
        math.pi * 1e-3 * 0.025 / 0.917375, rel=1e-12
    )


def test_safe_time_step_uses_smallest_semi_axis_and_fraction():
    semi = np.array([[3e-3, 2e-3, 1e-3], [2e-3, 2e-3, 2e-3], [4e-4, 9e-4, 8e-4]])
    rho = np.array([2500.0, 2500.0, 1000.0])
    e = np.array([1e7, 1e7, 1e9])
    nu = np.array([0.25, 0.25, 0.3])
    expected = min(_rayleigh_reference(semi[k].min(), rho[k], e[k], nu[k]) for k in range(3))
    assert derived.safe_time_step(semi, rho, e, nu) == pytest.approx(expected / 20.0, rel=1e-14)


def test_step_count_explicit_steps_win():
    assert derived.step_count(17, None, 1e-3) == 17
    assert derived.step_count(0, None, 1e-3) == 0


@settings(max_examples=500, deadline=None)
@given(st.integers(0, 10**8), st.floats(1e-9, 1.0))
def test_step_count_exact_multiple_of_dt(n, dt):
    duration = n * dt  # rounded product: duration / dt may differ from n by an ulp
    assert derived.step_count(None, duration, dt) == n


@pytest.mark.parametrize(
    "duration, dt, n",
    [
        (0.01, 1e-5, 1000),
        (0.3, 0.1, 3),
        (0.7, 0.1, 7),
        (1.0, 1e-6, 10**6),
        (0.0, 1e-4, 0),
        (2.5e-3, 2.5e-6, 1000),
    ],
)
def test_step_count_decimal_multiples(duration, dt, n):
    assert derived.step_count(None, duration, dt) == n


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 10**6), st.floats(0.01, 0.99), st.floats(1e-7, 1e-2))
def test_step_count_rounds_partial_steps_up(n, fraction, dt):
    """A duration that is not a whole multiple is covered: ceil(duration / dt)."""
    duration = (n + fraction) * dt
    assert derived.step_count(None, duration, dt) == n + 1


@pytest.mark.parametrize("n", [10**9, 3 * 10**9])
def test_step_count_exact_multiple_large_counts(n):
    dt = 2.0**-20  # exact binary dt: duration / dt is exactly n
    assert derived.step_count(None, n * dt, dt) == n


# ---------------------------------------------------------------------------------------------
# Contact time scales (auto time step)
# ---------------------------------------------------------------------------------------------


def _hertz_contact_time_by_ode(m_star, r_star, e_star, v0):
    """Duration of an elastic head-on Hertz contact, m* d''= -(4/3) E* sqrt(R*) d^(3/2),
    integrated numerically from d = 0, d' = v0 until d returns to 0."""
    from scipy.integrate import solve_ivp

    k = 4.0 / 3.0 * e_star * math.sqrt(r_star)

    def rhs(_t, y):
        return [y[1], -k / m_star * max(y[0], 0.0) ** 1.5]

    def back_to_zero(_t, y):
        return y[0]

    back_to_zero.terminal, back_to_zero.direction = True, -1
    scale = 2.868 * (m_star**2 / (r_star * e_star**2 * v0)) ** 0.2
    sol = solve_ivp(
        rhs,
        (0.0, 10 * scale),
        [0.0, v0],
        events=back_to_zero,
        rtol=1e-11,
        atol=1e-18,
        max_step=scale / 200,
    )
    return float(sol.t_events[0][0])


@pytest.mark.parametrize(
    "m_star, r_star, e_star, v0",
    [(1.6e-5, 5e-4, 5.3e6, 1.0), (2e-3, 2e-3, 7e10, 0.1), (1e-7, 1e-4, 1e8, 10.0)],
)
def test_hertz_contact_time_against_ode(m_star, r_star, e_star, v0):
    assert derived.hertz_contact_time(m_star, r_star, e_star, v0) == pytest.approx(
        _hertz_contact_time_by_ode(m_star, r_star, e_star, v0), rel=2e-3
    )


def _mean_curvature_brute_force(a, b, c, n=401):
    """Mean curvature of x^2/a^2 + y^2/b^2 + z^2/c^2 = 1 over a surface grid, from the
    level-set formula H = (|g|^2 tr(Hs) - g^T Hs g) / (2 |g|^3), g = grad F, Hs = Hess F."""
    t, p = np.meshgrid(
        np.linspace(0, math.pi, n),
        np.linspace(0, 2 * math.pi, 2 * (n - 1), endpoint=False),
        indexing="ij",
    )
    x, y, z = a * np.sin(t) * np.cos(p), b * np.sin(t) * np.sin(p), c * np.cos(t)
    d = np.array([2 / a**2, 2 / b**2, 2 / c**2])
    g = np.stack((d[0] * x, d[1] * y, d[2] * z))
    g2 = (g**2).sum(axis=0)
    ghg = (d[:, None, None] * g**2).sum(axis=0)
    return (g2 * d.sum() - ghg) / (2 * g2**1.5)


@pytest.mark.parametrize(
    "semi", [(3.0, 2.0, 1.0), (1.0, 1.0, 1.0), (2.0, 0.5, 0.5), (1.0, 3.0, 2.0), (0.5, 0.5, 2.0)]
)
def test_smallest_mean_curvature_against_surface_sampling(semi):
    h = _mean_curvature_brute_force(*semi)
    got = derived.smallest_mean_curvature(np.array([semi]))[0]
    assert got == pytest.approx(h.min(), rel=1e-9)


def test_safe_time_step_is_below_the_shortest_contact_time():
    """Two prolate spheroids (3, 1, 1) mm touching side by side (flattest contact,
    R* = 1/(2 H_min)) at the impact speed: the auto dt must not exceed CONTACT_FRACTION of that
    contact's duration, computed here by integrating the Hertz equation."""
    semi = np.array([[3e-3, 1e-3, 1e-3], [3e-3, 1e-3, 1e-3]])
    rho = np.full(2, 2500.0)
    e, nu = np.full(2, 1e7), np.full(2, 0.25)
    mass = derived.ellipsoid_mass(semi, rho)
    e_star = 1.0 / (2 * (1 - 0.25**2) / 1e7)
    speed = 20.0
    h_min = _mean_curvature_brute_force(3e-3, 1e-3, 1e-3).min()
    side_on = _hertz_contact_time_by_ode(mass[0] / 2, 1.0 / (2 * h_min), e_star, speed)
    dt = derived.safe_time_step(semi, rho, e, nu, mass, e_star, speed)
    rayleigh = derived.rayleigh_time(1e-3, 2500.0, 1e7, 0.25) / 20
    assert derived.CONTACT_FRACTION * side_on < rayleigh  # the contact bound is the binding one
    assert dt <= derived.CONTACT_FRACTION * side_on * (1 + 1e-9)


def test_safe_time_step_is_below_the_contact_time_of_spheres():
    """For spheres every contact has R* = r/2: the auto dt is within CONTACT_FRACTION of the
    Hertz contact time of the two lightest spheres (ODE reference)."""
    semi = np.array([[1e-3] * 3, [2e-3] * 3])
    rho = np.full(2, 2500.0)
    e, nu = np.full(2, 1e7), np.full(2, 0.25)
    mass = derived.ellipsoid_mass(semi, rho)
    e_star = 1.0 / (2 * (1 - 0.25**2) / 1e7)
    speed = 20.0
    t_c = _hertz_contact_time_by_ode(mass[0] / 2, 0.5e-3, e_star, speed)
    dt = derived.safe_time_step(semi, rho, e, nu, mass, e_star, speed)
    assert dt <= derived.CONTACT_FRACTION * t_c * (1 + 2e-3)
    assert dt == pytest.approx(derived.CONTACT_FRACTION * t_c, rel=2e-3)
