"""The stage sequence of one time step. This docstring is the one place that fixes the order.

Every force evaluation runs

    detect -> contact -> electrostatics -> integrate

and a step n -> n + 1 (velocity Verlet, kick-drift-kick) is

    integrate.open_step    v += dt/2 a_n, Omega kicked by M_n; x, q drift over dt
    detect                 candidate pairs (Verlet list, rebuilt when needed)
    contact                exact overlap test, contact geometry, forces and torques
    electrostatics         electric forces and torques at step n + 1
    integrate.close_step   v += dt/2 a_{n+1}, Omega kicked by M_{n+1}; step += 1

Step 0 evaluates detect -> contact -> electrostatics once on the initial state, so that the
first frame carries the initial forces. Writers run after a step, on their cadence (runner.py).
"""

from __future__ import annotations

import numpy as np

from edem_cli.build import Simulation
from edem_cli.stages import integrate
from edem_cli.stages.contact import ContactStage
from edem_cli.stages.detect import ContactList, detect
from edem_cli.stages.electrostatics import ElectrostaticStage
from edem_cli.state import ParticleState


class Stepper:
    """Advances one ParticleState in place; keeps the potential energies of the last force
    evaluation."""

    def __init__(self, state: ParticleState, sim: Simulation,
                 contacts: ContactList | None = None,
                 electrostatics: dict[str, np.ndarray] | None = None):
        self.state = state
        self.sim = sim
        self.contacts = contacts if contacts is not None else ContactList.empty(
            state, sim.wall_point.shape[0])
        self.total_force = state.force_contact + state.force_electric
        self.total_torque = state.torque_contact + state.torque_electric
        self.contact = ContactStage(state, sim)
        self.electrostatics = ElectrostaticStage(state, sim, electrostatics)
        self.elastic_energy = 0.0
        self.electrostatic_energy = 0.0

    def evaluate_forces(self, at_step: int | None = None) -> None:
        """detect -> contact -> electrostatics at the current positions, which are those of
        step `at_step` (default state.step; inside step() they are already the next step's)."""
        contacts = detect(self.state, self.sim, self.contacts)
        self.elastic_energy = self.contact.apply(self.state, contacts)
        self.electrostatic_energy = self.electrostatics.apply(
            self.state, self.state.step if at_step is None else at_step)
        np.add(self.state.force_contact, self.state.force_electric, out=self.total_force)
        np.add(self.state.torque_contact, self.state.torque_electric, out=self.total_torque)

    def step(self) -> None:
        """Advance by one time step."""
        integrate.open_step(self.state, self.sim, self.total_force, self.total_torque)
        self.evaluate_forces(self.state.step + 1)
        integrate.close_step(self.state, self.sim, self.total_force, self.total_torque)

    def stage_arrays(self) -> dict[str, dict[str, np.ndarray]]:
        """The arrays a checkpoint must keep to continue bit for bit, per stage."""
        return {"contacts": self.contacts.arrays(),
                "electrostatics": self.electrostatics.arrays()}

    def energies(self) -> dict[str, float]:
        """Energies (J) of the current state, as written to frames/energy/<name>."""
        return {
            "kinetic_translational": self.state.kinetic_energy_translational(),
            "kinetic_rotational": self.state.kinetic_energy_rotational(),
            "elastic": self.elastic_energy,
            "electrostatic": self.electrostatic_energy,
            "gravitational": self.state.gravitational_energy(self.sim.gravity),
        }
