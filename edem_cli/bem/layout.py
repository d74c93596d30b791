"""Which bodies carry patches, and the patch set of one boundary-element solve.

Bodies (docs/physics.md section 5, medium-scaled form, kt = kappa_p / kappa_m):
- a sphere with kt = 1 and a charge is a point charge at its centre: a uniform shell in a
  medium of its own permittivity is exactly a point charge outside it, and the force on it is
  q E(centre) by the mean-value property of the field of outside sources;
- any other body that is charged or has kt != 1 is meshed (mesh.shape_mesh, particle frame);
- a neutral body with kt = 1 does not take part.

Each solve starts from the coarse mesh of every body and refines it near other bodies and
point charges (docs/physics.md section 5.8): longest-edge bisection (kernels/bisection.py),
conforming and graded, until every triangle's longest edge is at most

    h(x) = NEAR_SIZE s + NEAR_SLOPE d(x),

s the body's smallest semi-axis and d(x) the distance from x to the nearest other body or
point charge. The grading matters as much as the size: a patch size that jumps between
neighbours, or a refined zone that stops where the surfaces still interact strongly, costs
more accuracy than the refinement gains. A patch is a curved triangle: the projection of a flat
triangle onto the surface; its collocation point is the projected centroid, with the exact
normal and mean curvature there; its charge sits at the three points of the 3-point rule for
every sum (kernels/near_field.py), and the areas of a coarse patch's children sum to its own.
"""

from __future__ import annotations

import hashlib
import itertools
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from edem_cli.kernels.bisection import refine as bisect_mesh
from edem_cli.kernels.near_field import gauss_points
from edem_cli.kernels.quaternion import rotation_matrices
from edem_cli.mesh import ShapeMesh, shape_mesh, target_patch_count
from edem_cli.mesh.geometry import (
    ellipsoid_mean_curvature,
    flat_areas,
    project_to_ellipsoid,
    subdivide,
    unit_normal,
)

NEAR_SIZE = 0.04
"""Patch size at contact, as a fraction of the body's smallest semi-axis."""
NEAR_SLOPE = 0.15
"""Growth of the patch size with the distance to the nearest other body (dimensionless)."""
QUERY_CHUNK = 100_000
"""Centres per k-d query of near_pairs (its memory grows with the pairs of a chunk)."""
THREADED_QUERY = 10_000
"""A k-d query of near_pairs with this many centres or more runs on every core."""
MAX_PATCHES_PER_BODY = 40_000
"""Refinement of one body stops here (a very close point charge could ask for more)."""


@dataclass(frozen=True)
class Bodies:
    """The particles that take part, by kind, and their meshes (normalised: smallest semi-axis
    1). meshed (B,) and point (K,) are particle indices; shape (B,) indexes `meshes`; scale
    (B,) m is the smallest semi-axis; coarse_start (B + 1,) delimits each meshed body's coarse
    patches in the global coarse vector; kt (B,) is kappa_p / kappa_m; point_radius (K,) m
    the point charges' radii."""

    meshed: np.ndarray
    point: np.ndarray
    meshes: tuple[ShapeMesh, ...]
    shape: np.ndarray
    scale: np.ndarray
    kt: np.ndarray
    coarse_start: np.ndarray
    point_radius: np.ndarray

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


def coarse_patch_count(semi_axes, charge, permittivity, medium_permittivity, per_unit_sphere):
    """Patches of all meshed bodies before local refinement, without meshing: each distinct
    normalised shape's mesh.target_patch_count times its bodies."""
    meshed, _ = participants(semi_axes, charge, permittivity, medium_permittivity)
    if not meshed.size:
        return 0
    shapes, count = np.unique(
        semi_axes[meshed] / semi_axes[meshed].min(axis=1, keepdims=True),
        axis=0,
        return_counts=True,
    )
    return int(sum(n * target_patch_count(s, per_unit_sphere) for s, n in zip(shapes, count)))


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
        point_radius=semi_axes[point, 0].copy(),
    )


@dataclass(frozen=True)
class FramePatches:
    """The same patches in their body's particle frame, normalised to a smallest semi-axis of
    1: centre, normal (M, 3), area, curvature (M,), corners (M, 3, 3), and the 3-point rule's
    points source (M, 3, 3)."""

    centre: np.ndarray
    normal: np.ndarray
    area: np.ndarray
    curvature: np.ndarray
    corners: np.ndarray
    source: np.ndarray


