"""[contact] stiffness_scale = chi < 1 multiplies every electrostatic force, torque and energy
by chi^(2/5) (draft eq. B6, docs/physics.md section 7), and chi = 1 leaves them alone."""

import numpy as np
import pytest

from edem_cli.build import build
from edem_cli.config.models import Case
from edem_cli.stepper import Stepper


def _case(chi: float) -> Case:
    particle = {"material": "glass", "semi_axes": [1e-3, 5e-4, 5e-4]}
    return Case.model_validate(
        {
            "name": "scaled",
            "time": {"dt": 1e-6, "steps": 0},
            "field": {"external": [0.0, 1e5, 0.0]},
            "contact": {"stiffness_scale": chi},
            "electrostatics": {"enabled": True, "patches_per_unit_sphere": 200},
            "material": [
                {
                    "name": "glass",
                    "density": 2500.0,
                    "youngs_modulus": 1e7,
                    "poisson_ratio": 0.25,
                    "permittivity": 4.0,
                }
            ],
            "particle": [
                {
                    **particle,
                    "position": [-1.4e-3, 0.0, 0.0],
                    "charge": 1e-11,
                    "euler": [0.4, 0.3, 0.0],
                },
                {**particle, "position": [1.4e-3, 0.2e-3, 0.0], "charge": -2e-11},
            ],
        }
    )


def _evaluate(chi: float):
    state, sim = build(_case(chi))
    stepper = Stepper(state, sim)
    stepper.evaluate_forces()
    return (
        state.force_electric.copy(),
        state.torque_electric.copy(),
        stepper.energies()["electrostatic"],
    )


@pytest.mark.parametrize("chi", [0.5, 0.01])
def test_reduced_stiffness_scales_electrostatics(chi):
    force, torque, energy = _evaluate(1.0)
    scaled_force, scaled_torque, scaled_energy = _evaluate(chi)
    factor = chi**0.4
    assert np.abs(force).max() > 0 and np.abs(torque).max() > 0 and energy != 0
    np.testing.assert_allclose(scaled_force, factor * force, rtol=1e-12, atol=0)
    np.testing.assert_allclose(scaled_torque, factor * torque, rtol=1e-12, atol=0)
    assert scaled_energy == pytest.approx(factor * energy, rel=1e-12, abs=0)
