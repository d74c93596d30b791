"""Near corrections: the accurate interaction of close target-patch pairs (docs/physics.md
section 5.4).

The sums give every patch's field through the 3-point rule, which is accurate to a fraction
of a per cent once the target is a few patch sizes away; closer, the patch is integrated by
adaptive subdivision (kernels/near_field.py) and the difference from the 3-point value is
kept here, per unit density, for every pair (target i, patch j) with |r_i - r_j| <
NEAR_FACTOR h_j and i != j: across bodies always, within a body when that body is refined
(an unrefined body's own near pairs are in its shape block, bem/solve.py). Targets are the
patches, then the point charges (for the force pass). Applying a correction is a sparse
product in a fixed order: the same bits for any thread count.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from edem_cli.bem.backends import columns
from edem_cli.bem.layout import Patches, near_pairs
from edem_cli.kernels.coulomb import three_point_values
from edem_cli.kernels.near_field import patch_integrals

NEAR_FACTOR = 2.0
"""Pairs closer than this many patch sizes (of the source patch) are integrated accurately."""


@dataclass(frozen=True)
class NearCorrections:
    """target (K,) index into the targets (patches, then point charges), source (K,) patch
    index, own (K,) whether both are on one body; per unit density of the source patch:
    normal (K,) the correction of n_i . E for patch targets (0 for point charges), field
    (K, 3) of E (kernel units, dimensionless) and potential (K,) of phi (m)."""

    target: np.ndarray
    source: np.ndarray
    own: np.ndarray
    normal: np.ndarray
    field: np.ndarray
    potential: np.ndarray

    def normal_field(self, sigma: np.ndarray, count: int) -> np.ndarray:
        """(count,) the corrections to n_i . E at the patch targets for densities sigma (M,)."""
        return np.bincount(self.target, weights=self.normal * sigma[self.source], minlength=count)

    def field_potential(self, sigma: np.ndarray, count: int, own: bool = False):
        """Corrections to the field (count, 3) and potential (count,) at every target, from
        the other bodies' patches (own False: the force pass's E_other) or from the target's
        own body's (own True)."""
        weight = np.where(self.own == own, sigma[self.source], 0.0)
        field = np.column_stack(
            [
                np.bincount(self.target, weights=self.field[:, k] * weight, minlength=count)
                for k in range(3)
            ]
        )
        potential = np.bincount(self.target, weights=self.potential * weight, minlength=count)
        return field, potential


def near_corrections(
    patches: Patches,
    rotation: np.ndarray,
    centre: np.ndarray,
    scale: np.ndarray,
    inverse_square_semi: np.ndarray,
    point_position: np.ndarray,
) -> NearCorrections:
    """The corrections of one patch set: rotation (B, 3, 3), centre (B, 3) m and scale (B,) m
    of the meshed bodies, inverse_square_semi (B, 3) of their normalised shapes, point charges
    at point_position (K, 3) m."""
    m = patches.count
    targets = np.vstack((patches.position, point_position))
    pairs = near_pairs(targets, patches.position, NEAR_FACTOR * patches.size)
    i, j = pairs[:, 0], pairs[:, 1]
    target_body = np.concatenate((patches.body, -1 - np.arange(point_position.shape[0])))
    same = target_body[i] == patches.body[j]
    keep = (i != j) & (~same | patches.refined[patches.body[j]])
    pairs, i, j = pairs[keep], i[keep], j[keep]
    c = patches.body[j]
    local = np.einsum("kij,kj->ki", rotation[c], targets[i] - centre[c]) / scale[c][:, None]
    exact = np.empty((pairs.shape[0], 5))
    patch_integrals(
        np.ascontiguousarray(local),
        np.ascontiguousarray(patches.frame.corners[j]),
        np.ascontiguousarray(inverse_square_semi[c]),
        exact,
    )
    fit = patches.frame.area[j] / exact[:, 4]  # the pieces' area to the patch's own
    field = np.einsum("kji,kj->ki", rotation[c], exact[:, :3]) * fit[:, None]
    potential = exact[:, 3] * fit * scale[c]
    rule = np.empty((pairs.shape[0], 4))
    three_point_values(
        *columns(targets),
        *columns(patches.source),
        np.repeat(patches.area / 3.0, 3),
        pairs,
        rule,
    )
    field -= rule[:, :3]
    potential -= rule[:, 3]
    normal = np.zeros(pairs.shape[0])
    on_patch = i < m
    normal[on_patch] = np.einsum("ki,ki->k", patches.normal[i[on_patch]], field[on_patch])
    return NearCorrections(i, j, same[keep], normal, field, potential)
