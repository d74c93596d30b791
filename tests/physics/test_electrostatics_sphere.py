"""A dielectric sphere in a uniform field (edem_cli.bem against Jackson 4.4 and docs/physics.md
section 5): the induced surface charge, its dipole and net charge, the rejected conventions
of the draft, the exact force q E on a charged sphere, and convergence under mesh refinement.

Measured at 956 patches (pytest -s prints them): max |sigma_b - analytic| / peak = 1.23e-3
(kappa_m = 1, kt = 2.5) and 6.2e-4 (kappa_m = 2.5, kt = 1.6); dipole error 1.0e-3 and 5.1e-4;
net induced charge < 1e-16 of sum |q_b|; the fitted amplitude is 0.1% from docs/physics.md's law and
52-186% from the draft's; F = q E to 3e-15; torque on the charged sphere 1.6e-4 (5.7e-5) q E R
(mesh asymmetry).
"""

import numpy as np
import pytest
from electrostatics_helpers import (
    EPS0,
    MM,
    bound_density,
    report,
    solve,
    sphere_dipole,
    sphere_in_field_conventions,
)

from edem_cli.validation import references as ref

R = 1.0 * MM
E0 = 1.0e5  # V/m
DIRECTION = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
CENTRE = np.array([0.4, -0.2, 0.7]) * MM
TURN = np.array([0.1, 0.7, -0.3, 0.6]) / np.linalg.norm([0.1, 0.7, -0.3, 0.6])

CASES = {  # kappa_m: kappa_p (kt = 2.5 and 1.6)
    1.0: 2.5,
    2.5: 4.0,
}


@pytest.fixture(scope="module")
def neutral_sphere_solutions():
    """A neutral dielectric sphere off the origin, turned, in an oblique field, per kappa_m."""
    out = {}
    for km, kp in CASES.items():
        _, sol = solve([R] * 3, [0.0], [kp], km, E0 * DIRECTION, CENTRE, TURN)
        out[km] = sol
    return out


def _cos_theta(sol):
    return sol.patches.normal @ DIRECTION


@pytest.mark.parametrize("km", sorted(CASES))
def test_induced_density_matches_the_analytic_law(neutral_sphere_solutions, km):
    sol = neutral_sphere_solutions[km]
    kp = CASES[km]
    assert sol.report.converged
    sigma_b = bound_density(sol)
    expected = ref.dielectric_sphere_surface_charge(_cos_theta(sol), R, kp, km, E0)
    # the reference itself, typed out: 3 eps0 kappa_m (kt - 1)/(kt + 2) E0 cos(theta)
    kt = kp / km
    np.testing.assert_allclose(
        expected, 3 * EPS0 * km * (kt - 1) / (kt + 2) * E0 * _cos_theta(sol), rtol=1e-12
    )
    peak = np.abs(expected).max()
    error = np.abs(sigma_b - expected).max() / peak
    rms = np.sqrt(np.mean((sigma_b - expected) ** 2)) / peak
    report(
        f"sphere in a field, kappa_m = {km}, kappa_p = {kp}, {sol.patches.count} patches",
        [f"max |sigma_b - analytic| / peak = {error:.3e}", f"rms / peak = {rms:.3e}"],
    )
    assert error < 3e-3
    assert rms < 1.5e-3


@pytest.mark.parametrize("km", sorted(CASES))
def test_induced_dipole_and_zero_net_charge(neutral_sphere_solutions, km):
    sol = neutral_sphere_solutions[km]
    p = sol.patches
    q_b = bound_density(sol) * p.area
    dipole = (q_b[:, None] * (p.position - CENTRE)).sum(axis=0)
    expected = sphere_dipole(R, CASES[km], km, E0 * DIRECTION)
    error = np.linalg.norm(dipole - expected) / np.linalg.norm(expected)
    net = abs(q_b.sum()) / np.abs(q_b).sum()
    report(
        f"sphere dipole, kappa_m = {km}",
        [f"|p - p_Jackson| / |p| = {error:.3e}", f"net induced charge / sum |q_b| = {net:.1e}"],
    )
    assert error < 3e-3
    assert net < 1e-12
    # a neutral body in a uniform field feels no force, and p is parallel to E (no torque)
    scale = np.linalg.norm(expected) * E0
    assert np.linalg.norm(sol.force[0]) < 1e-9 * scale
    assert np.linalg.norm(sol.torque[0]) < 3e-3 * scale


