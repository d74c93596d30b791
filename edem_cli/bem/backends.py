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


def columns(points: np.ndarray):
    """x, y, z of points (M, 3) as contiguous arrays."""
    return tuple(np.ascontiguousarray(points[:, k]) for k in range(3))


def no_own_patch(count: int) -> np.ndarray:
    """own_patch for targets that own no patch's sources (nothing is skipped)."""
    return np.full(count, -1, dtype=np.int64)


def own_body_field_potential(targets, target_body, own_patch, sources, charge, start):
    """Field (T, 3) and potential (T,) at each target from its own body's sources, less those
    of its own patch own_patch[i] (>= 0) or none (-1)."""
    field, potential = np.empty((targets.shape[0], 3)), np.empty(targets.shape[0])
    coulomb.field_and_potential(
        *columns(targets),
        target_body,
        *columns(sources),
        np.ascontiguousarray(charge),
        start,
        True,
        own_patch,
        field,
        potential,
    )
    return field, potential


class DirectBackend:
    """Exact pairwise sums, parallel over targets (deterministic for any thread count)."""

    def normal_field(self, targets, normal, target_body, sources, charge, start) -> np.ndarray:
        """(T,) n_i . sum over other bodies' sources q_j (t_i - s_j)/(4 pi |t_i - s_j|^3)."""
        count = targets.shape[0]
        out = np.empty(count)
        coulomb.normal_field(
            *columns(targets),
            *columns(normal),
            target_body,
            *columns(sources),
            np.ascontiguousarray(charge),
            start,
            False,
            no_own_patch(count),
            np.arange(count),
            out,
        )
        return out

    def field_potential_others(self, targets, target_body, sources, charge, start):
        """Field (T, 3) and potential (T,) at each target from all other bodies' sources."""
        count = targets.shape[0]
        field, potential = np.empty((count, 3)), np.empty(count)
        coulomb.field_and_potential(
            *columns(targets),
            target_body,
            *columns(sources),
            np.ascontiguousarray(charge),
            start,
            False,
            no_own_patch(count),
            field,
            potential,
        )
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

    def prepare(self, centre: np.ndarray, radius: np.ndarray) -> None:
        """Bodies' centres and bounding radii before a solve (used by the proxy backend)."""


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
