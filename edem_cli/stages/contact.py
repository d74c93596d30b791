"""Contact stage: forces and torques of the touching pairs found by the detect stage.

With no contact model yet the contact forces are zero; the stage still owns
state.force_contact and state.torque_contact and returns the elastic energy (J).
"""

from __future__ import annotations

from edem_cli.build import Simulation
from edem_cli.stages.detect import ContactList
from edem_cli.state import ParticleState


def apply_contact(state: ParticleState, sim: Simulation, contacts: ContactList) -> float:
    """Set contact forces (N) and torques (N m) for `contacts`; return the elastic energy."""
    state.force_contact[:] = 0.0
    state.torque_contact[:] = 0.0
    return 0.0
