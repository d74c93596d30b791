"""The induced-charge solver of the electrostatics stage (docs/physics.md sections 5-6).

`InducedCharge` owns what is fixed for a run (which bodies take part, their meshes, the block
preconditioner, the backend) and the warm start: the bound charge density of every patch of the
last solve with the patch's collocation point in its body's normalised frame. Patches are fixed
in the particle frame, so it is an excellent guess: a solve with the same patches takes it as
it is; after a change of the refinement pattern each new patch takes the density of the nearest
old patch of its body (the patches away from the changed zones are the same ones).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import partial

import numpy as np
from scipy.spatial import cKDTree

from edem_cli.bem.clusters import build_clusters
from edem_cli.bem.contact_gap import separated_positions
from edem_cli.bem.forces import electrostatic_forces
from edem_cli.bem.layout import Bodies, Patches, bounding_radius, build_patches, classify_bodies
from edem_cli.bem.near import (
    Frames,
    OperatorCorrections,
    close_patch_pairs,
    operator_corrections,
    pair_corrections,
)
from edem_cli.bem.own_pairs import OwnPairCache
from edem_cli.bem.registry import make_backend
from edem_cli.bem.solve import ShapeBlocks, SolveReport, gmres
from edem_cli.config.models import Electrostatics
from edem_cli.constants import VACUUM_PERMITTIVITY
from edem_cli.kernels.quaternion import rotation_matrices
from edem_cli.stop import never

CONTACT_GAP = Electrostatics().contact_gap
"""The case file's default [electrostatics] contact_gap (bem/contact_gap.py)."""
TOLERANCE = Electrostatics().tolerance
"""The case file's default [electrostatics] tolerance (GMRES relative residual)."""


@dataclass
class Solution:
    """One solve: forces (N, 3) N and torques (N, 3) N m on every particle, energy U (J), the
    patches and their total charge density sigma (C/m^2), and the GMRES report."""

    force: np.ndarray
    torque: np.ndarray
    energy: float
    patches: Patches
    sigma: np.ndarray
    report: SolveReport
    seconds: float
    corrections: OperatorCorrections | None = None
    """The near corrections of the solve (bem/near.py)."""


