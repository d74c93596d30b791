"""Ellipsoid surface meshes for the boundary-element solver (docs/physics.md section 6).

One mesh per distinct shape x^2/a^2 + y^2/b^2 + z^2/c^2 = 1, in the particle frame, made
DistMesh-style (Persson & Strang 2004; see distmesh.py). Each triangle is one patch: its
collocation point is the centroid projected onto the true surface, its normal is exact there,
and the patch areas sum to the exact surface area (Carlson's R_G; see geometry.py).

A shape is meshed normalised (smallest semi-axis 1), then scaled, so meshes are scale-invariant.
Normalised meshes are cached in memory and, when a folder is given, on disk (one .npz per shape,
written atomically). Same inputs, same bits: no random draws, sums in a fixed order.
"""

from __future__ import annotations

import os
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from edem_cli.mesh import distmesh
from edem_cli.mesh.geometry import (
    check_semi_axes,
    ellipsoid_mean_curvature,
    ellipsoid_surface_area,
    flat_areas,
    project_to_ellipsoid,
    subdivide,
    target_patch_count,
    unit_normal,
)

__all__ = [
    "AREA_LEVELS",
    "FORMAT_VERSION",
    "ShapeMesh",
    "clear_memory_cache",
    "ellipsoid_mean_curvature",
    "ellipsoid_surface_area",
    "project_to_ellipsoid",
    "refined_patch_points",
    "shape_mesh",
    "target_patch_count",
]

FORMAT_VERSION = 1
"""Version of the on-disk cache format; a file of any other version is rebuilt."""
AREA_LEVELS = 2
"""Patch areas come from 4**AREA_LEVELS projected sub-triangles per patch (see shape_mesh)."""

_MEMORY_CACHE: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


@dataclass(frozen=True)
class ShapeMesh:
    """Surface mesh of one ellipsoid in its particle frame (SI units; arrays are read-only).

    semi_axes (3,) m; vertices (V, 3) m on the surface; triangles (T, 3) int64, counter-clockwise
    seen from outside (T = 2 V - 4); per patch: centre (T, 3) m, the triangle centroid projected
    onto the surface; normal (T, 3), the exact outward unit normal grad P / |grad P| at centre;
    area (T,) m^2, summing to the exact surface area; mean_curvature (T,) 1/m, H = (k1 + k2)/2
    > 0 at centre.
    """

    semi_axes: np.ndarray
    vertices: np.ndarray
    triangles: np.ndarray
    centre: np.ndarray
    normal: np.ndarray
    area: np.ndarray
    mean_curvature: np.ndarray


def _area_fractions(vertices: np.ndarray, triangles: np.ndarray, semi: np.ndarray) -> np.ndarray:
    """Each patch's share of the curved surface: flat areas of its 4**AREA_LEVELS sub-triangles
    projected onto the surface, summed and normalised. Plain flat areas undercount strongly
    curved patches (a prolate tip) more than flat ones, which biases moments such as
    sum x n_x a = volume by 1% at a = 8; this cuts the bias tenfold."""
    curved = flat_areas(subdivide(vertices, triangles, semi, AREA_LEVELS)).sum(axis=1)
    return curved / curved.sum()


def _finish(
    semi: np.ndarray, unit_vertices: np.ndarray, triangles: np.ndarray, fractions: np.ndarray
) -> ShapeMesh:
    """Scale a normalised mesh by the smallest semi-axis and derive the patch quantities."""
    vertices = project_to_ellipsoid(unit_vertices * semi.min(), semi)  # rounding-level touch
    centre = project_to_ellipsoid(vertices[triangles].mean(axis=1), semi)
    arrays = {
        "semi_axes": semi.copy(),
        "vertices": vertices,
        "triangles": triangles,
        "centre": centre,
        "normal": unit_normal(centre, semi),
        "area": fractions * ellipsoid_surface_area(semi),
        "mean_curvature": ellipsoid_mean_curvature(centre, semi),
    }
    for value in arrays.values():
        value.setflags(write=False)  # shared through the cache
    return ShapeMesh(**arrays)


