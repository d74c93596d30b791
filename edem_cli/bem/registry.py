"""The electrostatics backends by name: what `[electrostatics] backend` may say.

A backend does the Coulomb sums of the boundary-element solve and of the force pass (the
Backend protocol below; bem/solve.py and bem/forces.py call it). Built in:

    direct   exact pairwise sums (numba), O(M^2)
    fmm      fmm3dpy's Laplace FMM, run 100 times tighter than the solver tolerance, O(M)
    proxy    two-level sums over near bodies and over refined bodies' own patches (coarse
             patches lumped, bem/clusters.py), equivalent charges between far bodies
    octree   one octree fast multipole method over all patches of all bodies, own bodies
             included, for the operator and the force pass (bem/octree.py, bem/fmm.py), O(M)

and "auto", which takes `direct` up to AUTO_DIRECT_MAX charges and `octree` above. Entries
build their backend on demand, so this module imports nothing heavy. To add one, register a
BackendEntry here or from any module imported before the case is validated
(docs/architecture.md, "Add an electrostatics backend").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from edem_cli.registry import Registry

AUTO = "auto"
AUTO_DIRECT_MAX = 1_000
"""backend = "auto" sums directly up to this many charges (one coarse body and a few point
charges) and with `octree` above."""


class Backend(Protocol):
    """Coulomb sums in kernel units (field q (r - s)/(4 pi |r - s|^3), potential
    q/(4 pi |r - s|); the caller divides by eps0 kappa_m). Targets (T, 3) name their body in
    target_body (T,); sources (S, 3) with charges (S,) are stored body by body, start (B + 1,)
    where each body's begin (bem/backends.py). Every sum leaves out the target's own body."""

    clustered: bool
    """Whether the backend takes the patch clusters (bem/clusters.py) for its near sums; the
    solve then sums refined bodies' own patches two-level too."""

    check: Callable[[], None]
    """Set by the solver: the stop request's check (stop.py), to call between chunks."""

    def prepare(self, centre: np.ndarray, radius: np.ndarray, clusters=None) -> None:
        """Bodies' centres (B, 3) m, bounding radii (B,) m and patch clusters (or None)
        before a solve."""

    def normal_field(self, targets, normal, target_body, sources, charge, start) -> np.ndarray:
        """(T,) n_i . field at each target from the other bodies' sources."""

    def field_potential_others(self, targets, target_body, sources, charge, start):
        """Field (T, 3) and potential (T,) at each target from the other bodies' sources."""

    def field_at(self, targets, sources, charge) -> np.ndarray:
        """Field (T, 3) at targets (T, 3) from charges at a separate set of sources."""


@dataclass(frozen=True)
class BackendEntry:
    """make(tolerance) builds the backend for a solve at that GMRES tolerance."""

    make: Callable[[float], Backend]
    summary: str


BACKENDS: Registry[BackendEntry] = Registry(
    "electrostatics backend", "electrostatics.backend", extra_names=(AUTO,)
)


def _direct(tolerance: float) -> Backend:
    from edem_cli.bem.backends import DirectBackend

    return DirectBackend()


def _fmm(tolerance: float) -> Backend:
    from edem_cli.bem.backends import FmmBackend

    return FmmBackend(max(tolerance * 1e-2, 1e-14))


def _proxy(tolerance: float) -> Backend:
    from edem_cli.bem.proxy import ProxyBackend

    return ProxyBackend()


BACKENDS.register("direct", BackendEntry(_direct, "exact pairwise sums, O(M^2)"))
BACKENDS.register("fmm", BackendEntry(_fmm, "fmm3dpy Laplace FMM, O(M)"))


def _octree(tolerance: float) -> Backend:
    from edem_cli.bem.octree import OctreeBackend

    return OctreeBackend(tolerance)


BACKENDS.register("proxy", BackendEntry(_proxy, "direct near, equivalent charges far"))
BACKENDS.register("octree", BackendEntry(_octree, "one octree FMM over all patches, O(M)"))


def resolved_backend(name: str, charges: int) -> str:
    """The registered backend that `name` means for this many charges ("auto": direct up to
    AUTO_DIRECT_MAX, octree above)."""
    if name == AUTO:
        return "direct" if charges <= AUTO_DIRECT_MAX else "octree"
    return BACKENDS.check(name)


def make_backend(name: str, charges: int, tolerance: float) -> Backend:
    """The backend `name` (or what "auto" picks for this many charges) for a solve at the
    GMRES `tolerance`."""
    return BACKENDS[resolved_backend(name, charges)].make(tolerance)
