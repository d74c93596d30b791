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
11 to the same tolerance. S has a few entries per row (only the patches that face another body
have any) and its sparse LU factors (SuperLU) are computed once per solve.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sparse
from scipy.sparse.linalg import splu

from edem_cli.bem.backends import columns
from edem_cli.kernels.coulomb import three_point_values


class NearSmoother:
    """S^-1 and A_hat of the module docstring for one patch set; `corrections` the operator
    corrections (bem/near.py), `diagonal` (M,) the operator's diagonal and `coarse_product`
    a function z_c (C,) -> (Nself - diag Nself) z_c on every coarse patch of the groups."""

    def __init__(self, patches, corrections, diagonal: np.ndarray, restrict, coarse_product):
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
        self.matrix = (
            sparse.coo_matrix((coupling, (i, j)), shape=(count, count)) + sparse.diags(diagonal)
        ).tocsc()
        self.factors = splu(self.matrix)

    def model_product(self, z: np.ndarray) -> np.ndarray:
        """A_hat z (module docstring)."""
        coupled = self.coarse_product(self.restrict(z))[self.patches.parent]
        return self.matrix @ z + self.patches.dkappa * coupled

    def smooth(self, residual: np.ndarray, z0: np.ndarray) -> np.ndarray:
        """z0 + S^-1 (residual - A_hat z0)."""
        return z0 + self.factors.solve(residual - self.model_product(z0))
