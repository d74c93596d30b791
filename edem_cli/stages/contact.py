"""Contact stage: Hertz-damping-friction forces and torques of touching pairs and walls.

For each candidate pair of the detect stage's list, kernels.contact_pairs.pair_forces runs
the exact separation test, finds the contact points, normal, overlap and mean curvatures
(kernels.ellipsoid_pair) and the force law (kernels.hertz); gather sums them per particle in
list order. Walls are exact ellipsoid-plane contacts. A pathological overlap (a centre inside
the other body) or an overlap beyond MAX_OVERLAP_FRACTION of the smaller semi-axis stops
the run as diverged.
"""

from __future__ import annotations

import numpy as np

from edem_cli.build import Simulation
from edem_cli.errors import SimulationDiverged
from edem_cli.kernels import contact_pairs as kernels
from edem_cli.kernels.ellipsoid_pair import PATHOLOGICAL
from edem_cli.kernels.quaternion import to_inertial
from edem_cli.stages import PARALLEL_FROM
from edem_cli.stages.detect import ContactList
from edem_cli.state import ParticleState

MAX_OVERLAP_FRACTION = 0.3


def _diverged(state: ParticleState, sim: Simulation, what: str) -> SimulationDiverged:
    if sim.dt > sim.safe_dt:
        advice = (f"try a smaller time.dt (now {sim.dt:.3g} s; the safe estimate is "
                  f"{sim.safe_dt:.3g} s, and time.dt = \"auto\" uses it)")
    else:
        advice = (f"the time step ({sim.dt:.3g} s) is already within the safe estimate, so the "
                  "overlap is physical: the particles are too soft for Hertz contact at these "
                  "speeds; raise youngs_modulus, or set contact.impact_velocity to the real "
                  "impact speed so that dt = \"auto\" resolves it")
    return SimulationDiverged(f"the simulation diverged at step {state.step + 1}: {what}. The "
                              f"last checkpoint is kept; {advice}.", detail=what)


class ContactStage:
    """Contact forces for one system; holds the per-particle constants the kernels need."""

    def __init__(self, state: ParticleState, sim: Simulation):
        self.sim = sim
        self.bounding = state.semi_axes.max(axis=1)
        self.is_sphere = state.semi_axes.min(axis=1) == self.bounding
        self.smallest = state.semi_axes.min(axis=1)
        self.box = np.where(sim.periodic, sim.box_length, 1.0)
        self.parallel = state.count >= PARALLEL_FROM
        self.largest_overlap = 0.0
        """Deepest particle-particle overlap of the last evaluation (m)."""

    def apply(self, state: ParticleState, contacts: ContactList) -> float:
        """Set state.force_contact (N) and state.torque_contact (N m) for the current
        positions and velocities; update the contact history; return the elastic energy (J)."""
        sim = self.sim
        omega_in = to_inertial(state.quaternion, state.omega_body)
        pairs = contacts.pairs
        count = len(pairs)
        force = np.empty((count, 3))
        arm_i = np.empty((count, 3))
        arm_j = np.empty((count, 3))
        energy = np.empty(count)
        overlap = np.empty(count)
        status = np.empty(count, dtype=np.int64)
        pair_forces = (kernels.pair_forces_parallel if count >= PARALLEL_FROM
                       else kernels.pair_forces_serial)
        pair_forces(pairs, state.position, state.quaternion, state.velocity, omega_in,
                    state.semi_axes, self.bounding, self.is_sphere, state.mass, state.material,
                    sim.e_star, sim.g_star, self.box, sim.periodic, sim.damping, sim.friction,
                    sim.dt, sim.friction_model, contacts.tau1, contacts.tau2, contacts.history,
                    force, arm_i, arm_j, energy, overlap, status)
        gather = kernels.gather_parallel if self.parallel else kernels.gather_serial
        gather(contacts.start_i, contacts.order_i, contacts.start_j, contacts.order_j, force,
               arm_i, arm_j, state.force_contact, state.torque_contact)
        elastic = float(energy.sum())
        wall_depth = None
        if sim.wall_point.shape[0]:
            wall_energy = np.empty(state.count)
            wall_depth = np.empty(state.count)
            wall_forces = (kernels.wall_forces_parallel if self.parallel
                           else kernels.wall_forces_serial)
            wall_forces(state.position, state.quaternion, state.velocity, omega_in,
                        state.semi_axes, state.mass, state.material, sim.wall_point,
                        sim.wall_normal, sim.wall_material, sim.e_star, sim.g_star,
                        sim.damping, sim.friction, sim.dt, sim.friction_model,
                        contacts.wall_history, state.force_contact, state.torque_contact,
                        wall_energy, wall_depth)
            elastic += float(wall_energy.sum())
        self._check_overlaps(state, pairs, overlap, status, wall_depth)
        return elastic

    def _check_overlaps(self, state: ParticleState, pairs: np.ndarray, overlap: np.ndarray,
                        status: np.ndarray, wall_depth: np.ndarray | None) -> None:
        sim, smallest = self.sim, self.smallest
        self.largest_overlap = float(overlap.max()) if len(pairs) else 0.0
        quick_limit = MAX_OVERLAP_FRACTION * smallest.min()
        if len(pairs) and (status.min() < 0 or overlap.max() > quick_limit):
            _check_pair_overlaps(state, sim, pairs, overlap, status, smallest)
        if wall_depth is not None and wall_depth.max() > quick_limit:
            deep = wall_depth > MAX_OVERLAP_FRACTION * smallest
            if deep.any():
                i = int(np.argmax(wall_depth / smallest))
                raise _diverged(state, sim, f"{sim.labels[i]} penetrates a wall by "
                                f"{wall_depth[i]:.3g} m, more than {MAX_OVERLAP_FRACTION:g} of "
                                "its smallest semi-axis")


def _check_pair_overlaps(state: ParticleState, sim: Simulation, pairs: np.ndarray,
                         overlap: np.ndarray, status: np.ndarray, smallest: np.ndarray) -> None:
    if count := int((status == PATHOLOGICAL).sum()):
        i, j = pairs[int(np.argmax(status == PATHOLOGICAL))]
        raise _diverged(state, sim, f"{sim.labels[i]} and {sim.labels[j]} overlap so deeply "
                        f"that a centre lies inside the other body ({count} such pair(s))")
    limit = MAX_OVERLAP_FRACTION * np.minimum(smallest[pairs[:, 0]], smallest[pairs[:, 1]])
    if (overlap > limit).any():
        p = int(np.argmax(overlap / limit))
        i, j = pairs[p]
        raise _diverged(state, sim, f"{sim.labels[i]} and {sim.labels[j]} overlap by "
                        f"{overlap[p]:.3g} m, more than {MAX_OVERLAP_FRACTION:g} of the "
                        "smaller semi-axis")
