"""Detect stage: which pairs of bodies (and bodies and walls) touch.

Contact mechanics lands with the contact-mechanics issue: until then no pair interacts, and
the stage reports an empty contact list of the shape the contact stage consumes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from edem_cli.build import Simulation
from edem_cli.state import ParticleState


@dataclass
class ContactList:
    """Touching pairs: particle_pairs (P, 2) with i < j, wall_pairs (Q, 2) as (particle, wall)."""

    particle_pairs: np.ndarray = field(default_factory=lambda: np.empty((0, 2), np.int64))
    wall_pairs: np.ndarray = field(default_factory=lambda: np.empty((0, 2), np.int64))


def detect(state: ParticleState, sim: Simulation) -> ContactList:
    """Contact list at the current positions (empty: no contact model yet)."""
    return ContactList()