@dataclass(frozen=True)
class Patches:
    """The patches of one solve, stored body by body (SI, inertial frame).

    position, normal (M, 3): collocation points and their outward normals; area (M,) m^2;
    self_term (M,) = H sqrt(a/pi)/4, the principal-value normal field of a patch's own
    uniform charge per unit density (docs/physics.md section 5.4); body (M,) meshed-body
    index, body_start (B + 1,); parent (M,) the coarse patch each patch is (or is a child
    of); refined (B,) whether a body's patches differ from its coarse mesh; kbar =
    (kt + 1)/2 and dkappa = 1 - kt (M,); free_density (M,) C/m^2, the body's free charge
    spread uniformly; source (3 M, 3) m the 3-point rule's points, patch by patch, each
    carrying a third of the patch's charge; size (M,) m, sqrt(4 a / sqrt 3); frame: the same
    patches in the normalised particle frame; pattern: a key of the refinement (equal keys,
    equal patch sets)."""

    position: np.ndarray
    normal: np.ndarray
    area: np.ndarray
    self_term: np.ndarray
    body: np.ndarray
    body_start: np.ndarray
    parent: np.ndarray
    refined: np.ndarray
    kbar: np.ndarray
    dkappa: np.ndarray
    free_density: np.ndarray
    source: np.ndarray
    size: np.ndarray
    frame: FramePatches
    pattern: bytes = b""

    @property
    def count(self) -> int:
        return self.area.size

    @property
    def source_start(self) -> np.ndarray:
        """(B + 1,) where each body's sources begin (three per patch)."""
        return 3 * self.body_start


def bounding_radius(bodies: Bodies) -> np.ndarray:
    """(B,) m: each meshed body's largest semi-axis."""
    return (
        bodies.scale * np.array([m.semi_axes.max() for m in bodies.meshes])[bodies.shape]
        if bodies.meshes
        else np.zeros(0)
    )


def _triangle_geometry(corners: np.ndarray, semi: np.ndarray):
    """Collocation points (projected centroids), normals, curved areas (4 projected pieces,
    flat) and mean curvatures of triangles with corners (T, 3, 3) on the shape `semi`."""
    centre = project_to_ellipsoid(corners.mean(axis=1), semi)
    count = corners.shape[0]
    pieces = subdivide(corners.reshape(-1, 3), np.arange(3 * count).reshape(-1, 3), semi, 2)
    return (
        centre,
        unit_normal(centre, semi),
        flat_areas(pieces).sum(axis=1),
        ellipsoid_mean_curvature(centre, semi),
    )


def _influences(bodies: Bodies, b: int, position, rotation, radius, reach):
    """The other bodies and point charges within `reach` (m) of body b's bounding sphere, in
    b's normalised frame: quadrics (K, 3, 3) and centres (K, 3), points (L, 4) (x, y, z,
    radius)."""
    meshed = bodies.meshed
    centre_b, rot_b, s_b = position[meshed[b]], rotation[b], bodies.scale[b]
    quadric, centre = [], []
    others = np.flatnonzero(
        np.linalg.norm(position[meshed] - centre_b, axis=1) < radius[b] + radius + reach
    )
    for c in others[others != b]:
        semi_c = bodies.meshes[bodies.shape[c]].semi_axes * bodies.scale[c]
        m_c = rotation[c].T @ np.diag(1.0 / semi_c**2) @ rotation[c]
        quadric.append(s_b**2 * rot_b @ m_c @ rot_b.T)
        centre.append(rot_b @ (position[meshed[c]] - centre_b) / s_b)
    points = []
    for k, p in enumerate(bodies.point):
        if np.linalg.norm(position[p] - centre_b) < radius[b] + bodies.point_radius[k] + reach:
            points.append(
                np.append(rot_b @ (position[p] - centre_b) / s_b, bodies.point_radius[k] / s_b)
            )
    return (
        np.array(quadric).reshape(-1, 3, 3),
        np.array(centre).reshape(-1, 3),
        np.array(points).reshape(-1, 4),
    )


def _body_patches(bodies: Bodies, b: int, refine_with):
    """Normalised-frame (corners, parent-in-body) of body b's patches: its coarse mesh, refined
    when refine_with = (quadrics, centres, points) has any influence."""
    mesh = bodies.meshes[bodies.shape[b]]
    coarse_corners = mesh.vertices[mesh.triangles]
    local = np.arange(mesh.triangles.shape[0])
    if refine_with is None or (refine_with[0].shape[0] == 0 and refine_with[2].shape[0] == 0):
        return coarse_corners, local, False
    vertices, triangles, parent, _ = bisect_mesh(
        mesh.vertices,
        mesh.triangles,
        mesh.semi_axes,
        *refine_with,
        NEAR_SIZE,
        NEAR_SLOPE,
        1e30,  # no cap: the size grows with the distance
        MAX_PATCHES_PER_BODY,
    )
    if triangles.shape[0] == mesh.triangles.shape[0]:
        return coarse_corners, local, False
    return vertices[triangles], parent, True


