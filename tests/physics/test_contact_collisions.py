"""Head-on collisions against Hertz theory (docs/physics.md section 4)."""

import math

import numpy as np
import pytest
from contact_helpers import make_case, make_stepper

from edem_cli import derived


def _head_on(r1, r2, rho1, rho2, v0, restitution, steps_per_contact=2000, chi=1.0):
    materials = [
        {"name": "a", "density": rho1, "youngs_modulus": 1e7, "poisson_ratio": 0.25},
        {"name": "b", "density": rho2, "youngs_modulus": 3e7, "poisson_ratio": 0.3},
    ]
    m1 = 4 / 3 * math.pi * r1**3 * rho1
    m2 = 4 / 3 * math.pi * r2**3 * rho2
    m_star = m1 * m2 / (m1 + m2)
    r_star = r1 * r2 / (r1 + r2)
    e_star = chi / ((1 - 0.25**2) / 1e7 + (1 - 0.3**2) / 3e7)
    t_c = derived.hertz_contact_time(m_star, r_star, e_star, v0)
    dt = t_c / steps_per_contact
    # Centre-of-mass frame, touching at t = 0.
    v1, v2 = v0 * m2 / (m1 + m2), -v0 * m1 / (m1 + m2)
    data = make_case(
        [
            {
                "material": "a",
                "semi_axes": [r1] * 3,
                "position": [-r1, 0, 0],
                "velocity": [v1, 0, 0],
            },
            {
                "material": "b",
                "semi_axes": [r2] * 3,
                "position": [r2, 0, 0],
                "velocity": [v2, 0, 0],
            },
        ],
        dt=dt,
        restitution=restitution,
        materials=materials,
        stiffness_scale=chi,
    )
    stepper = make_stepper(data)
    state = stepper.state
    overlaps, times = [], []
    for _ in range(3 * steps_per_contact):
        stepper.step()
        gap = state.position[1, 0] - state.position[0, 0] - r1 - r2
        overlaps.append(-gap)
        times.append(state.step * dt)
        if gap > 0 and len(overlaps) > 10:
            break
    overlaps, times = np.array(overlaps), np.array(times)
    # Contact ends where the overlap crosses zero again (linear interpolation).
    k = int(np.argmax(overlaps < 0))
    t_end = times[k - 1] + dt * overlaps[k - 1] / (overlaps[k - 1] - overlaps[k])
    realised = (state.velocity[1, 0] - state.velocity[0, 0]) / -(v2 - v1)
    return {
        "t_contact": t_end,
        "t_hertz": t_c,
        "delta_max": overlaps.max(),
        "delta_hertz": (15 * m_star * v0**2 / (16 * e_star * math.sqrt(r_star))) ** 0.4,
        "restitution": realised,
    }


def test_elastic_contact_time_and_overlap_match_hertz():
    out = _head_on(1e-3, 0.6e-3, 2500.0, 7800.0, 0.8, restitution=1.0)
    print(
        f"\nelastic: t_c {out['t_contact']:.6e} vs Hertz {out['t_hertz']:.6e}; "
        f"delta_max {out['delta_max']:.6e} vs {out['delta_hertz']:.6e}"
    )
    assert out["t_contact"] == pytest.approx(out["t_hertz"], rel=0.01)
    assert out["delta_max"] == pytest.approx(out["delta_hertz"], rel=0.01)
    assert out["restitution"] == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("restitution", [0.3, 0.5, 0.9])
@pytest.mark.parametrize("speed", [0.1, 2.0])
def test_realised_restitution_equals_configured(restitution, speed):
    out = _head_on(1e-3, 0.6e-3, 2500.0, 7800.0, speed, restitution=restitution)
    print(f"\ne = {restitution}, v0 = {speed}: realised {out['restitution']:.6f}")
    assert out["restitution"] == pytest.approx(restitution, rel=0.01)


def test_restitution_with_auto_time_step_is_within_one_percent():
    """The default dt = "auto" (1/50 of the contact time) keeps e within 1%."""
    data = make_case(
        [
            {"semi_axes": [1e-3] * 3, "position": [-1.001e-3, 0, 0], "velocity": [0.5, 0, 0]},
            {"semi_axes": [1e-3] * 3, "position": [1.001e-3, 0, 0], "velocity": [-0.5, 0, 0]},
        ],
        restitution=0.5,
    )
    stepper = make_stepper(data)
    for _ in range(2000):
        stepper.step()
    v = stepper.state.velocity[:, 0]
    assert (v[1] - v[0]) / 1.0 == pytest.approx(0.5, rel=0.01)


@pytest.mark.parametrize("chi", [0.1, 0.01])
def test_stiffness_scale_lengthens_contact_as_chi_to_the_minus_two_fifths(chi):
    """E_R = chi E (Appendix B): t_c scales as chi^(-2/5) and delta_max as chi^(-2/5)."""
    stiff = _head_on(1e-3, 0.6e-3, 2500.0, 7800.0, 0.05, restitution=1.0)
    soft = _head_on(1e-3, 0.6e-3, 2500.0, 7800.0, 0.05, restitution=1.0, chi=chi)
    assert soft["t_contact"] / stiff["t_contact"] == pytest.approx(chi**-0.4, rel=0.01)
    assert soft["delta_max"] / stiff["delta_max"] == pytest.approx(chi**-0.4, rel=0.01)
    assert soft["t_contact"] == pytest.approx(soft["t_hertz"], rel=0.01)
