"""Near corrections: the accurate interaction of close patches (docs/physics.md section 5.4).

The sums give every patch's field through the 3-point rule, accurate to a fraction of a per
cent once the target is a few patch sizes away; closer, the patch is integrated by adaptive
subdivision (kernels/near_field.py), and the difference from the 3-point value is kept here,
per unit density of the source patch.

Operator (OperatorCorrections): the normal field at patch i's collocation point from patch j,
for every pair with |r_i - r_j| < NEAR_FACTOR h_j and i != j: across bodies always, within a
body when that body is refined (an unrefined body's own near pairs are in its shape block,
bem/solve.py).

Forces (PairCorrections): the force on a body is summed over its patches' 3-point sources,
pair by pair of point charges, so that action equals reaction exactly. For two close patches
i and j of different bodies the correction of the force on i is
(a_i/3) sum_q sigma_i sigma_j [E_j(x_iq) - E_j,3(x_iq)] (accurate minus 3-point field of j at
i's three points), and likewise on j; the pair takes the antisymmetric half of the two,
C_ij = (G_ij - G_ji)/2 sigma_i sigma_j, on i and -C_ij on j, both at the midpoint of the two
patches, so linear and angular momentum stay exact. A point charge k near patch j takes
q_k sigma_j [E_j - E_j,3](p_k) and the patch's body the opposite (a point charge's own field
is exact at the patch's points). The potential corrections at the 3-point targets serve the
energy. Applying corrections is a sparse product in a fixed order: the same bits for any
thread count.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from edem_cli.bem.backends import columns
from edem_cli.bem.layout import Patches, near_pairs
from edem_cli.kernels.coulomb import three_point_values
from edem_cli.kernels.near_field import patch_integrals
from edem_cli.stop import never

NEAR_FACTOR = 2.0
"""Pairs closer than this many patch sizes are integrated accurately: sizes of the source patch
for the operator, of either patch for the force pairs."""


@dataclass(frozen=True)
class Frames:
    """The meshed bodies' rotation (B, 3, 3), centre (B, 3) m, scale (B,) m and
    1/semi^2 (B, 3) of their normalised shapes: what maps a point into a patch's frame."""

    rotation: np.ndarray
    centre: np.ndarray
    scale: np.ndarray
    inverse_square_semi: np.ndarray


PAIR_CHUNK = 20_000
"""Near integrals per call: between calls the solve looks at the stop request."""


def accurate_integrals(local, corners, inverse_square_semi, check=never) -> np.ndarray:
    """(K, 5) kernels/near_field.patch_integrals of unit density over normalised patches with
    corners (K, 3, 3) at targets local (K, 3) in their frames (1/semi^2 (K, 3)), in chunks of
    PAIR_CHUNK, calling check() before each."""
    exact = np.empty((local.shape[0], 5))
    for lo in range(0, local.shape[0], PAIR_CHUNK):
        check()
        part = slice(lo, lo + PAIR_CHUNK)
        patch_integrals(
            np.ascontiguousarray(local[part]),
            np.ascontiguousarray(corners[part]),
            np.ascontiguousarray(inverse_square_semi[part]),
            exact[part],
        )
    return exact


def frame_differences(
    patches: Patches, inverse_square_semi: np.ndarray, local: np.ndarray, j: np.ndarray, check=never
):
    """Per pair (target k, patch j[k]): accurate minus 3-point field (K, 3) and potential (K,)
    of patch j's unit density at local[k] (K, 3), all in the normalised frame of j's body
    (kernel units, lengths in smallest semi-axes); inverse_square_semi (B, 3) of the bodies'
    normalised shapes."""
    frame = patches.frame
    exact = accurate_integrals(local, frame.corners[j], inverse_square_semi[patches.body[j]], check)
    fit = frame.area[j] / exact[:, 4]  # the pieces' area to the patch's own
    rule = np.empty((j.size, 4))
    three_point_values(
        *columns(local),
        *columns(frame.source.reshape(-1, 3)),
        np.repeat(frame.area / 3.0, 3),
        np.column_stack((np.arange(j.size), j)),
        rule,
    )
    return exact[:, :3] * fit[:, None] - rule[:, :3], exact[:, 3] * fit - rule[:, 3]


def _differences(
    patches: Patches, frames: Frames, targets: np.ndarray, pairs: np.ndarray, check=never
):
    """Per pair (target t, patch j): accurate minus 3-point field (K, 3) and potential (K,)
    at targets[t] of patch j's unit density (kernel units): frame_differences at the target
    taken into j's frame, and back."""
    t, j = pairs[:, 0], pairs[:, 1]
    c = patches.body[j]
    local = (
        np.einsum("kij,kj->ki", frames.rotation[c], targets[t] - frames.centre[c])
        / frames.scale[c][:, None]
    )
    field, potential = frame_differences(patches, frames.inverse_square_semi, local, j, check)
    return np.einsum("kji,kj->ki", frames.rotation[c], field), potential * frames.scale[c]


@dataclass(frozen=True)
class OperatorCorrections:
    """target (K,), source (K,) patch indices (32-bit below 2^31 patches); normal (K,) the
    correction of n_i . E at the target's collocation point per unit density of the source
    (dimensionless)."""

    target: np.ndarray
    source: np.ndarray
    normal: np.ndarray

    def normal_field(self, sigma: np.ndarray, count: int) -> np.ndarray:
        """(count,) the corrections to n_i . E at the patches for densities sigma (M,)."""
        return np.bincount(self.target, weights=self.normal * sigma[self.source], minlength=count)


