"""Electrostatics stage: forces and torques from free and induced surface charges.

The boundary-element solve lands with the electrostatics issue; until then the electric
forces are zero. The stage owns state.force_electric and state.torque_electric and returns
the electrostatic energy (J).
"""

from __future__ import annotations

from edem_cli.build import Simulation
from edem_cli.state import ParticleState


def apply_electrostatics(state: ParticleState, sim: Simulation) -> float:
    """Set electric forces (N) and torques (N m); return the electrostatic energy."""
    state.force_electric[:] = 0.0
    state.torque_electric[:] = 0.0
    return 0.0
