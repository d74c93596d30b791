"""Which bodies carry patches, and the patch set of one boundary-element solve.

Bodies (docs/physics.md section 5, medium-scaled form, kt = kappa_p / kappa_m):
- a sphere with kt = 1 and a charge is a point charge at its centre: a uniform shell in a
  medium of its own permittivity is exactly a point charge outside it, and the force on it is
  q E(centre) by the mean-value property of the field of outside sources;
- any other body that is charged or has kt != 1 is meshed (mesh.shape_mesh, particle frame);
- a neutral body with kt = 1 does not take part.

Each solve starts from the coarse mesh patches and refines those near another body (local
refinement, draft Appendix A.1): a patch whose centre lies within REFINE_NEAR[k] patch sizes of
a foreign patch centre or point charge is split into 4**(k+1) children by midpoint subdivision
(children on the true surface, exact normals and curvatures, areas summing to the parent's).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from edem_cli.kernels.quaternion import rotation_matrices
from edem_cli.mesh import ShapeMesh, shape_mesh
from edem_cli.mesh.geometry import (
    ellipsoid_mean_curvature,
    flat_areas,
    project_to_ellipsoid,
    subdivide,
    unit_normal,
)

REFINE_NEAR = (4.0, 2.0)
"""A patch is refined one level (4 children) when a foreign charge lies within 4 patch sizes of
its centre, two levels (16) within 2 patch sizes; patch size = sqrt(4 a / sqrt 3), the edge of
an equilateral triangle of area a."""


@dataclass(frozen=True)
class Bodies:
    """The particles that take part, by kind, and their meshes (normalised: smallest semi-axis
    1). meshed (B,) and point (K,) are particle indices; shape (B,) indexes `meshes`; scale
    (B,) m is the smallest semi-axis; coarse_start (B + 1,) delimits each meshed body's coarse
    patches in the global coarse vector; kt (B,) is kappa_p / kappa_m."""

    meshed: np.ndarray
    point: np.ndarray
    meshes: tuple[ShapeMesh, ...]
    shape: np.ndarray
    scale: np.ndarray
    kt: np.ndarray
    coarse_start: np.ndarray

    @property
    def coarse_count(self) -> int:
        return int(self.coarse_start[-1])

    def coarse_body(self) -> np.ndarray:
        """(C,) meshed-body index of each coarse patch."""
        return np.repeat(np.arange(self.meshed.size), np.diff(self.coarse_start))

    def coarse_local(self) -> np.ndarray:
        """(C,) index of each coarse patch within its body's mesh."""
        return np.arange(self.coarse_count) - np.repeat(
            self.coarse_start[:-1], np.diff(self.coarse_start)
        )


def participants(semi_axes, charge, permittivity, medium_permittivity):
    """Particle indices of the meshed bodies and of the point charges (module docstring)."""
    kt = permittivity / medium_permittivity
    sphere = np.all(semi_axes == semi_axes[:, :1], axis=1)
    point = np.flatnonzero(sphere & (kt == 1.0) & (charge != 0.0))
    meshed = np.flatnonzero(((kt != 1.0) | (charge != 0.0)) & ~(sphere & (kt == 1.0)))
    return meshed, point


def classify_bodies(
    semi_axes, charge, permittivity, medium_permittivity, patches_per_unit_sphere, cache_dir=None
) -> Bodies:
    """Sort particles into meshed bodies and point charges (see the module docstring) and mesh
    each distinct normalised shape once."""
    kt = permittivity / medium_permittivity
    meshed, point = participants(semi_axes, charge, permittivity, medium_permittivity)
    scale = semi_axes[meshed].min(axis=1)
    unit = np.round(semi_axes[meshed] / scale[:, None], 12)
    keys, shape = np.unique(unit, axis=0, return_inverse=True)
    meshes = tuple(shape_mesh(key, patches_per_unit_sphere, cache_dir) for key in keys)
    counts = np.array([m.area.size for m in meshes], dtype=np.int64)[shape.ravel()]
    return Bodies(
        meshed=meshed,
        point=point,
        meshes=meshes,
        shape=shape.ravel(),
        scale=scale,
        kt=kt[meshed],
        coarse_start=np.concatenate(([0], np.cumsum(counts))),
    )


@dataclass(frozen=True)
class FramePatches:
    """The same patches in their body's particle frame, normalised to a smallest semi-axis of
    1: centre, normal (M, 3), area, curvature (M,)."""

    centre: np.ndarray
    normal: np.ndarray
    area: np.ndarray
    curvature: np.ndarray


