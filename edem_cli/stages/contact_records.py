"""The contacts of the last force evaluation as records, for the trajectory's frames/contacts
(`[output] contacts = true`): particle pairs first, in pair-list order (sorted by i, then
j), then particle-wall contacts, particle-major. kernels/contact_records.py computes them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from edem_cli.kernels import contact_records as kernels
from edem_cli.kernels.ellipsoid_pair import OVERLAPPING
from edem_cli.kernels.step import WALL_FORCES


@dataclass
class ContactRecords:
    """K contacts. particles (K, 2) int64: i, j (j = -1 for a wall); wall (K,) int64: the
    wall's index in [[wall]] order, -1 for a particle pair; point (K, 3) m; normal (K, 3),
    unit, from i to j or into the wall; overlap (K,) m; force_normal (K,) N, >= 0;
    force_tangential (K, 3) N, on i; sliding (K,) bool, F_t at the Coulomb limit. The force
    on i is -force_normal normal + force_tangential; on j its opposite."""

    particles: np.ndarray
    wall: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    overlap: np.ndarray
    force_normal: np.ndarray
    force_tangential: np.ndarray
    sliding: np.ndarray

    @property
    def count(self) -> int:
        return len(self.wall)


def contact_records(stepper) -> ContactRecords:
    """The records of the stepper's last force evaluation (its state's positions); the case
    must have [output] contacts if it has walls (stages/integrate.py keeps each wall's force
    only then)."""
    state, sim, stage = stepper.state, stepper.sim, stepper.contact
    contacts, rotation = stepper.contacts, stepper.particles.rotation
    touching = np.flatnonzero(stage.status == OVERLAPPING)
    on_walls = (
        kernels.wall_contacts(
            state.position, rotation, state.semi_axes, sim.wall_point, sim.wall_normal
        )
        if len(sim.wall_point)
        else np.empty((0, 2), np.int64)
    )
    pairs, total = len(touching), len(touching) + len(on_walls)
    records = ContactRecords(
        particles=np.concatenate(
            [
                contacts.pairs[touching],
                np.column_stack([on_walls[:, 0], np.full(len(on_walls), -1)]),
            ]
        ).astype(np.int64),
        wall=np.concatenate([np.full(pairs, -1), on_walls[:, 1]]).astype(np.int64),
        point=np.empty((total, 3)),
        normal=np.empty((total, 3)),
        overlap=np.empty(total),
        force_normal=np.empty(total),
        force_tangential=np.empty((total, 3)),
        sliding=np.empty(total, dtype=np.bool_),
    )
    outputs = (records.point, records.normal, records.overlap, records.force_normal,
               records.force_tangential, records.sliding)  # fmt: skip
    if pairs:
        kernels.pair_records(
            touching, contacts.pairs, contacts.slot_j, stage.second_force, stage.overlap,
            state.position, rotation, state.semi_axes, stage.inverse_semi_axes, stage.bounding,
            stage.is_sphere, contacts.tau1, contacts.tau2, stage.box, sim.periodic,
            state.material, sim.friction, tuple(o[:pairs] for o in outputs),
        )  # fmt: skip
    if len(on_walls):
        if stepper.particles.wall_load.shape[1] == WALL_FORCES:
            raise RuntimeError("wall contact records need [output] contacts (the per-wall forces)")
        kernels.wall_records(
            on_walls, WALL_FORCES, stepper.particles.wall_load, state.position, rotation,
            state.semi_axes, sim.wall_point, sim.wall_normal, sim.wall_material,
            state.material, sim.friction, pairs, outputs,
        )  # fmt: skip
    return records