def close_patch_pairs(patches: Patches) -> np.ndarray:
    """(K, 2) pairs (t, j) of patches with |r_t - r_j| < NEAR_FACTOR h_j, t == j included
    (bem/layout.py, near_pairs): what both kinds of corrections start from."""
    return near_pairs(patches.position, patches.position, NEAR_FACTOR * patches.size)


def operator_corrections(
    patches: Patches, frames: Frames, own_pairs, check=never, close=None
) -> OperatorCorrections:
    """The operator's near corrections (module docstring); check: stop.py; close: the
    patches' close_patch_pairs (computed when not given). Pairs within a body come from
    own_pairs (bem/own_pairs.py, OwnPairCache: in the body's normalised frame, kept from
    solve to solve)."""
    pairs = close_patch_pairs(patches) if close is None else close
    i, j = pairs[:, 0], pairs[:, 1]
    across = patches.body[i] != patches.body[j]
    keep = (i != j) & (across | patches.refined[patches.body[j]])
    pairs, across = pairs[keep], across[keep]
    normal = np.empty(pairs.shape[0])
    field, _ = _differences(patches, frames, patches.position, pairs[across], check)
    normal[across] = np.einsum("ki,ki->k", patches.normal[pairs[across, 0]], field)
    normal[~across] = own_pairs.normal_corrections(
        patches, frames.inverse_square_semi, pairs[~across], check
    )
    # 32-bit indices: the corrections are held through GMRES (50 million pairs on the 64-body
    # pile), and no index product is formed from them
    index = np.int32 if patches.count < 2**31 else np.int64
    return OperatorCorrections(pairs[:, 0].astype(index), pairs[:, 1].astype(index), normal)


@dataclass(frozen=True)
class PairCorrections:
    """Force corrections (module docstring). Patch pairs: first, second (P,) patch indices
    on different bodies, forward, backward (P, 3) = G_ij, G_ji (m^2: per unit density
    squared), midpoint (P, 3) m. Point pairs: point (Q,) point-charge index, patch (Q,),
    field (Q, 3) the field correction at the point per unit density of the patch. Energy:
    target (R,) index into the 3-point targets then the point charges, source (R,) patch,
    potential (R,) m, the potential correction per unit density."""

    first: np.ndarray
    second: np.ndarray
    forward: np.ndarray
    backward: np.ndarray
    midpoint: np.ndarray
    point: np.ndarray
    patch: np.ndarray
    field: np.ndarray
    target: np.ndarray
    source: np.ndarray
    potential: np.ndarray

    def potentials(self, sigma: np.ndarray, count: int) -> np.ndarray:
        """(count,) potential corrections (kernel units) at the 3-point targets and points."""
        return np.bincount(
            self.target, weights=self.potential * sigma[self.source], minlength=count
        )


def pair_corrections(
    patches: Patches, frames: Frames, point_position: np.ndarray, check=never, close=None
) -> PairCorrections:
    """The force and energy corrections of one patch set (module docstring); check: stop.py;
    close: the patches' close_patch_pairs (computed when not given)."""
    m = patches.count
    radius = NEAR_FACTOR * patches.size
    # unordered pairs of patches of different bodies closer than either one's near radius
    both = close_patch_pairs(patches) if close is None else close  # (t, j): |.| < r_j
    both = both[(patches.body[both[:, 0]] != patches.body[both[:, 1]])]
    unordered = np.unique(np.sort(both, axis=1), axis=0).reshape(-1, 2)
    i, j = unordered[:, 0], unordered[:, 1]
    # fields at each patch's three points from the other patch, both ways
    gauss = np.arange(3)
    forward_pairs = np.column_stack((3 * np.repeat(i, 3) + np.tile(gauss, i.size), np.repeat(j, 3)))
    backward_pairs = np.column_stack(
        (3 * np.repeat(j, 3) + np.tile(gauss, j.size), np.repeat(i, 3))
    )
    forward_field, forward_potential = _differences(
        patches, frames, patches.source, forward_pairs, check
    )
    backward_field, backward_potential = _differences(
        patches, frames, patches.source, backward_pairs, check
    )
    forward = (forward_field.reshape(-1, 3, 3).sum(axis=1)) * (patches.area[i] / 3.0)[:, None]
    backward = (backward_field.reshape(-1, 3, 3).sum(axis=1)) * (patches.area[j] / 3.0)[:, None]
    midpoint = 0.5 * (patches.position[i] + patches.position[j])
    # point charges near patches
    point_pairs = near_pairs(point_position, patches.position, radius)
    point_field, point_potential = _differences(patches, frames, point_position, point_pairs, check)
    target = np.concatenate((forward_pairs[:, 0], backward_pairs[:, 0], 3 * m + point_pairs[:, 0]))
    source = np.concatenate((forward_pairs[:, 1], backward_pairs[:, 1], point_pairs[:, 1]))
    potential = np.concatenate((forward_potential, backward_potential, point_potential))
    return PairCorrections(
        i, j, forward, backward, midpoint, point_pairs[:, 0], point_pairs[:, 1], point_field,
        target, source, potential,
    )  # fmt: skip