@pytest.mark.parametrize("km", sorted(CASES))
def test_the_drafts_conventions_are_ruled_out(neutral_sphere_solutions, km):
    """Fit sigma_b = s cos(theta); s must be docs/physics.md's amplitude, O(1) away from the
    amplitudes the draft's misprinted eqs. 2.39-2.40 predict (see sphere_in_field_amplitude)."""
    sol = neutral_sphere_solutions[km]
    kt = CASES[km] / km
    cos = _cos_theta(sol)
    w = sol.patches.area
    s = (w * cos * bound_density(sol)).sum() / (w * cos * cos).sum() / (EPS0 * km * E0)
    laws = sphere_in_field_conventions(kt)
    assert laws["docs/physics.md"] == pytest.approx(3 * (kt - 1) / (kt + 2), rel=1e-12)
    report(
        f"fitted s/(eps E0) = {s:.5f}, kt = {kt}",
        [
            f"{name:16s} predicts {value:+.5f}  (|s - it| / s = {abs(s - value) / s:.3f})"
            for name, value in laws.items()
        ],
    )
    correct = laws.pop("docs/physics.md")
    assert abs(s - correct) < 2e-3 * abs(correct)
    for name, wrong in laws.items():
        assert abs(s - wrong) > 0.4 * abs(correct), name


@pytest.mark.parametrize("km", sorted(CASES))
def test_force_on_a_charged_dielectric_sphere_is_exactly_qE(km):
    q = 1.0e-12
    field = np.array([1.0e5, -2.0e5, 3.0e4])
    _, sol = solve([R] * 3, [q], [3.0], km, field, CENTRE, TURN)
    error = np.abs(sol.force[0] - q * field).max() / (q * np.linalg.norm(field))
    torque = np.linalg.norm(sol.torque[0]) / (q * np.linalg.norm(field) * R)
    report(
        f"charged sphere (kappa_p = 3) in a field, kappa_m = {km}",
        [f"|F - q E| / qE = {error:.1e}", f"|M| / (q E R) = {torque:.1e}"],
    )
    assert error < 1e-9
    assert torque < 2e-3


# --------------------------------------------------------------------------- convergence

RESOLUTIONS = (300, 956, 2500)


def test_sphere_in_field_error_is_small_at_every_mesh_and_the_dipole_converges():
    """Measured with the 3-point rule and the near integrals: density error 2.5e-4, 3.1e-4,
    2.4e-4 and dipole error 2.3e-4, 2.1e-4, 1.6e-4 at 300, 956, 2500 patches (with one-point
    sums: 2.2e-3, 1.2e-3, 7.9e-4 and 1.7e-3, 1.0e-3, 6.6e-4). The density error no longer
    falls with the mesh: what is left is the curvature self-term's, which models a patch as
    a disc (an equilateral triangle's own integral is 2% smaller). The exact triangle integral
    would converge here (6.2e-4, 2.0e-4, 8.1e-5) but costs accuracy near contact, where the
    disc model is the better one (docs/physics.md section 5.4)."""
    km, kp = 1.0, 2.5
    field = E0 * DIRECTION
    density, dipole, rows = [], [], []
    for resolution in RESOLUTIONS:
        _, sol = solve(
            [R] * 3, [0.0], [kp], km, field, CENTRE, TURN, patches_per_unit_sphere=resolution
        )
        p = sol.patches
        sigma_b = bound_density(sol)
        expected = ref.dielectric_sphere_surface_charge(p.normal @ DIRECTION, R, kp, km, E0)
        density.append(np.abs(sigma_b - expected).max() / np.abs(expected).max())
        d = ((sigma_b * p.area)[:, None] * (p.position - CENTRE)).sum(axis=0)
        exact = sphere_dipole(R, kp, km, field)
        dipole.append(np.linalg.norm(d - exact) / np.linalg.norm(exact))
        rows.append(f"{p.count:5d} patches: density {density[-1]:.3e}, dipole {dipole[-1]:.3e}")
    report("sphere in a field, mesh refinement", rows)
    assert max(density) < 4e-4
    assert dipole[0] > dipole[1] > dipole[2] and dipole[0] < 3e-4
