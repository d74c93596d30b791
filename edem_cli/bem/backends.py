"""Coulomb sums behind one interface (bem/registry.py, Backend): `direct` (numba, exact,
O(M^2)) and `fmm` (fmm3dpy, the Flatiron FMM3D Laplace kernel at a chosen precision, O(M));
`proxy` (bem/proxy.py) builds on the direct sums.

All sums are in kernel units (field q (r - r_j)/(4 pi |r - r_j|^3), potential q/(4 pi |r - r_j|);
divide by eps0 kappa_m for SI). Sources are stored body by body (body (M,), start (B + 1,));
"others" sums leave out the target's own body. The direct backend sums the other bodies only
and lets the caller add each body's own part from its fixed intra-particle block; the FMM sums
everything at once (`sums_own_body`), and for the force pass subtracts the own-body part,
summed directly.
"""

from __future__ import annotations

import numpy as np

from edem_cli.kernels import coulomb


def columns(points: np.ndarray):
    """x, y, z of points (M, 3) as contiguous arrays."""
    return tuple(np.ascontiguousarray(points[:, k]) for k in range(3))


def own_body_field_potential(position, charge, body, start):
    """Field (M, 3) and potential (M,) at each source from its own body's other charges."""
    field, potential = np.empty((charge.size, 3)), np.empty(charge.size)
    coulomb.field_and_potential(
        *columns(position), np.ascontiguousarray(charge), body, start, True, field, potential
    )
    return field, potential


class DirectBackend:
    """Exact pairwise sums, parallel over targets (deterministic for any thread count)."""

    sums_own_body = False

    def normal_field(self, position, normal, charge, body, start) -> np.ndarray:
        """(M,) n_i . sum over other bodies' charges q_j (r_i - r_j)/(4 pi |r_i - r_j|^3)."""
        out = np.empty(charge.size)
        coulomb.normal_field(
            *columns(position),
            *columns(normal),
            np.ascontiguousarray(charge),
            body,
            start,
            np.arange(charge.size),
            False,
            out,
        )
        return out

    def field_potential_others(self, position, charge, body, start):
        """Field (M, 3) and potential (M,) at each source from all other bodies' charges."""
        field, potential = np.empty((charge.size, 3)), np.empty(charge.size)
        coulomb.field_and_potential(
            *columns(position), np.ascontiguousarray(charge), body, start, False, field, potential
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
    """fmm3dpy.lfmm3d: the potential sum_j q_j / (4 pi |r - r_j|) (FMM3D's Laplace kernel
    includes the 1/(4 pi)) and its gradient to relative precision `eps`, self-interactions
    left out. Our field is minus the gradient."""

    sums_own_body = True

    def __init__(self, eps: float):
        import fmm3dpy  # imported on use: only this backend needs it

        self.fmm = fmm3dpy
        self.eps = eps

    def _all(self, position, charge):
        out = self.fmm.lfmm3d(
            eps=self.eps,
            sources=np.ascontiguousarray(position.T),
            charges=np.ascontiguousarray(charge, dtype=float),
            pg=2,
        )
        return -out.grad.T, out.pot

    def normal_field(self, position, normal, charge, body, start) -> np.ndarray:
        """(M,) normal field of ALL other charges, own body included."""
        field, _ = self._all(position, charge)
        return np.einsum("ij,ij->i", normal, field)

    def field_potential_others(self, position, charge, body, start):
        field, potential = self._all(position, charge)
        own_field, own_potential = own_body_field_potential(position, charge, body, start)
        return field - own_field, potential - own_potential

    def field_at(self, targets, sources, charge) -> np.ndarray:
        out = self.fmm.lfmm3d(
            eps=self.eps,
            sources=np.ascontiguousarray(sources.T),
            charges=np.ascontiguousarray(charge, dtype=float),
            targets=np.ascontiguousarray(targets.T),
            pgt=2,
        )
        return -out.gradtarg.T
