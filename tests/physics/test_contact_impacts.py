"""The contact law against impact theory (docs/physics.md sections 4.2-4.3): the configured
restitution realised head-on with no tensile force, rigid-body Coulomb theory in gross
sliding (tangential impulse mu J_n, the force never along the slip), no energy lost
without friction, the stick regime independent of the time step, and energy never created
in pure stick, where the exact theory of complete adhesion is the reference."""

from __future__ import annotations

import numpy as np
import pytest
from impact_helpers import RADIUS, sphere_impact, wall_impact

from edem_cli.contact_laws import FRICTION_LAWS
from edem_cli.restitution import SMALLEST, damping_ratio, restitution
from edem_cli.validation.dem_theory import microslip_impact


def _scaled_restitution_rk4(alpha: float, steps: int = 20_000) -> float:
    """e of x'' = -(4/3) x^1.5 - (2/sqrt 3) alpha x^0.25 x' (force clipped at 0), x(0) = 0,
    x'(0) = 1, by classical Runge-Kutta with a fixed step, the end found by linear
    interpolation of the force's zero: independent of restitution.py's integrator."""
    c = 2.0 / np.sqrt(3.0) * alpha

    def force(x, v):
        x = max(x, 0.0)
        return 4.0 / 3.0 * x**1.5 + c * x**0.25 * v

    h = 3.0 / steps
    x, v, previous = 0.0, 1.0, 0.0
    for n in range(steps):
        k1x, k1v = v, -force(x, v)
        k2x, k2v = v + 0.5 * h * k1v, -force(x + 0.5 * h * k1x, v + 0.5 * h * k1v)
        k3x, k3v = v + 0.5 * h * k2v, -force(x + 0.5 * h * k2x, v + 0.5 * h * k2v)
        k4x, k4v = v + h * k3v, -force(x + h * k3x, v + h * k3v)
        nx = x + h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x)
        nv = v + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        now = force(nx, nv)
        if n > 10 and now <= 0.0 < previous:
            w = previous / (previous - now)
            return -(v + w * (nv - v))
        x, v, previous = nx, nv, now
    raise AssertionError("the scaled contact did not end")


@pytest.mark.parametrize("alpha", [0.2, 1.0, 3.0])
def test_restitution_map_against_an_independent_integration(alpha):
    assert restitution(alpha) == pytest.approx(_scaled_restitution_rk4(alpha), rel=2e-5)


def test_restitution_map_is_monotonic_and_inverts():
    alphas = np.linspace(0.0, 12.0, 49)
    values = np.array([restitution(a) for a in alphas])
    assert values[0] == pytest.approx(1.0, abs=1e-9)
    assert np.all(np.diff(values) < 0.0)
    for e in (SMALLEST, 0.05, 0.3, 0.5, 0.9, 0.999):
        assert restitution(damping_ratio(e)) == pytest.approx(e, rel=1e-9)
    assert damping_ratio(1.0) == 0.0


@pytest.mark.parametrize("e", [0.05, 0.1, 0.3, 0.5, 0.7, 0.9, 1.0])
@pytest.mark.parametrize("gap", [5e-4, 5.37e-4])
def test_head_on_restitution_realised_without_tension(e, gap):
    """dt = "auto", two phases of the first touch within a step."""
    impact = wall_impact(e, 0.3, normal_speed=0.5, gap=gap)
    assert impact.restitution == pytest.approx(e, rel=5e-3)
    assert impact.tension == 0.0


@pytest.mark.parametrize("e", [0.1, 0.5])
def test_sphere_pair_restitution_realised(e):
    impact = sphere_impact(e, 0.0, normal_speed=0.5)
    # the first sphere's normal velocity: v1 = v0 (1 - e) / 2 for equal spheres, one at rest
    assert impact.v1[2] / impact.v0[2] == pytest.approx((1.0 - e) / 2.0, abs=2.5e-3)
    assert impact.tension == 0.0