def build_patches(
    bodies: Bodies,
    position: np.ndarray,
    quaternion: np.ndarray,
    charge: np.ndarray,
    refine: bool = True,
    memo: dict | None = None,
) -> Patches:
    """The patch set at the current positions (m) and orientations, refined near other bodies
    unless refine is False. `memo` keeps each shape's coarse geometry between calls."""
    if bodies.meshed.size == 0:
        empty, none = np.zeros((0, 3)), np.zeros(0)
        index = np.zeros(0, dtype=np.int64)
        no_triangles = np.zeros((0, 3, 3))
        frame = FramePatches(empty, empty, none, none, no_triangles, no_triangles)
        return Patches(
            empty, empty, none, none, index, np.zeros(1, dtype=np.int64), index,
            np.zeros(0, dtype=bool), none, none, none, empty, none, frame,
        )  # fmt: skip
    memo = {} if memo is None else memo
    rotation = rotation_matrices(quaternion[bodies.meshed])
    radius = bounding_radius(bodies)
    # beyond this distance from another body a coarse patch is never refined
    coarse_size = np.array([np.sqrt(4.0 / np.sqrt(3.0) * m.area.max()) for m in bodies.meshes])
    reach = bodies.scale * (coarse_size[bodies.shape] - NEAR_SIZE) / NEAR_SLOPE
    several = bodies.meshed.size + bodies.point.size > 1
    parts = []
    for b in range(bodies.meshed.size):
        influences = (
            _influences(bodies, b, position, rotation, radius, reach[b])
            if refine and several
            else None
        )
        corners, parent, refined = _body_patches(bodies, b, influences)
        mesh = bodies.meshes[bodies.shape[b]]
        key = ("coarse", int(bodies.shape[b]))
        if not refined and key in memo:
            geometry = memo[key]
        else:
            centre, normal, curved, curvature = _triangle_geometry(corners, mesh.semi_axes)
            # children share their parent's exact area in proportion to their curved areas
            share = curved / np.bincount(parent, weights=curved)[parent]
            area = mesh.area[parent] * share
            sources = gauss_points(np.ascontiguousarray(corners), 1.0 / mesh.semi_axes**2)
            geometry = (corners, centre, normal, area, curvature, sources)
            if not refined:
                memo[key] = geometry
        parts.append((geometry, bodies.coarse_start[b] + parent, refined))
    corners = np.concatenate([g[0] for g, _, _ in parts])
    centre = np.concatenate([g[1] for g, _, _ in parts])
    normal = np.concatenate([g[2] for g, _, _ in parts])
    unit_area = np.concatenate([g[3] for g, _, _ in parts])
    curvature = np.concatenate([g[4] for g, _, _ in parts])
    unit_sources = np.concatenate([g[5] for g, _, _ in parts])
    parent = np.concatenate([p for _, p, _ in parts])
    counts = np.array([g[1].shape[0] for g, _, _ in parts])
    body = np.repeat(np.arange(bodies.meshed.size), counts)
    refined = np.array([r for _, _, r in parts])
    s = bodies.scale[body]
    area = unit_area * s**2
    kt = bodies.kt[body]
    surface = np.bincount(body, weights=area, minlength=bodies.meshed.size)
    rot_t = np.transpose(rotation, (0, 2, 1))
    centres = position[bodies.meshed]
    source = centres[body][:, None, :] + s[:, None, None] * np.einsum(
        "mij,mqj->mqi", rot_t[body], unit_sources
    )
    pattern = hashlib.sha256(corners.tobytes() + parent.tobytes()).digest()
    return Patches(
        position=centres[body] + s[:, None] * np.einsum("mij,mj->mi", rot_t[body], centre),
        normal=np.einsum("mij,mj->mi", rot_t[body], normal),
        area=area,
        self_term=curvature / s * np.sqrt(area / np.pi) / 4.0,
        body=body,
        body_start=np.concatenate(([0], np.cumsum(counts))),
        parent=parent,
        refined=refined,
        kbar=(kt + 1.0) / 2.0,
        dkappa=1.0 - kt,
        free_density=(charge[bodies.meshed] / surface)[body],
        source=source.reshape(-1, 3),
        size=np.sqrt(4.0 / np.sqrt(3.0) * area),
        frame=FramePatches(centre, normal, unit_area, curvature, corners, unit_sources),
        pattern=pattern,
    )


def near_pairs(targets: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(K, 2) pairs (target i, patch j) with |targets_i - centres_j| < radii_j, sorted by
    (j, i): the pairs whose 3-point values the near corrections replace."""
    if targets.shape[0] == 0 or centres.shape[0] == 0:
        return np.zeros((0, 2), dtype=np.int64)
    tree = cKDTree(targets)
    parts = [np.zeros((0, 2), dtype=np.int64)]
    # in chunks of centres: the query's lists of Python integers take about 40 bytes a pair
    for lo in range(0, centres.shape[0], QUERY_CHUNK):
        part = slice(lo, lo + QUERY_CHUNK)
        # threads only pay for large queries: starting them costs milliseconds a call
        workers = -1 if centres[part].shape[0] >= THREADED_QUERY else 1
        hits = tree.query_ball_point(
            centres[part], radii[part], return_sorted=True, workers=workers
        )
        counts = np.fromiter(map(len, hits), dtype=np.int64, count=len(hits))
        total = int(counts.sum())
        target = np.fromiter(itertools.chain.from_iterable(hits), dtype=np.int64, count=total)
        patch = np.repeat(np.arange(lo, lo + len(hits)), counts)
        parts.append(np.column_stack((target, patch)))
    return np.concatenate(parts)
