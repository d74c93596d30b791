"""Detect stage: the broad phase, a Verlet list of bounding-sphere pairs with persistent
contact history.

The list holds every pair whose bounding spheres (radius = largest semi-axis) come within
`skin` of each other, found by the cell list of kernels.cells (linear in N), less the pairs
with an ellipsoid that are at least `skin` apart along their centre line
(kernels.candidates). It is rebuilt only when some particle's motion bound (displacement
plus, for an ellipsoid, the chord its rotation sweeps) exceeds skin/2 since the last build,
so any pair that can touch is in it. Pairs are sorted by (i, j); a rebuild carries each
surviving pair's history (level-surface parameters tau1, tau2 for warm starts, tangential
spring xi) over by a merge of the two sorted lists (kernels.pair_list). The exact
separation test and the contact geometry run per pair in the contact stage's kernel, which
shares one root solve between them (kernels.ellipsoid_pair).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from edem_cli.kernels.candidates import max_motion_squared, within_skin_along_centre_line
from edem_cli.kernels.cells import sphere_pairs
from edem_cli.kernels.hertz import HISTORY
from edem_cli.kernels.pair_list import carried_over, csr_views
from edem_cli.simulation import Simulation
from edem_cli.stages import PARALLEL_FROM
from edem_cli.state import ParticleState

SKIN_FRACTION = 0.1
"""Verlet skin as a fraction of the largest bounding radius."""


@dataclass
class ContactList:
    """Candidate pairs and the contact history that persists between steps.

    pairs (P, 2) int64, i < j, sorted; tau1, tau2 (P,) warm starts; history (P, HISTORY) and
    wall_history (N, W, HISTORY) (kernels/hertz.py); reference (N, 3) m and
    reference_quaternion (N, 4): positions and orientations at the last rebuild.
    CSR views (start_i; start_j, order_j) list each particle's pairs as first member (the
    list is sorted by it) and as second member, in list order; slot_j[p] is pair p's place
    in the second-member order."""

    pairs: np.ndarray
    tau1: np.ndarray
    tau2: np.ndarray
    history: np.ndarray
    wall_history: np.ndarray
    reference: np.ndarray
    reference_quaternion: np.ndarray
    largest_bounding: float
    rebuilds: int = 0

    @classmethod
    def empty(cls, state: ParticleState, walls: int) -> ContactList:
        particles = state.count
        contacts = cls(
            pairs=np.empty((0, 2), np.int64),
            tau1=np.empty(0),
            tau2=np.empty(0),
            history=np.empty((0, HISTORY)),
            wall_history=np.zeros((particles, walls, HISTORY)),
            reference=np.full((particles, 3), np.nan),
            reference_quaternion=np.full((particles, 4), np.nan),
            largest_bounding=float(state.semi_axes.max()),
        )
        contacts.index()
        return contacts

    def index(self) -> None:
        """Build the CSR views of the pair list."""
        self.start_i, self.order_j, self.start_j, self.slot_j = csr_views(
            self.pairs, self.reference.shape[0]
        )

    def arrays(self) -> dict[str, np.ndarray]:
        """What a checkpoint must hold to continue bit for bit."""
        return {
            "pairs": self.pairs,
            "tau1": self.tau1,
            "tau2": self.tau2,
            "history": self.history,
            "wall_history": self.wall_history,
            "reference": self.reference,
            "reference_quaternion": self.reference_quaternion,
            "rebuilds": np.array(self.rebuilds, dtype=np.int64),
        }

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], state: ParticleState) -> ContactList:
        arrays = dict(arrays)
        rebuilds = int(arrays.pop("rebuilds"))
        if "reference_quaternion" not in arrays:
            # A checkpoint of an edem before the tightened list: rebuild at the next step.
            arrays["reference"] = np.full_like(arrays["reference"], np.nan)
            arrays["reference_quaternion"] = np.full((state.count, 4), np.nan)
        if arrays["history"].shape[-1] != HISTORY:
            # A checkpoint of an earlier edem with another history layout (a spring
            # displacement alone, or with the contact radius): the contacts start again.
            arrays["history"] = np.zeros((arrays["history"].shape[0], HISTORY))
            arrays["wall_history"] = np.zeros((*arrays["wall_history"].shape[:2], HISTORY))
        contacts = cls(**arrays, rebuilds=rebuilds, largest_bounding=float(state.semi_axes.max()))
        contacts.index()
        return contacts


def _wrap_periodic(state: ParticleState, sim: Simulation) -> None:
    if sim.periodic.any():
        axes = sim.periodic
        shifted = state.position[:, axes] - sim.box_min[axes]
        state.position[:, axes] = sim.box_min[axes] + np.mod(shifted, sim.box_length[axes])


def _rebuild(state: ParticleState, sim: Simulation, contacts: ContactList) -> None:
    _wrap_periodic(state, sim)
    bounding = state.semi_axes.max(axis=1)
    skin = SKIN_FRACTION * contacts.largest_bounding
    box = np.where(sim.periodic, sim.box_length, 1.0)
    pairs = sphere_pairs(
        state.position,
        bounding,
        skin,
        sim.box_min,
        box,
        sim.periodic,
        parallel=state.count >= PARALLEL_FROM,
    )
    is_sphere = sphere_mask(state.semi_axes)
    if not is_sphere.all():
        pairs = pairs[
            within_skin_along_centre_line(
                pairs,
                state.position,
                state.quaternion,
                state.semi_axes,
                is_sphere,
                skin,
                box,
                sim.periodic,
            )
        ]
    # Both lists are sorted by (i, j): sphere_pairs sorts, and the filter keeps the order.
    contacts.tau1, contacts.tau2, contacts.history = carried_over(
        pairs, contacts.pairs, contacts.tau1, contacts.tau2, contacts.history
    )
    contacts.pairs = pairs
    contacts.reference = state.position.copy()
    contacts.reference_quaternion = state.quaternion.copy()
    contacts.rebuilds += 1
    contacts.index()


def sphere_mask(semi_axes: np.ndarray) -> np.ndarray:
    """Per particle, whether its three semi-axes (N, 3) are equal."""
    return semi_axes.min(axis=1) == semi_axes.max(axis=1)


def rotation_reach(semi_axes: np.ndarray) -> np.ndarray:
    """Per particle, 2 a_max (m), the factor of the rotation chord in the motion bound
    (kernels.candidates); 0 for a sphere, which keeps its shape when it turns."""
    return np.where(sphere_mask(semi_axes), 0.0, 2.0 * semi_axes.max(axis=1))


def detect(
    state: ParticleState,
    sim: Simulation,
    contacts: ContactList,
    motion_squared: float | None = None,
) -> ContactList:
    """Bring the candidate list up to date with the current positions and orientations (in
    place). motion_squared: the largest squared motion bound (m^2) since the last build, if
    the caller has it (the stepper's particle pass computes it during the drift)."""
    skin = SKIN_FRACTION * contacts.largest_bounding
    if motion_squared is None:
        box = np.where(sim.periodic, sim.box_length, 1.0)
        motion_squared = max_motion_squared(
            state.position,
            state.quaternion,
            contacts.reference,
            contacts.reference_quaternion,
            rotation_reach(state.semi_axes),
            box,
            sim.periodic,
        )
    if not motion_squared <= (0.5 * skin) ** 2:
        _rebuild(state, sim, contacts)
    return contacts
