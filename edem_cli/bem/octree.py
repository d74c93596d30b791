"""The `octree` backend: the operator's and the force pass's sums by one fast multipole method
over every patch of every body (bem/fmm.py).

A product of the boundary-element operator needs, at each patch, the normal field of the
3-point sources of all other patches, of its own body and of the others alike
(bem/solve.py, SolvePlan.apply); the octree takes them in one pass whose cost grows linearly
with the patch count however the patches crowd near contacts. The tree is built once per patch
set and kept by the solve plan for the products of its solve. The force pass sums at the
3-point sources themselves, all charges but those of the source's own patch (bem/forces.py).
The energy's own-body term (the potential of a body's own free charge at its sources) takes one
tree per charged body. Point charges and external fields are summed directly (field_at).
"""

from __future__ import annotations

import itertools

import numpy as np

from edem_cli.bem.backends import DirectBackend
from edem_cli.bem.fmm import FmmTree, order_for
from edem_cli.bem.layout import Patches


class OctreeBackend(DirectBackend):
    sums_own_bodies = True

    def __init__(self, tolerance: float = 1e-4):
        super().__init__()
        self.order = order_for(tolerance)
        """Expansion order of the sums (bem/fmm.py)."""

    def operator_tree(self, patches: Patches) -> FmmTree:
        """The tree of a patch set for its operator products (the solve plan keeps it)."""
        own = np.arange(3 * patches.count, dtype=np.int64).reshape(-1, 3)
        return FmmTree(patches.source, patches.position, own, order=self.order, check=self.check)

    def all_normal_field(self, tree: FmmTree, normal: np.ndarray, charge: np.ndarray):
        """(M,) n_i . field at each patch of every source (S,) but its own patch's three."""
        field, _ = tree.sums(charge)
        return np.einsum("ij,ij->i", normal, field)

    def all_field_potential(self, points: np.ndarray, charge: np.ndarray, own: np.ndarray):
        """Field (S, 3) and potential (S,) at each of the points (S, 3) of the charges at all
        of them but its own, own[i] (S, k) (-1: none): the force pass (bem/forces.py)."""
        tree = FmmTree(points, points, own, order=self.order, check=self.check)
        return tree.sums(charge)

    def own_body_potential(self, points: np.ndarray, body_start: np.ndarray, charge: np.ndarray):
        """(S,) the potential at each of the points (S, 3) of the charges (S,) at the points of
        its own body (points body_start[b] to body_start[b + 1]) but its own patch's three:
        one tree per body that holds any charge (the energy's own-body term, bem/forces.py)."""
        out = np.zeros(points.shape[0])
        for lo, hi in itertools.pairwise(body_start):
            if np.any(charge[lo:hi]):  # a handful of trees: each is a numba pass over a body
                own = np.arange(hi - lo, dtype=np.int64).reshape(-1, 3).repeat(3, axis=0)
                tree = FmmTree(
                    points[lo:hi], points[lo:hi], own, order=self.order, check=self.check
                )
                out[lo:hi] = tree.sums(charge[lo:hi])[1]
        return out
