"""Integrate stage: the per-particle pass of a step (kernels.step) and what it keeps.

Velocity Verlet for translation and the NO_SQUISH-style splitting for rotation
(kernels.integrate, docs/physics.md section 1). The pass also gathers the pair forces per particle,
adds the walls, and refreshes the per-particle frames (rotation rows, inertial angular
velocity) that the next pair evaluation reads.
"""

from __future__ import annotations

import numpy as np

from edem_cli.kernels import step as kernels
from edem_cli.simulation import Simulation
from edem_cli.stages import PARALLEL_FROM
from edem_cli.stages.contact import ContactStage
from edem_cli.stages.detect import ContactList
from edem_cli.state import ParticleState


class ParticlePass:
    """Runs kernels.step's pass for one system. Holds the constants 1/m (1/kg) and 1/I
    (1/(kg m^2)), the frames rotation (N, 9) and omega_inertial (N, 3) rad/s, the totals
    total_force (N, 3) N and total_torque (N, 3) N m, the kernel's per-chunk results array and
    their combination for the last pass (totals, indexed by kernels.step.WALL_ENERGY ...)."""

    def __init__(self, state: ParticleState, sim: Simulation, contact: ContactStage):
        self.sim = sim
        self.contact = contact
        self.inverse_mass = contact.inverse_mass
        self.inverse_inertia = np.where(sim.driven[:, None], 0.0, 1.0 / state.inertia)
        """Zero for fixed and driven particles, as are their inverse masses."""
        self.rotation = np.empty((state.count, 9))
        self.omega_inertial = np.empty((state.count, 3))
        self.total_force = state.force_contact + state.force_electric
        self.total_torque = state.torque_contact + state.torque_electric
        walls = len(sim.wall_point)
        per_wall = 3 * walls if sim.case.output.contacts else 0
        self.wall_load = np.zeros((state.count if walls else 0, kernels.WALL_FORCES + per_wall))
        """Scratch of the pass: each particle's summed wall force (N) and torque (N m), then,
        for the trajectory's contact records, the force of each wall on it (N)."""
        self.results = np.zeros((kernels.CHUNKS, kernels.RESULTS))
        self.totals = (0.0, 0.0, 0.0, 0.0)
        """The results of the last pass combined (kernels.step._pass_totals)."""
        self.kernel = (
            kernels.particle_pass_parallel
            if state.count >= PARALLEL_FROM
            else kernels.particle_pass_serial
        )
        self._arguments = None
        self.refresh_frames(state)

    def refresh_frames(self, state: ParticleState) -> None:
        """Frames of the current orientations and angular velocities."""
        kernels.frames(state.quaternion, state.omega_body, self.rotation, self.omega_inertial)

    def run(
        self, state: ParticleState, contacts: ContactList, gather: bool, close: bool, open_: bool
    ) -> None:
        """One pass: gather (pair forces, walls, totals), close (second half-kick), open (first
        half-kick of the next step and the drift), in that order per particle."""
        self.totals = self.kernel(gather, close, open_, *self.arguments(state, contacts))

    def arguments(self, state: ParticleState, contacts: ContactList) -> kernels.PassArguments:
        """The pass kernel's arguments after its three flags, by name (kept while the list's
        arrays stay the same: the state's arrays change in place)."""
        pairs = self.contact
        kept = self._arguments
        if (
            kept is not None
            and kept.start_j is contacts.start_j
            and kept.reference is contacts.reference
            and kept.second_force is pairs.second_force
            and kept.position is state.position
        ):
            return kept
        sim = self.sim
        self._arguments = kernels.PassArguments(
            dt=sim.dt,
            first_force=pairs.first_force,
            first_torque=pairs.first_torque,
            start_j=contacts.start_j,
            second_force=pairs.second_force,
            second_torque=pairs.second_torque,
            wall_point=sim.wall_point if len(sim.wall_point) else None,
            wall_normal=sim.wall_normal,
            wall_material=sim.wall_material,
            law=pairs.law,
            model=sim.friction_model,
            wall_history=contacts.wall_history,
            wall_load=self.wall_load,
            position=state.position,
            quaternion=state.quaternion,
            velocity=state.velocity,
            omega_body=state.omega_body,
            semi_axes=state.semi_axes,
            smallest=pairs.smallest,
            mass=state.mass,
            inertia=state.inertia,
            inverse_mass=self.inverse_mass,
            inverse_inertia=self.inverse_inertia,
            driven=sim.driven if sim.driven.any() else None,
            material=state.material,
            gravity=sim.gravity,
            force_electric=state.force_electric,
            torque_electric=state.torque_electric,
            force_contact=state.force_contact,
            torque_contact=state.torque_contact,
            total_force=self.total_force,
            total_torque=self.total_torque,
            rotation=self.rotation,
            omega_inertial=self.omega_inertial,
            reference=contacts.reference,
            reference_quaternion=contacts.reference_quaternion,
            rotation_reach=pairs.rotation_reach,
            box_length=pairs.box,
            periodic=sim.periodic,
            results=self.results,
        )
        return self._arguments

    def wall_energy(self) -> float:
        """Elastic energy of the wall contacts of the last gathering pass (J)."""
        return self.totals[kernels.WALL_ENERGY]

    def deepest_wall_ratio(self) -> float:
        """Deepest wall penetration / smallest semi-axis of the last gathering pass."""
        return self.totals[kernels.WALL_DEPTH]

    def motion_squared(self) -> float:
        """Largest squared motion bound since the list build, from the last drift (m^2):
        displacement plus rotation chord (kernels.candidates)."""
        return self.totals[kernels.MOTION]

    def non_finite(self) -> bool:
        """Whether the last pass left any particle's position or velocity non-finite."""
        return self.totals[kernels.NON_FINITE] > 0.0