@dataclass(frozen=True)
class Patches:
    """The patches of one solve, stored body by body (SI, inertial frame).

    position, normal (M, 3); area (M,) m^2; self_term (M,) = H sqrt(a/pi)/4, the principal-value
    normal field of a patch's own uniform charge per unit density (docs/physics.md section 5);
    body (M,) meshed-body index, body_start (B + 1,); parent (M,) the coarse patch each patch
    is (or is a child of); kbar = (kt + 1)/2 and dkappa = 1 - kt (M,); free_density (M,) C/m^2,
    the body's free charge spread uniformly."""

    position: np.ndarray
    normal: np.ndarray
    area: np.ndarray
    self_term: np.ndarray
    body: np.ndarray
    body_start: np.ndarray
    parent: np.ndarray
    kbar: np.ndarray
    dkappa: np.ndarray
    free_density: np.ndarray
    frame: FramePatches | None = None

    @property
    def count(self) -> int:
        return self.area.size


def _unit_patches(bodies: Bodies, coarse: np.ndarray, level: int):
    """Particle-frame geometry of the coarse patches `coarse` refined `level` times, for a
    normalised shape: (parent, centre, normal, area, curvature), ordered by parent (stable:
    children of a parent adjacent, in subdivision order)."""
    body = bodies.coarse_body()[coarse]
    local = bodies.coarse_local()[coarse]
    out = []
    for s, mesh in enumerate(bodies.meshes):
        pick = bodies.shape[body] == s
        if not pick.any():
            continue
        tri = local[pick]
        semi = mesh.semi_axes
        if level == 0:
            centre, area = mesh.centre[tri], mesh.area[tri]
            kids = 1
        else:
            corners = subdivide(mesh.vertices, mesh.triangles[tri], semi, level)
            kids = corners.shape[1]
            centre = project_to_ellipsoid(corners.mean(axis=2).reshape(-1, 3), semi)
            flat = flat_areas(corners)
            area = (flat * (mesh.area[tri] / flat.sum(axis=1))[:, None]).ravel()
        out.append(
            (
                np.repeat(coarse[pick], kids),
                centre,
                unit_normal(centre, semi),
                area,
                ellipsoid_mean_curvature(centre, semi),
            )
        )
    if not out:
        return None
    arrays = [np.concatenate(parts) for parts in zip(*out)]
    order = np.argsort(arrays[0], kind="stable")  # shapes were taken one at a time
    return [x[order] for x in arrays]


def refinement_levels(
    bodies: Bodies,
    coarse_position: np.ndarray,
    coarse_size: np.ndarray,
    body_position: np.ndarray,
    body_radius: np.ndarray,
    point_position: np.ndarray,
) -> np.ndarray:
    """(C,) refinement level 0, 1 or 2 of each coarse patch (REFINE_NEAR), from the distance
    of its centre to the nearest centre of a foreign patch or point charge. Only bodies whose
    bounding spheres (centres (B, 3) m, radii (B,) m) come within reach of another body's are
    searched."""
    levels = np.zeros(coarse_position.shape[0], dtype=np.int64)
    if levels.size == 0 or bodies.meshed.size + bodies.point.size < 2:
        return levels
    reach = REFINE_NEAR[0] * coarse_size.max()
    centre = np.concatenate((body_position, point_position))
    radius = np.concatenate((body_radius, np.zeros(point_position.shape[0])))
    pairs = cKDTree(centre).query_pairs(2.0 * radius.max() + reach, output_type="ndarray")
    gap = (
        np.linalg.norm(centre[pairs[:, 0]] - centre[pairs[:, 1]], axis=1)
        - radius[pairs[:, 0]]
        - radius[pairs[:, 1]]
    )
    pairs = pairs[gap < reach]
    if pairs.size == 0:
        return levels
    # a patch can be refined only if it lies within reach of a close body's bounding sphere
    meshed = bodies.meshed.size
    both = np.concatenate((pairs, pairs[:, ::-1]))
    both = both[both[:, 0] < meshed]
    coarse_start = bodies.coarse_start
    counts = coarse_start[both[:, 0] + 1] - coarse_start[both[:, 0]]
    patch = (
        np.repeat(coarse_start[both[:, 0]], counts)
        + np.arange(counts.sum())
        - np.repeat(np.cumsum(counts) - counts, counts)
    )
    other = np.repeat(both[:, 1], counts)
    within = np.linalg.norm(coarse_position[patch] - centre[other], axis=1) - radius[other]
    candidate = np.unique(patch[within < reach])
    points = np.unique(pairs[pairs >= meshed]) - meshed
    coarse_body = bodies.coarse_body()
    owner = np.concatenate((coarse_body[candidate], bodies.meshed.size + points))
    where = np.concatenate((coarse_position[candidate], point_position[points]))
    pairs = cKDTree(where).query_pairs(reach, output_type="ndarray")
    pairs = pairs[owner[pairs[:, 0]] != owner[pairs[:, 1]]]
    distance = np.linalg.norm(where[pairs[:, 0]] - where[pairs[:, 1]], axis=1)
    nearest = np.full(where.shape[0], np.inf)
    np.minimum.at(nearest, pairs[:, 0], distance)
    np.minimum.at(nearest, pairs[:, 1], distance)
    nearest = nearest[: candidate.size] / coarse_size[candidate]
    for level, limit in enumerate(REFINE_NEAR, start=1):
        levels[candidate[nearest < limit]] = level
    return levels