class InducedCharge:
    def __init__(
        self,
        semi_axes,
        charge,
        permittivity,
        medium_permittivity: float,
        external_field,
        patches_per_unit_sphere: int = 956,
        tolerance: float = TOLERANCE,
        backend: str = "auto",
        refine: bool = True,
        cache_dir=None,
        contact_gap: float = CONTACT_GAP,
        check=never,
    ):
        self.check = check
        """The stop request's check (stop.py): a solve stops within a fraction of a second
        of a raised flag, with StopRequested."""
        self.bodies: Bodies = classify_bodies(
            semi_axes, charge, permittivity, medium_permittivity, patches_per_unit_sphere, cache_dir
        )
        self.charge = np.asarray(charge, dtype=float)
        self.radius = bounding_radius(self.bodies)
        self.count = semi_axes.shape[0]
        self.eps = VACUUM_PERMITTIVITY * medium_permittivity
        self.external_field = np.asarray(external_field, dtype=float)
        self.tolerance = tolerance
        self.refine = refine
        self.contact_gap = contact_gap
        self.semi_axes = np.asarray(semi_axes, dtype=float)
        self.backend = make_backend(
            backend, self.bodies.coarse_count + self.bodies.point.size, tolerance
        )
        self.backend.check = check
        self.blocks = ShapeBlocks(self.bodies, dense=not self.backend.sums_own_bodies)
        self.layout_memo: dict = {}
        self.own_pairs = OwnPairCache()
        """Own-body near corrections of the last solve (bem/own_pairs.py)."""
        self.bound_density = np.zeros(self.bodies.coarse_count)
        """Warm start: bound charge density (C/m^2) per coarse patch, area-weighted over
        children ..."""
        self.neutral_bound_density = np.zeros(self.bodies.coarse_count)
        """Bound density per coarse patch of the last solve after the neutrality correction:
        what the forces used (written as frames/surface_charge)."""
        self.warm_pattern = np.zeros(0, dtype=np.uint8)
        self.warm_bound = np.zeros(0)
        self.warm_point = np.zeros((0, 3))
        self.warm_body_start = np.zeros(0, dtype=np.int64)
        """... and per patch of the last solve: its refinement pattern (Patches.pattern), the
        bound density, the collocation point in the normalised particle frame and where each
        body's patches start (empty point: the coarse densities serve)."""

    def warm_state(self) -> dict[str, np.ndarray]:
        """The warm start, as a checkpoint keeps it (copies): bound_density, pattern,
        patch_bound_density, patch_point, patch_body_start and neutral_bound_density (see
        __init__)."""
        return {
            "bound_density": self.bound_density.copy(),
            "pattern": self.warm_pattern.copy(),
            "patch_bound_density": self.warm_bound.copy(),
            "patch_point": self.warm_point.copy(),
            "patch_body_start": self.warm_body_start.copy(),
            "neutral_bound_density": self.neutral_bound_density.copy(),
        }

    def restore(self, arrays: dict[str, np.ndarray]) -> None:
        """Take the warm start back from a checkpoint's arrays (those of warm_state)."""
        self.bound_density = np.array(arrays["bound_density"], dtype=float)
        self.warm_pattern = np.array(arrays.get("pattern", np.zeros(0)), dtype=np.uint8)
        self.warm_bound = np.array(arrays["patch_bound_density"], dtype=float)
        # a checkpoint of an older edem has no patch points: the coarse densities serve
        self.warm_point = np.array(arrays.get("patch_point", np.zeros((0, 3))), dtype=float)
        self.warm_body_start = np.array(arrays.get("patch_body_start", np.zeros(0)), dtype=np.int64)
        self.neutral_bound_density = np.array(arrays["neutral_bound_density"], dtype=float)

    @property
    def active(self) -> bool:
        return self.bodies.meshed.size + self.bodies.point.size > 0

    def coarse_free_density(self) -> np.ndarray:
        """(C,) free charge density (C/m^2) of every coarse patch: q / surface area."""
        bodies = self.bodies
        surface = np.array([m.area.sum() for m in bodies.meshes])[bodies.shape] * bodies.scale**2
        return np.repeat(self.charge[bodies.meshed] / surface, np.diff(bodies.coarse_start))

    def _rhs(self, patches: Patches, position: np.ndarray) -> np.ndarray:
        """sigma_f - dkappa eps (E_ext + E_points) . n at every patch."""
        normal_field = patches.normal @ self.external_field
        if self.bodies.point.size:
            field = self.backend.field_at(
                patches.position, position[self.bodies.point], self.charge[self.bodies.point]
            )
            normal_field = normal_field + np.einsum("ij,ij->i", patches.normal, field) / self.eps
        return patches.free_density - patches.dkappa * self.eps * normal_field

    def solve(self, position: np.ndarray, quaternion: np.ndarray) -> Solution:
        """Induced charges, forces, torques and energy at the given positions (N, 3) m and
        quaternions (N, 4)."""
        start = time.perf_counter()
        bodies = self.bodies
        position = self._separated(position, quaternion)
        patches = build_patches(
            bodies, position, quaternion, self.charge, self.refine, self.layout_memo
        )
        meshed = bodies.meshed
        rotation = rotation_matrices(quaternion[meshed])
        clusters = (
            build_clusters(bodies, patches, position[meshed], rotation, self.layout_memo)
            if self.backend.clustered and bodies.meshed.size
            else None
        )
        self.backend.prepare(position[meshed], self.radius, clusters)
        shapes = np.array([m.semi_axes for m in bodies.meshes]).reshape(-1, 3)[bodies.shape]
        frames = Frames(rotation, position[meshed], bodies.scale, 1.0 / shapes**2)
        self.check()
        close = close_patch_pairs(patches)  # both kinds of corrections start from them
        corrections = operator_corrections(patches, frames, self.own_pairs, self.check, close)
        # the force corrections need only the pairs across bodies (a few per cent)
        across = close[patches.body[close[:, 0]] != patches.body[close[:, 1]]]
        del close
        rhs = self._rhs(patches, position)
        guess = patches.free_density + self._warm_bound(patches)
        plan = self.blocks.plan(patches, corrections, clusters, self.check)
        sigma, report = gmres(
            partial(plan.apply, self.backend),
            plan.precondition,
            rhs,
            guess,
            self.tolerance,
            check=self.check,
        )
        plan.release()  # its sums' tree and sparse factors go before the force pass
        del plan
        self._store_warm_start(patches, sigma)  # the GMRES solution itself: a warm start
        sigma = self._neutral_bound_charge(patches, sigma)
        self.neutral_bound_density = self._coarse(patches, sigma - patches.free_density)
        body_force, body_torque, point_force, energy = electrostatic_forces(
            patches,
            sigma,
            pair_corrections(patches, frames, position[bodies.point], self.check, across),
            position[meshed],
            position[bodies.point],
            self.charge[bodies.point],
            self.backend,
            self.eps,
            self.external_field,
            self.check,
            clusters,
        )
        force, torque = np.zeros((self.count, 3)), np.zeros((self.count, 3))
        force[meshed], torque[meshed] = body_force, body_torque
        force[bodies.point] = point_force
        return Solution(
            force, torque, energy, patches, sigma, report, time.perf_counter() - start, corrections
        )

    def _separated(self, position: np.ndarray, quaternion: np.ndarray) -> np.ndarray:
        """The positions the solve uses: every pair of taking-part bodies at least the
        contact gap apart (bem/contact_gap.py)."""
        bodies = self.bodies
        taking_part = np.concatenate((bodies.meshed, bodies.point))
        if taking_part.size < 2:
            return position
        part = position[taking_part]
        moved = separated_positions(
            part,
            quaternion[taking_part],
            self.semi_axes[taking_part],
            self.semi_axes[taking_part].max(axis=1),
            self.contact_gap,
        )
        if moved is part:
            return position
        out = position.copy()
        out[taking_part] = moved
        return out

    @staticmethod
    def _neutral_bound_charge(patches: Patches, sigma: np.ndarray) -> np.ndarray:
        """Remove any net bound charge per body (the discretisation leaks a little; a body's
        polarisation charge must sum to zero), spread uniformly over its surface."""
        count = patches.body_start.size - 1
        leak = np.bincount(
            patches.body, weights=(sigma - patches.free_density) * patches.area, minlength=count
        )
        surface = np.bincount(patches.body, weights=patches.area, minlength=count)
        return sigma - (leak / surface)[patches.body]

    def _coarse(self, patches: Patches, density: np.ndarray) -> np.ndarray:
        """(C,) area-weighted mean of a patch density over each coarse patch's children."""
        count = self.bodies.coarse_count
        area = np.bincount(patches.parent, weights=patches.area, minlength=count)
        total = np.bincount(patches.parent, weights=density * patches.area, minlength=count)
        return total / np.where(area > 0, area, 1.0)

    def _store_warm_start(self, patches: Patches, sigma: np.ndarray) -> None:
        self.warm_pattern = np.frombuffer(patches.pattern, dtype=np.uint8).copy()
        self.warm_bound = sigma - patches.free_density
        self.warm_point = patches.frame.centre.copy()
        self.warm_body_start = patches.body_start.copy()
        self.bound_density = self._coarse(patches, self.warm_bound)

    def _warm_bound(self, patches: Patches) -> np.ndarray:
        """(M,) first guess of the bound density (module docstring): the last solve's own when
        the patches are the same, else the nearest old patch's of the same body, else (no
        patch points kept) the coarse parent's."""
        if patches.pattern == self.warm_pattern.tobytes():
            return self.warm_bound
        if self.warm_body_start.size != patches.body_start.size or not self.warm_point.size:
            return self.bound_density[patches.parent]
        # one tree for all bodies: each body's normalised frame shifted clear of the others
        count = patches.body_start.size - 1
        spacing = 4.0 * max(np.abs(patches.frame.centre).max(), np.abs(self.warm_point).max())
        shift = np.array([spacing, 0.0, 0.0])
        old_body = np.repeat(np.arange(count), np.diff(self.warm_body_start))
        old = self.warm_point + old_body[:, None] * shift
        _, nearest = cKDTree(old).query(patches.frame.centre + patches.body[:, None] * shift)
        return self.warm_bound[nearest]
