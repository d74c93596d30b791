"""The preconditioner's second step: the close patch pairs across bodies, solved sparse.

Touching and nearly touching bodies face each other across gaps far smaller than their
patches (bem/contact_gap.py), and there the operator couples a patch to the patches opposite
about as strongly as to itself: the field at the centre of a patch from a uniform density on
the facing surface, at a distance small against its size, is nearly sigma/2 (a sheet), where
the diagonal is kbar. The block-Jacobi step (bem/solve.py) leaves that coupling out, and
GMRES pays for it with iterations. This step takes it in: with

    S = D + dkappa N_x,

D the operator's diagonal (kbar_i + dkappa_i s_i) and N_x the normal field at patch i per
unit density of patch j for every close pair across bodies (the operator corrections' pairs,
|r_i - r_j| < NEAR_FACTOR h_j: 3-point value plus correction, so the accurate integral), and

    A_hat z = S z + dkappa P (Nself - diag Nself) R z,

the cheap model of the operator (R the area-weighted restriction to the coarse parents, P the
prolongation, Nself the shape blocks), the preconditioner applied to a residual r is

    z0 = B r (block Jacobi),    z = z0 + S^-1 (r - A_hat z0),

a multiplicative two-step method: exact for an unrefined body alone (z0 is already its
solution and r - A_hat z0 = 0), and on the settled 8-body pile 7 GMRES iterations instead of
11 to the same tolerance. S has a few entries per row, and only the patches that face another
body have any besides the diagonal; as S holds no pair within a body, those patches fall
into one small connected block per contact zone. The blocks are factorised (SuperLU) once per
solve, in batches of about BATCH_ROWS rows with a look at the stop request between batches
(the settled 64-body pile: 5.8 million entries, 268,000 facing patches, 4.1 s in six batches
of half a second); the other patches are divided by their diagonal.
"""

from __future__ import annotations

import itertools

import numpy as np
import scipy.sparse as sparse
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import splu

from edem_cli.bem.backends import columns
from edem_cli.kernels.coulomb import three_point_values
from edem_cli.stop import never

BATCH_ROWS = 50_000
"""Rows of S factorised per SuperLU call (whole contact zones: a batch may run over)."""


class NearSmoother:
    """S^-1 and A_hat of the module docstring for one patch set; `corrections` the operator
    corrections (bem/near.py), `diagonal` (M,) the operator's diagonal and `coarse_product`
    a function z_c (C,) -> (Nself - diag Nself) z_c on every coarse patch of the groups;
    check: stop.py."""

    def __init__(self, patches, corrections, diagonal, restrict, coarse_product, check=never):
        self.patches = patches
        self.restrict = restrict
        self.coarse_product = coarse_product
        i, j = corrections.target, corrections.source
        across = patches.body[i] != patches.body[j]
        i, j = i[across], j[across]
        rule = np.empty((i.size, 4))
        three_point_values(
            *columns(patches.position),
            *columns(patches.source),
            np.repeat(patches.area / 3.0, 3),
            np.column_stack((i, j)),
            rule,
        )
        normal = np.einsum("kd,kd->k", patches.normal[i], rule[:, :3])
        coupling = patches.dkappa[i] * (normal + corrections.normal[across])
        count = patches.count
        self.diagonal = diagonal
        self.matrix = (
            sparse.coo_matrix((coupling, (i, j)), shape=(count, count)) + sparse.diags(diagonal)
        ).tocsr()
        self.batches = self._factorise(np.unique(np.concatenate((i, j))), check)
        """(rows, SuperLU factors of S[rows][:, rows]) per batch of contact zones."""

    def _factorise(self, facing: np.ndarray, check) -> list:
        """Factors of S restricted to the patches `facing` another body, one batch of whole
        connected blocks (contact zones) at a time."""
        if not facing.size:
            return []
        zones, zone = connected_components(
            self.matrix[facing][:, facing], directed=False, return_labels=True
        )
        rows = facing[np.argsort(zone, kind="stable")]
        ends = np.cumsum(np.bincount(zone, minlength=zones))
        cuts = np.unique(np.searchsorted(ends, np.arange(BATCH_ROWS, ends[-1], BATCH_ROWS)))
        bounds = np.concatenate(([0], ends[cuts[cuts < zones - 1]], [ends[-1]]))
        batches = []
        for lo, hi in itertools.pairwise(bounds):
            check()
            part = rows[lo:hi]
            batches.append((part, splu(self.matrix[part][:, part].tocsc())))
        return batches

    def solve(self, values: np.ndarray) -> np.ndarray:
        """S^-1 values."""
        out = values / self.diagonal
        for rows, factors in self.batches:
            out[rows] = factors.solve(values[rows])
        return out

    def model_product(self, z: np.ndarray) -> np.ndarray:
        """A_hat z (module docstring)."""
        coupled = self.coarse_product(self.restrict(z))[self.patches.parent]
        return self.matrix @ z + self.patches.dkappa * coupled

    def smooth(self, residual: np.ndarray, z0: np.ndarray) -> np.ndarray:
        """z0 + S^-1 (residual - A_hat z0)."""
        return z0 + self.solve(residual - self.model_product(z0))
