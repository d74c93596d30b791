"""The stage sequence of one time step. This docstring is the one place that fixes the order.

Every force evaluation runs

    detect -> contact -> electrostatics -> gather

and a step n -> n + 1 (velocity Verlet, kick-drift-kick) is

    open       v += dt/2 a_n, Omega kicked by M_n; x, q drift over dt
    detect     candidate pairs (Verlet list, rebuilt when needed)
    contact    exact overlap test, contact geometry, forces and torques per pair
    electrostatics   electric forces and torques at step n + 1
    gather     per particle: pair forces in list order, wall forces, totals
    close      v += dt/2 a_{n+1}, Omega kicked by M_{n+1}; step += 1

Step 0 evaluates detect -> contact -> electrostatics -> gather once on the initial state, so
that the first frame carries the initial forces. Writers run after a step, on their cadence
(runner.py). advance(k) runs k steps with each step's gather and close and the next step's
open in one pass over the particles (kernels.step); the arithmetic is that of k separate
steps, bit for bit.
"""

from __future__ import annotations

import numpy as np

from edem_cli.errors import SimulationDiverged
from edem_cli.simulation import Simulation
from edem_cli.stages.contact import ContactStage
from edem_cli.stages.detect import ContactList, detect
from edem_cli.stages.electrostatics import ElectrostaticStage
from edem_cli.stages.integrate import ParticlePass
from edem_cli.state import ParticleState
from edem_cli.stop import never


def assert_finite(state: ParticleState, sim: Simulation, step: int | None = None) -> None:
    """Raise SimulationDiverged naming the particles whose state is not finite, if any, at
    `step` (default state.step)."""
    bad = ~state.is_finite()
    if bad.any():
        names = ", ".join(sim.labels[i] for i in np.flatnonzero(bad)[:5])
        what = f"non-finite state of {names}{' and others' if bad.sum() > 5 else ''}"
        raise SimulationDiverged(
            f"the simulation diverged at step {state.step if step is None else step}: {what}. "
            "The last checkpoint is "
            f"kept; try a smaller time.dt (now {sim.dt:.3g} s, safe estimate "
            f"{sim.safe_dt:.3g} s).",
            detail=what,
        )


class Stepper:
    """Advances one ParticleState in place; keeps the potential energies of the last force
    evaluation."""

    def __init__(
        self,
        state: ParticleState,
        sim: Simulation,
        contacts: ContactList | None = None,
        electrostatics: dict[str, np.ndarray] | None = None,
        check=never,
    ):
        self.state = state
        self.sim = sim
        self.contacts = (
            contacts if contacts is not None else ContactList.empty(state, sim.wall_point.shape[0])
        )
        self.contact = ContactStage(state, sim)
        self.electrostatics = ElectrostaticStage(state, sim, electrostatics, check)
        self.particles = ParticlePass(state, sim, self.contact)
        self.elastic_energy = 0.0
        self.electrostatic_energy = 0.0
        self.pair_energy = 0.0

    @property
    def total_force(self) -> np.ndarray:
        """Contact plus electric force per particle (N, 3) N, of the last evaluation."""
        return self.particles.total_force

    @property
    def total_torque(self) -> np.ndarray:
        """Contact plus electric torque per particle (N, 3) N m, of the last evaluation."""
        return self.particles.total_torque

    def evaluate_forces(self, at_step: int | None = None) -> None:
        """detect -> contact -> electrostatics -> gather at the current positions, which are
        those of step `at_step` (default state.step)."""
        state = self.state
        self.particles.refresh_frames(state)
        detect(state, self.sim, self.contacts)
        self._pair_and_electric_forces(state.step if at_step is None else at_step)
        self._pass(gather=True, close=False, open_=False)

    def step(self) -> None:
        """Advance by one time step."""
        self.advance(1)

    def advance(self, steps: int) -> None:
        """Advance by `steps` time steps (same bits as that many step() calls)."""
        state, particles = self.state, self.particles
        self._pass(gather=False, close=False, open_=True)
        for done in range(steps):
            detect(state, self.sim, self.contacts, particles.motion_squared())
            self._pair_and_electric_forces(state.step + 1)
            self._pass(gather=True, close=True, open_=done < steps - 1)
            state.step += 1

    def _pair_and_electric_forces(self, at_step: int) -> None:
        self.pair_energy = self.contact.pair_forces(
            self.state, self.contacts, self.particles.rotation, self.particles.omega_inertial
        )
        self.electrostatic_energy = self.electrostatics.apply(self.state, at_step)

    def _pass(self, gather: bool, close: bool, open_: bool) -> None:
        particles = self.particles
        particles.run(self.state, self.contacts, gather, close, open_)
        if gather:
            self.elastic_energy = self.pair_energy + particles.wall_energy()
            if particles.deepest_wall_ratio() > self.contact.max_overlap_fraction:
                self.contact.raise_wall_penetration(self.state)
        if particles.non_finite():
            # The pass worked on step state.step + 1 (its drift, or its close).
            assert_finite(self.state, self.sim, self.state.step + 1)

    def stage_arrays(self) -> dict[str, dict[str, np.ndarray]]:
        """The arrays a checkpoint must keep to continue bit for bit, per stage."""
        return {"contacts": self.contacts.arrays(), "electrostatics": self.electrostatics.arrays()}

    @property
    def can_stop_mid_step(self) -> bool:
        """Whether a step may stop part way (stop.py: only the induced-charge solve can)."""
        solver = self.electrostatics.solver
        return solver is not None and solver.active

    def snapshot(self) -> dict:
        """Copies of what a checkpoint holds, at the current (completed) step."""
        return {
            "step": self.state.step,
            "state": {k: v.copy() for k, v in self.state.arrays().items()},
            "stages": {
                stage: {k: np.array(v, copy=True) for k, v in arrays.items()}
                for stage, arrays in self.stage_arrays().items()
            },
            "energies": (self.elastic_energy, self.electrostatic_energy, self.pair_energy),
        }

    def rewind(self, snapshot: dict) -> None:
        """Go back to a snapshot after a step stopped part way (stop.py), for the checkpoint:
        the state, the contact list and the electrostatics are those of the snapshot's step,
        bit for bit. The particle pass keeps the partial step's totals, so the stepper is
        not advanced again; the runner writes the checkpoint and ends."""
        state = self.state
        for name, array in snapshot["state"].items():
            np.copyto(getattr(state, name), array)
        state.step = snapshot["step"]
        self.contacts = ContactList.from_arrays(snapshot["stages"]["contacts"], state)
        if snapshot["stages"]["electrostatics"]:
            self.electrostatics.restore(snapshot["stages"]["electrostatics"])
        self.elastic_energy, self.electrostatic_energy, self.pair_energy = snapshot["energies"]

    def energies(self) -> dict[str, float]:
        """Energies (J) of the current state, as written to frames/energy/<name>."""
        return {
            "kinetic_translational": self.state.kinetic_energy_translational(),
            "kinetic_rotational": self.state.kinetic_energy_rotational(),
            "elastic": self.elastic_energy,
            "electrostatic": self.electrostatic_energy,
            "gravitational": self.state.gravitational_energy(self.sim.gravity),
        }