def _unit_layout(bodies: Bodies, levels: np.ndarray, memo: dict):
    """Particle-frame (parent, centre, normal, area, curvature) of all patches for the
    refinement `levels`, sorted by parent; the last pattern is remembered in `memo` (patterns
    change only when bodies come close or move apart)."""
    key = levels.tobytes()
    if memo.get("key") != key:
        parts = [
            p
            for level in range(len(REFINE_NEAR) + 1)
            if (p := _unit_patches(bodies, np.flatnonzero(levels == level), level)) is not None
        ]
        arrays = [np.concatenate(x) for x in zip(*parts)]
        order = np.argsort(arrays[0], kind="stable")
        memo.update(key=key, levels=levels.copy(), arrays=[x[order] for x in arrays])
    return memo["arrays"]


def bounding_radius(bodies: Bodies) -> np.ndarray:
    """(B,) m: each meshed body's largest semi-axis."""
    return (
        bodies.scale * np.array([m.semi_axes.max() for m in bodies.meshes])[bodies.shape]
        if bodies.meshes
        else np.zeros(0)
    )


def build_patches(
    bodies: Bodies,
    position: np.ndarray,
    quaternion: np.ndarray,
    charge: np.ndarray,
    refine: bool = True,
    memo: dict | None = None,
) -> Patches:
    """The patch set at the current positions (m) and orientations, refined near other bodies
    unless refine is False. `memo` carries the particle-frame layout between calls."""
    if bodies.meshed.size == 0:
        empty, none = np.zeros((0, 3)), np.zeros(0)
        index = np.zeros(0, dtype=np.int64)
        return Patches(
            empty, empty, none, none, index, np.zeros(1, dtype=np.int64), index, none, none, none
        )
    rot_t = np.transpose(rotation_matrices(quaternion[bodies.meshed]), (0, 2, 1))
    memo = {} if memo is None else memo
    coarse_body = bodies.coarse_body()
    scale = bodies.scale[coarse_body]
    if "coarse" not in memo:
        memo["coarse"] = _unit_patches(bodies, np.arange(bodies.coarse_count), 0)
    unit = memo["coarse"]
    coarse_position = position[bodies.meshed][coarse_body] + scale[:, None] * np.einsum(
        "mij,mj->mi", rot_t[coarse_body], unit[1]
    )
    levels = np.zeros(bodies.coarse_count, dtype=np.int64)
    if refine:
        size = np.sqrt(4.0 / np.sqrt(3.0) * unit[3]) * scale
        levels = refinement_levels(
            bodies,
            coarse_position,
            size,
            position[bodies.meshed],
            bounding_radius(bodies),
            position[bodies.point],
        )
    parent, centre, normal, unit_area, curvature = _unit_layout(bodies, levels, memo)
    body = coarse_body[parent]
    s = bodies.scale[body]
    area = unit_area * s**2
    kt = bodies.kt[body]
    surface = np.bincount(body, weights=area, minlength=bodies.meshed.size)
    return Patches(
        position=position[bodies.meshed][body]
        + s[:, None] * np.einsum("mij,mj->mi", rot_t[body], centre),
        normal=np.einsum("mij,mj->mi", rot_t[body], normal),
        area=area,
        self_term=curvature / s * np.sqrt(area / np.pi) / 4.0,
        body=body,
        body_start=np.searchsorted(body, np.arange(bodies.meshed.size + 1)),
        parent=parent,
        kbar=(kt + 1.0) / 2.0,
        dkappa=1.0 - kt,
        free_density=(charge[bodies.meshed] / surface)[body],
        frame=FramePatches(centre, normal, unit_area, curvature),
    )
