"""The broad phase as seen by the physics: two resting spheres pressed together by a fixed
overlap feel the Hertz force (4/3) E* sqrt(R*) delta^(3/2) once, whatever the domain.

At rest there is no damping and no friction, so the closed form is exact. Two far-away
spectator spheres stretch the open y and z extents so that the cell grid is coarsened
(dims product > 8 N + 1000), which turns the 3-cell periodic x axis into 2 cells.
"""

import math

import numpy as np

from edem_cli.build import build
from edem_cli.config import validate_case
from edem_cli.stepper import Stepper

MM = 1e-3
E, NU = 1e7, 0.25


def pressed_pair(periodic_x):
    particles = [
        {"material": "g", "semi_axes": [MM] * 3, "position": [3.0 * MM, 0.0, 0.0]},
        {"material": "g", "semi_axes": [MM] * 3, "position": [4.99 * MM, 0.0, 0.0]},
        {"material": "g", "semi_axes": [MM] * 3, "position": [1.0 * MM, 60 * MM, 60 * MM]},
        {"material": "g", "semi_axes": [MM] * 3, "position": [1.0 * MM, 60 * MM, 0.0]},
    ]
    data = {
        "name": "pressed",
        "time": {"dt": 1e-7, "steps": 1},
        "material": [{"name": "g", "density": 2500.0, "youngs_modulus": E, "poisson_ratio": NU}],
        "particle": particles,
        "contact": {"allow_initial_overlap": True},
        "domain": {
            "min": [0.0, -5 * MM, -5 * MM],
            "max": [7.35 * MM, 70 * MM, 70 * MM],
            "periodic": [periodic_x, False, False],
        },
    }
    state, sim = build(validate_case(data, "test"))
    stepper = Stepper(state, sim)
    stepper.evaluate_forces()
    return stepper


def hertz_force():
    e_star = 1.0 / (2.0 * (1.0 - NU**2) / E)
    return 4.0 / 3.0 * e_star * math.sqrt(0.5 * MM) * (0.01 * MM) ** 1.5


def _check(stepper):
    f = stepper.state.force_contact
    np.testing.assert_allclose(f[0], [-hertz_force(), 0.0, 0.0], rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(f[1], -f[0], rtol=1e-14)
    np.testing.assert_array_equal(f[2:], 0.0)


def test_pressed_spheres_feel_hertz_force_open_domain():
    _check(pressed_pair(periodic_x=False))


def test_pressed_spheres_feel_hertz_force_once_in_periodic_domain():
    stepper = pressed_pair(periodic_x=True)
    _check(stepper)  # fails: force_contact[0] is -2 x Hertz
    assert len(stepper.contacts.pairs) == 1
