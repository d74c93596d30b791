"""Contact stage: Hertz-damping-friction forces and torques of touching pairs and walls.

For each candidate pair of the detect stage's list, kernels.contact_pairs.pair_forces runs
the exact separation test, finds the contact points, normal, overlap and mean curvatures
(kernels.ellipsoid_pair) and the force law (kernels.hertz). The per-particle pass of the
stepper (kernels.step) sums them per particle in list order and adds the walls, exact
ellipsoid-plane contacts. A pathological overlap (a centre inside
the other body) or an overlap beyond MAX_OVERLAP_FRACTION of the smaller semi-axis stops
the run as diverged.
"""

from __future__ import annotations

import numpy as np

from edem_cli.errors import SimulationDiverged
from edem_cli.kernels import contact_pairs as kernels
from edem_cli.kernels.ellipsoid_pair import PATHOLOGICAL
from edem_cli.kernels.hertz import law_table
from edem_cli.kernels.walls import wall_penetration
from edem_cli.simulation import Simulation
from edem_cli.stages import PARALLEL_FROM
from edem_cli.stages.detect import ContactList, rotation_reach, sphere_mask
from edem_cli.state import ParticleState

MAX_OVERLAP_FRACTION = 0.3


def _diverged(state: ParticleState, sim: Simulation, what: str) -> SimulationDiverged:
    if sim.dt > sim.safe_dt:
        advice = (
            f"try a smaller time.dt (now {sim.dt:.3g} s; the safe estimate is "
            f'{sim.safe_dt:.3g} s, and time.dt = "auto" uses it)'
        )
    else:
        advice = (
            f"the time step ({sim.dt:.3g} s) is already within the safe estimate, so the "
            "overlap is physical: the particles are too soft for Hertz contact at these "
            "speeds; raise youngs_modulus, or set contact.impact_velocity to the real "
            'impact speed so that dt = "auto" resolves it'
        )
    return SimulationDiverged(
        f"the simulation diverged at step {state.step + 1}: {what}. The "
        f"last checkpoint is kept; {advice}.",
        detail=what,
    )


