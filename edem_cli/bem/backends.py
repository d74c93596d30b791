"""Coulomb sums behind one interface (bem/registry.py, Backend): `direct` (numba, exact,
O(T S)) and `fmm` (fmm3dpy, the Flatiron FMM3D Laplace kernel at a chosen precision, O(T + S));
`proxy` (bem/proxy.py) builds on the direct sums.

All sums are in kernel units (field q (r - s)/(4 pi |r - s|^3), potential q/(4 pi |r - s|);
divide by eps0 kappa_m for SI) and leave out the target's own body: the caller adds each
body's own part (its block, or its own sums with the near corrections). Targets (T, 3) name
their body in target_body (T,); sources (S, 3) are stored body by body, start (B + 1,)
(kernels/coulomb.py).
"""

from __future__ import annotations

import numpy as np

from edem_cli.kernels import coulomb
from edem_cli.stop import never

CHUNK = 4096
"""Targets per call of a large sum: between calls the solve looks at the stop request."""


def chunks(count: int, check=never):
    """Slices of CHUNK targets covering range(count), calling check() before each."""
    for lo in range(0, count, CHUNK):
        check()
        yield slice(lo, min(count, lo + CHUNK))


def columns(points: np.ndarray):
    """x, y, z of points (M, 3) as contiguous arrays."""
    return tuple(np.ascontiguousarray(points[:, k]) for k in range(3))


def no_own_patch(count: int) -> np.ndarray:
    """own_patch for targets that own no patch's sources (nothing is skipped)."""
    return np.full(count, -1, dtype=np.int64)


def own_body_field_potential(targets, target_body, own_patch, sources, charge, start, check=never):
    """Field (T, 3) and potential (T,) at each target from its own body's sources, less those
    of its own patch own_patch[i] (>= 0) or none (-1)."""
    field, potential = np.empty((targets.shape[0], 3)), np.empty(targets.shape[0])
    source_columns, charge = columns(sources), np.ascontiguousarray(charge)
    for part in chunks(targets.shape[0], check):
        coulomb.field_and_potential(
            *columns(targets[part]), target_body[part], *source_columns, charge, start, True,
            own_patch[part], field[part], potential[part],
        )  # fmt: skip
    return field, potential


class DirectBackend:
    """Exact pairwise sums, parallel over targets (deterministic for any thread count)."""

    check = staticmethod(never)
    """The stop request's check (stop.py), called between chunks of targets."""

    def normal_field(self, targets, normal, target_body, sources, charge, start) -> np.ndarray:
        """(T,) n_i . sum over other bodies' sources q_j (t_i - s_j)/(4 pi |t_i - s_j|^3)."""
        count = targets.shape[0]
        out = np.empty(count)
        target_columns, normal_columns = columns(targets), columns(normal)
        source_columns, charge = columns(sources), np.ascontiguousarray(charge)
        own = no_own_patch(count)
        rows = np.arange(count)
        for part in chunks(count, self.check):
            coulomb.normal_field(
                *target_columns, *normal_columns, target_body, *source_columns, charge, start,
                False, own, rows[part], out[part],
            )  # fmt: skip
        return out

    def field_potential_others(self, targets, target_body, sources, charge, start):
        """Field (T, 3) and potential (T,) at each target from all other bodies' sources."""
        count = targets.shape[0]
        field, potential = np.empty((count, 3)), np.empty(count)
        source_columns, charge = columns(sources), np.ascontiguousarray(charge)
        own = no_own_patch(count)
        for part in chunks(count, self.check):
            coulomb.field_and_potential(
                *columns(targets[part]), target_body[part], *source_columns, charge, start,
                False, own[part], field[part], potential[part],
            )  # fmt: skip
        return field, potential

    def field_at(self, targets, sources, charge) -> np.ndarray:
        """Field (T, 3) at targets from charges at sources (a separate set)."""
        field, potential = np.zeros((targets.shape[0], 3)), np.zeros(targets.shape[0])
        coulomb.field_and_potential_at(
            *columns(targets),
            *columns(sources),
            np.ascontiguousarray(charge, dtype=float),
            field,
            potential,
        )
        return field

    clustered = False
    """Whether the backend sums refined bodies two-level (bem/clusters.py); the direct sums
    are exact."""

    sums_own_bodies = False
    """Whether the operator's and the force pass's sums take every body at once, own bodies
    included (operator_tree, all_normal_field, all_field_potential: bem/octree.py) instead of
    normal_field and field_potential_others plus each body's own part."""

    def prepare(self, centre: np.ndarray, radius: np.ndarray, clusters=None) -> None:
        """Bodies' centres and bounding radii, and the patch clusters, before a solve (used by
        the proxy backend)."""


class FmmBackend(DirectBackend):
    """fmm3dpy.lfmm3d: the potential sum_j q_j / (4 pi |r - s_j|) (FMM3D's Laplace kernel
    includes the 1/(4 pi)) and its gradient at the targets to relative precision `eps`; our
    field is minus the gradient. The FMM sums every source, so each target's own body is
    subtracted again, summed directly."""

    def __init__(self, eps: float):
        import fmm3dpy  # imported on use: only this backend needs it

        self.fmm = fmm3dpy
        self.eps = eps

    def _all(self, targets, sources, charge):
        out = self.fmm.lfmm3d(
            eps=self.eps,
            sources=np.ascontiguousarray(sources.T),
            charges=np.ascontiguousarray(charge, dtype=float),
            targets=np.ascontiguousarray(targets.T),
            pgt=2,
        )
        return -out.gradtarg.T, out.pottarg

    def field_potential_others(self, targets, target_body, sources, charge, start):
        field, potential = self._all(targets, sources, charge)
        own_field, own_potential = own_body_field_potential(
            targets, target_body, no_own_patch(targets.shape[0]), sources, charge, start
        )
        return field - own_field, potential - own_potential

    def normal_field(self, targets, normal, target_body, sources, charge, start) -> np.ndarray:
        field, _ = self.field_potential_others(targets, target_body, sources, charge, start)
        return np.einsum("ij,ij->i", normal, field)

    def field_at(self, targets, sources, charge) -> np.ndarray:
        return self._all(targets, sources, charge)[0]