def _cache_file(cache_dir: Path, key: tuple) -> Path:
    (a, b, c), count = key
    return cache_dir / f"ellipsoid_{a:.12g}_{b:.12g}_{c:.12g}_T{count}.npz"


def _read_cache(path: Path, key: tuple) -> tuple[np.ndarray, np.ndarray] | None:
    """The normalised (vertices, triangles) stored for key, or None if the file is missing,
    unreadable, of another format version or for another shape or count."""
    try:
        with np.load(path, allow_pickle=False) as data:
            version, axes = int(data["format_version"]), data["semi_axes"]
            vertices, triangles = data["vertices"], data["triangles"]
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None
    count = key[1]
    if (
        version != FORMAT_VERSION
        or not np.array_equal(axes, key[0])
        or vertices.shape != (count // 2 + 2, 3)
        or vertices.dtype != np.float64
        or triangles.shape != (count, 3)
        or triangles.dtype != np.int64
        or not np.all(np.isfinite(vertices))
        or triangles.min() < 0
        or triangles.max() >= len(vertices)
    ):
        return None
    return vertices, triangles


def _write_cache(path: Path, key: tuple, vertices: np.ndarray, triangles: np.ndarray) -> None:
    """Write atomically: a temporary file in the same folder, then os.replace."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(
                fh,
                format_version=FORMAT_VERSION,
                semi_axes=np.array(key[0]),
                vertices=vertices,
                triangles=triangles,
            )
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def shape_mesh(semi_axes, patches_per_unit_sphere=956, cache_dir=None) -> ShapeMesh:
    """Surface mesh of the ellipsoid semi_axes (3,) m with target_patch_count(semi_axes,
    patches_per_unit_sphere) patches (DistMesh; Persson & Strang 2004).

    The shape is meshed normalised (key: semi_axes / min(semi_axes) rounded to 12 significant
    digits, and the count), then scaled. Patch areas: each patch's share of the curved area
    (its 4**AREA_LEVELS sub-triangles projected onto the surface) times the exact surface area.
    Normalised meshes are cached in memory and, if cache_dir is given, as one .npz per shape
    there; a corrupt or mismatching file is ignored and rewritten."""
    semi = check_semi_axes(semi_axes)
    unit = tuple(float(f"{x:.12g}") for x in semi / semi.min())
    key = (unit, target_patch_count(unit, patches_per_unit_sphere))
    if key not in _MEMORY_CACHE:
        path = None if cache_dir is None else _cache_file(Path(cache_dir), key)
        stored = None if path is None else _read_cache(path, key)
        if stored is None:
            stored = distmesh.relax(np.array(unit), key[1] // 2 + 2)
            if path is not None:
                _write_cache(path, key, *stored)
        entry = (*stored, _area_fractions(*stored, np.array(unit)))
        for value in entry:
            value.setflags(write=False)
        _MEMORY_CACHE[key] = entry
    return _finish(semi, *_MEMORY_CACHE[key])


def clear_memory_cache() -> None:
    """Forget the in-memory meshes (files in a cache folder are kept)."""
    _MEMORY_CACHE.clear()


def refined_patch_points(mesh: ShapeMesh, levels: int) -> tuple[np.ndarray, np.ndarray]:
    """Near-field quadrature on each patch: 4**levels sub-triangles by midpoint subdivision
    (corners on the barycentric lattice i/2**levels, projected onto the surface). Returns
    points (T, 4**levels, 3) m, the sub-triangle centroids projected onto the surface, and
    weights (T, 4**levels) m^2, the sub-triangles' flat areas scaled so that each row sums to
    mesh.area[t]. levels = 0 gives (centre, area)."""
    if isinstance(levels, bool) or int(levels) != levels or levels < 0:
        raise ValueError(f"levels must be a non-negative integer, got {levels!r}")
    corners = subdivide(mesh.vertices, mesh.triangles, mesh.semi_axes, int(levels))
    t, m = corners.shape[:2]
    points = project_to_ellipsoid(corners.mean(axis=2).reshape(-1, 3), mesh.semi_axes)
    flat = flat_areas(corners)
    return points.reshape(t, m, 3), flat * (mesh.area / flat.sum(axis=1))[:, None]