# Slip at the contact point stops only if the tangential impulse mu (1 + e) v_n m* reaches
# m_t u_0 (m_t the contact point's tangential mass): for a sphere on a wall or on an equal
# sphere at rest, when u_0 <= 3.5 mu (1 + e) v_n = 1.33 m/s at mu = 0.4, e = 0.9,
# v_n = 0.5 m/s. u_0 = 3 m/s: the contact slides throughout.
GROSS_SLIDING = [
    ("wall, oblique", lambda e, mu, model: wall_impact(e, mu, model, tangential_speed=3.0)),
    ("sphere, oblique", lambda e, mu, model: sphere_impact(e, mu, model, tangential_speed=3.0)),
    # R omega_0 / v_n = 6 (Chung & Ooi's spinning drop)
    ("wall, spinning", lambda e, mu, model: wall_impact(e, mu, model, spin=6 * 0.5 / RADIUS)),
]


@pytest.mark.parametrize("model", FRICTION_LAWS.names())
@pytest.mark.parametrize("e", [0.5, 0.9])
@pytest.mark.parametrize(("case", "impact"), GROSS_SLIDING, ids=[c for c, _ in GROSS_SLIDING])
def test_gross_sliding_follows_rigid_body_coulomb_theory(case, impact, e, model):
    mu = 0.4
    result = impact(e, mu, model)
    assert result.tangential_impulse == pytest.approx(mu * result.normal_impulse, rel=5e-3)
    assert result.sliding_steps > 0
    assert result.along_slip == 0, "the tangential force pointed along the slip"


@pytest.mark.parametrize("model", FRICTION_LAWS.names())
@pytest.mark.parametrize("friction", [0.0, 0.5])
def test_elastic_impacts_without_tangential_work_keep_their_energy(model, friction):
    """e = 1: frictionless oblique, and head-on with friction (no slip to resist)."""
    speed = 0.3 if friction == 0.0 else 0.0
    result = wall_impact(1.0, friction, model, tangential_speed=speed, steps_per_contact=1000)
    assert result.energy1 == pytest.approx(result.energy0, rel=1e-6)


@pytest.mark.parametrize("poisson_ratio", [0.0, 0.25, 0.4])
def test_pure_stick_elastic_impact_never_creates_energy(poisson_ratio):
    """mu = 10, e = 1. The reference is the exact quasi-static theory of complete adhesion
    (the microslip theory of edem_cli/validation/dem_theory.py with no slip): its stick
    impact loses a quarter of the tangential energy, because the contact recedes over stuck,
    sheared ground. The law may lose less (its unloading rule is the stored force scaled with
    the stiffness, an approximation of that theory) but never gains."""
    vn, vt = 0.5, 0.3
    result = wall_impact(1.0, 10.0, tangential_speed=vt, normal_speed=vn,
                         poisson_ratio=poisson_ratio)  # fmt: skip
    # Sphere and wall of one material: E* = E / (2 (1 - nu^2)), G* = G / (2 (2 - nu)).
    stiffness_ratio = (1.0 - poisson_ratio) / (2.0 * (2.0 - poisson_ratio))
    stuck = 1e9  # no slip anywhere: complete adhesion
    reference = microslip_impact(stuck, stiffness_ratio, vt / (stuck * vn))
    reference_lost = 2.0 / 7.0 * (1.0 - reference.slip_ratio**2)  # of (1/2) m v_t^2
    tangential = 0.5 * (result.energy0 * 2.0 / (vn**2 + vt**2)) * vt**2  # (1/2) m v_t^2
    lost = (result.energy0 - result.energy1) / tangential
    assert 0.0 < lost <= reference_lost * 1.01
    assert reference_lost > 0.2


def test_stick_regime_does_not_depend_on_the_time_step():
    """e = 0.5, mu = 0.4, a small tangential speed: the contact sticks; rebound spin and
    tangential speed at 200 and 4,000 steps per contact."""
    coarse = wall_impact(0.5, 0.4, tangential_speed=0.05, steps_per_contact=200)
    fine = wall_impact(0.5, 0.4, tangential_speed=0.05, steps_per_contact=4000)
    assert coarse.w1[1] == pytest.approx(fine.w1[1], rel=5e-3)
    assert coarse.v1[0] == pytest.approx(fine.v1[0], rel=5e-3)
    assert abs(fine.w1[1]) > 10.0, "the sphere was set spinning"