class ContactStage:
    """Contact forces for one system; holds the per-particle constants the kernels need and
    the per-pair work arrays (reused while the pair list keeps its length)."""

    def __init__(self, state: ParticleState, sim: Simulation):
        self.sim = sim
        self.bounding = state.semi_axes.max(axis=1)
        self.is_sphere = sphere_mask(state.semi_axes)
        self.spheres_only = bool(self.is_sphere.all())
        """No ellipsoid: the pair kernel gets no rotation rows and compiles without that path."""
        self.inverse_mass = np.where(sim.driven, 0.0, 1.0 / state.mass)
        """1/m (1/kg), zero for fixed and driven particles (infinite mass in a contact)."""
        self.smallest = state.semi_axes.min(axis=1)
        self.inverse_smallest = 1.0 / self.smallest
        self.inverse_semi_axes = 1.0 / state.semi_axes
        self.rotation_reach = rotation_reach(state.semi_axes)
        """2 a_max per particle, 0 for spheres (m): the detect stage's motion bound."""
        self.law = law_table(sim.e_star, sim.g_star, sim.damping, sim.friction)
        """E*, G*, sqrt(4 G*/E*), alpha and mu per material pair (M, M, 5)."""
        self.box = np.where(sim.periodic, sim.box_length, 1.0)
        self.max_overlap_fraction = MAX_OVERLAP_FRACTION
        self.largest_overlap_fraction = 0.0
        """Deepest particle-particle overlap of the last evaluation over the pair's smaller
        smallest semi-axis."""
        self.chunk = np.zeros((kernels.CHUNKS, 3))
        self._pairs = None
        self.pair_mass = np.zeros(0)
        """m* of each pair of the current list (kg; reduced_masses)."""
        self._arguments = None
        self.first_force = np.zeros((state.count, 3))
        """Per particle, the sum of the pair forces on it as first member (N)."""
        self.first_torque = np.zeros((state.count, 3))
        """Per particle, the sum of the pair torques on it as first member (N m)."""
        self._allocate(0)

    def _allocate(self, count: int) -> None:
        self.second_force = np.zeros((count, 3))
        """Force on the second member of each pair (N), in second-member order
        (ContactList.order_j), from the last evaluation."""
        self.second_torque = np.zeros((count, 3))
        """Torque on the second member of each pair (N m), in the same order."""
        self.overlap = np.zeros(count)
        self.status = np.full(count, kernels.UNSET, dtype=np.int8)
        """Per pair, kernels.ellipsoid_pair's OVERLAPPING, SEPARATED or PATHOLOGICAL."""

    def touching_pairs(self) -> int:
        """Particle-particle pairs in contact at the last evaluation."""
        return int(np.count_nonzero(self.status == kernels.OVERLAPPING))

    @property
    def largest_overlap(self) -> float:
        """Deepest particle-particle overlap of the last evaluation (m)."""
        return float(self.overlap.max()) if len(self.overlap) else 0.0

    def pair_forces(
        self,
        state: ParticleState,
        contacts: ContactList,
        rotation: np.ndarray,
        omega_inertial: np.ndarray,
    ) -> float:
        """Forces and torques of every candidate pair at the current positions and
        velocities (rotation rows (N, 9) and inertial angular velocities (N, 3) of the same
        state); update the contact history; return the elastic energy of the pairs (J)."""
        sim = self.sim
        pairs = contacts.pairs
        if len(self.overlap) != len(pairs):
            self._allocate(len(pairs))
        if pairs is not self._pairs:
            # A new list: its slots hold nothing yet, and the kernel writes them all.
            self.status.fill(kernels.UNSET)
            self._pairs = pairs
            self.pair_mass = reduced_masses(pairs, state.mass, self.inverse_mass)
        pair_forces = (
            kernels.pair_forces_parallel
            if len(pairs) >= PARALLEL_FROM
            else kernels.pair_forces_serial
        )
        energy, worst, lowest = pair_forces(
            *self.arguments(state, contacts, rotation, omega_inertial)
        )
        self.largest_overlap_fraction = worst
        if len(pairs) and (lowest < 0 or worst > MAX_OVERLAP_FRACTION):
            _check_pair_overlaps(state, sim, pairs, self.overlap, self.status, self.smallest)
        return energy

    def arguments(
        self,
        state: ParticleState,
        contacts: ContactList,
        rotation: np.ndarray,
        omega_inertial: np.ndarray,
    ) -> kernels.PairForceArguments:
        """The pair kernel's arguments for this state and list, by name (kept between calls
        while the list and the slots stay the same arrays: the state's arrays change in
        place, and building the tuple would cost a small system several microseconds)."""
        kept = self._arguments
        if (
            kept is not None
            and kept.pairs is contacts.pairs
            and kept.tau1 is contacts.tau1
            and kept.overlap is self.overlap
            and kept.position is state.position
            and kept.omega_in is omega_inertial
            and (kept.rotation is None or kept.rotation is rotation)
        ):
            return kept
        sim = self.sim
        self._arguments = kernels.PairForceArguments(
            pairs=contacts.pairs,
            start_i=contacts.start_i,
            slot_j=contacts.slot_j,
            position=state.position,
            rotation=None if self.spheres_only else rotation,
            velocity=state.velocity,
            omega_in=omega_inertial,
            semi_axes=state.semi_axes,
            inverse_semi_axes=self.inverse_semi_axes,
            bounding=self.bounding,
            is_sphere=self.is_sphere,
            inverse_smallest=self.inverse_smallest,
            pair_mass=self.pair_mass,
            material=state.material,
            law=self.law,
            box_length=self.box,
            periodic=sim.periodic,
            dt=sim.dt,
            model=sim.friction_model,
            tau1=contacts.tau1,
            tau2=contacts.tau2,
            history=contacts.history,
            second_force=self.second_force,
            second_torque=self.second_torque,
            overlap=self.overlap,
            status=self.status,
            first_force=self.first_force,
            first_torque=self.first_torque,
            chunk=self.chunk,
        )
        return self._arguments

    def raise_wall_penetration(self, state: ParticleState) -> None:
        """Raise SimulationDiverged for the particle deepest in a wall, relative to its
        smallest semi-axis (called when that ratio exceeds MAX_OVERLAP_FRACTION)."""
        sim = self.sim
        depth = np.max(
            [
                wall_penetration(state.semi_axes, state.quaternion, state.position, point, normal)
                for point, normal in zip(sim.wall_point, sim.wall_normal)
            ],
            axis=0,
        )
        i = int(np.argmax(depth / self.smallest))
        raise _diverged(
            state,
            sim,
            f"{sim.labels[i]} penetrates a wall by {depth[i]:.3g} m, "
            f"more than {MAX_OVERLAP_FRACTION:g} of its smallest semi-axis",
        )


def reduced_masses(pairs: np.ndarray, mass: np.ndarray, inverse_mass: np.ndarray) -> np.ndarray:
    """(P,) m* = 1 / (1/m_i + 1/m_j) of each pair (kg), once per list rather than per step: a
    fixed or driven body (1/m = 0) gives the other's mass; two of them, whose force is never
    applied, their plain m_i m_j / (m_i + m_j)."""
    i, j = pairs[:, 0], pairs[:, 1]
    total = inverse_mass[i] + inverse_mass[j]
    plain = mass[i] * mass[j] / (mass[i] + mass[j])
    return np.where(total > 0.0, 1.0 / np.where(total > 0.0, total, 1.0), plain)


def _check_pair_overlaps(
    state: ParticleState,
    sim: Simulation,
    pairs: np.ndarray,
    overlap: np.ndarray,
    status: np.ndarray,
    smallest: np.ndarray,
) -> None:
    if count := int((status == PATHOLOGICAL).sum()):
        i, j = pairs[int(np.argmax(status == PATHOLOGICAL))]
        raise _diverged(
            state,
            sim,
            f"{sim.labels[i]} and {sim.labels[j]} overlap so deeply "
            f"that a centre lies inside the other body ({count} such pair(s))",
        )
    limit = MAX_OVERLAP_FRACTION * np.minimum(smallest[pairs[:, 0]], smallest[pairs[:, 1]])
    if (overlap > limit).any():
        p = int(np.argmax(overlap / limit))
        i, j = pairs[p]
        raise _diverged(
            state,
            sim,
            f"{sim.labels[i]} and {sim.labels[j]} overlap by "
            f"{overlap[p]:.3g} m, more than {MAX_OVERLAP_FRACTION:g} of the "
            "smaller semi-axis",
        )
