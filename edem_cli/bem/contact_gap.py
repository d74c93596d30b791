"""Touching and overlapping bodies, as the induced-charge solve sees them (docs/physics.md
section 5.9).

The Hertz overlap of two bodies in contact is a device of the contact law; real surfaces meet
at asperities, and the electrostatic attraction of two dielectric bodies stays finite as
their gap closes. edem gives every pair of bodies an electrostatic gap of at least

    g_min = contact_gap * min(s_b, s_c)

(s the smallest semi-axis; contact_gap = [electrostatics] contact_gap, 1e-3 by default):
before a solve, every pair closer than that (overlapping pairs included) is moved apart along
its common normal (kernels/pair_gap.py), each body by half the shortfall, in Jacobi sweeps
over the close pairs until no pair is short by more than 1e-6 g_min. A pair at or beyond
g_min is left where it is, so the forces are continuous in the positions: they follow the
true geometry above g_min and are those of bodies g_min apart below it (at contact and
under any Hertz overlap). The moves are at most the overlap plus g_min; forces and torques
act on the bodies where they really are. Point charges are spheres of their own radius.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from edem_cli.kernels.pair_gap import pair_gaps
from edem_cli.kernels.quaternion import rotation_matrices

SWEEPS = 100
SLACK = 1e-6
"""A pair is settled when its gap is at least (1 - SLACK) g_min."""


def separated_positions(
    position: np.ndarray,
    quaternion: np.ndarray,
    semi_axes: np.ndarray,
    radius: np.ndarray,
    contact_gap: float,
) -> np.ndarray:
    """Centres (N, 3) m of the N bodies (quaternions (N, 4), semi-axes (N, 3) m, bounding
    radii (N,) m) moved apart so that every pair is at least g_min apart (module docstring);
    the input itself when no pair is closer."""
    count = position.shape[0]
    if count < 2 or contact_gap <= 0.0:
        return position
    smallest = semi_axes.min(axis=1)
    pairs = cKDTree(position).query_pairs(
        2.0 * radius.max() + contact_gap * smallest.max(), output_type="ndarray"
    )
    if pairs.size == 0:
        return position
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    reach = np.linalg.norm(position[pairs[:, 1]] - position[pairs[:, 0]], axis=1)
    minimum = contact_gap * np.minimum(smallest[pairs[:, 0]], smallest[pairs[:, 1]])
    pairs = pairs[reach < radius[pairs[:, 0]] + radius[pairs[:, 1]] + minimum]
    if pairs.size == 0:
        return position
    minimum = contact_gap * np.minimum(smallest[pairs[:, 0]], smallest[pairs[:, 1]])
    rows = rotation_matrices(quaternion).reshape(-1, 9)
    moved = position.copy()
    for _ in range(SWEEPS):
        gap, normal = pair_gaps(pairs, moved, rows, semi_axes)
        short = minimum - gap
        if not (short > SLACK * minimum).any():
            break
        push = np.where(short > 0.0, 0.5 * short, 0.0)[:, None] * normal
        shift = np.zeros_like(moved)
        np.add.at(shift, pairs[:, 0], -push)
        np.add.at(shift, pairs[:, 1], push)
        moved += shift
    return moved
