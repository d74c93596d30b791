"""Closed forms on the ellipsoid P(x) = x^2/a^2 + y^2/b^2 + z^2/c^2 - 1 = 0 (particle frame).

Surface area, projection onto the surface, exact normals and mean curvature, the patch-count
rule, and the barycentric subdivision of surface triangles shared by the area weights and the
near-field quadrature. Lengths in metres (or any unit, consistently).
"""

from __future__ import annotations

import numpy as np
from scipy.special import elliprg

NEWTON_TOL = 1e-14
"""Projection stops when |P| < NEWTON_TOL (P is dimensionless, about twice the relative
distance to the surface)."""


def check_semi_axes(semi_axes) -> np.ndarray:
    """Semi-axes as a (3,) float64 array; a ValueError names a bad value."""
    semi = np.asarray(semi_axes, dtype=np.float64)
    if semi.shape != (3,) or not np.all(np.isfinite(semi)) or np.any(semi <= 0.0):
        raise ValueError(f"semi_axes must be three positive finite lengths, got {semi_axes!r}")
    return semi


def ellipsoid_surface_area(semi_axes) -> float:
    """Exact surface area (m^2): S = 4 pi a b c R_G(1/a^2, 1/b^2, 1/c^2), with R_G Carlson's
    completely symmetric elliptic integral of the second kind (Carlson 1995, Numer. Algorithms
    10:13; DLMF 19.33.1). Sphere: R_G(x, x, x) = sqrt(x), S = 4 pi R^2."""
    a, b, c = check_semi_axes(semi_axes)
    return float(4.0 * np.pi * a * b * c * elliprg(1.0 / a**2, 1.0 / b**2, 1.0 / c**2))


def project_to_ellipsoid(points, semi_axes) -> np.ndarray:
    """Points (n, 3) m moved onto P = 0 by Newton steps along the gradient,
    x <- x - P grad P / |grad P|^2 (the DistMesh projection; Persson & Strang 2004, SIAM Rev.
    46:329), until |P| < NEWTON_TOL, i.e. to ~1e-14 relative. Quadratic convergence:
    two or three steps from a flat-triangle point. The centre (no gradient) is an error."""
    inv2 = 1.0 / check_semi_axes(semi_axes) ** 2
    p = np.array(points, dtype=np.float64).reshape(-1, 3)
    for _ in range(60):
        g = p * inv2  # grad P / 2
        f = np.einsum("ij,ij->i", p, g) - 1.0
        if np.max(np.abs(f), initial=0.0) < NEWTON_TOL:
            break
        g2 = np.einsum("ij,ij->i", g, g)
        if np.any(g2 == 0.0):
            raise ValueError("project_to_ellipsoid: a point sits at the centre (no gradient)")
        p -= (0.5 * f / g2)[:, None] * g
    return p


def unit_normal(points: np.ndarray, semi: np.ndarray) -> np.ndarray:
    """Exact outward unit normal grad P / |grad P| (n, 3) at surface points (n, 3)."""
    g = points / semi**2
    return g / np.linalg.norm(g, axis=1)[:, None]


def ellipsoid_mean_curvature(points, semi_axes) -> np.ndarray:
    """Mean curvature H = (k1 + k2)/2 > 0 (1/m) at surface points (n, 3) m:
    H = h^3 (a^2 + b^2 + c^2 - x^2 - y^2 - z^2) / (2 a^2 b^2 c^2), h = 1/|(x/a^2, y/b^2, z/c^2)|
    the distance from the centre to the tangent plane. It is the implicit-surface formula
    H = (|grad P|^2 tr Hess P - grad P . Hess P grad P) / (2 |grad P|^3) (Goldman 2005, Comput.
    Aided Geom. Des. 22:632) simplified on P = 0. Sphere of radius R: h = R, H = 1/R; at the
    vertex (a, 0, 0): H = a (1/b^2 + 1/c^2) / 2."""
    semi = check_semi_axes(semi_axes)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    h = 1.0 / np.linalg.norm(p / semi**2, axis=1)
    return h**3 * (np.sum(semi**2) - np.einsum("ij,ij->i", p, p)) / (2.0 * np.prod(semi) ** 2)


def target_patch_count(semi_axes, patches_per_unit_sphere) -> int:
    """Triangle count T = n (a b + b c + c a) / (3 s^2), s the smallest semi-axis, rounded to an
    even integer (a closed triangulation of V nodes has T = 2 V - 4) and at least 4. The area
    proxy (ab + bc + ca)/3 reproduces the draft's Table 1, made by DistMesh whose initial
    isosurface counts grid crossings: n = 956 and b = c = 1, a = 1..8 give 956, 1594, 2230,
    2868, 3506, 4142, 4780, 5418 against 956, 1564, 2204, 2812, 3516, 4092, 4732, 5340."""
    semi = check_semi_axes(semi_axes)
    if not np.isfinite(patches_per_unit_sphere) or patches_per_unit_sphere <= 0:
        raise ValueError(
            f"patches_per_unit_sphere must be positive, got {patches_per_unit_sphere!r}"
        )
    a, b, c = semi / semi.min()
    t = patches_per_unit_sphere * (a * b + b * c + c * a) / 3.0
    return max(4, 2 * int(np.floor(t / 2.0 + 0.5)))


def subdivide(
    vertices: np.ndarray, triangles: np.ndarray, semi: np.ndarray, levels: int
) -> np.ndarray:
    """Corners (T, 4**levels, 3, 3) of the sub-triangles of each surface triangle after
    `levels` rounds of midpoint subdivision: the barycentric lattice i/n, n = 2**levels, is
    projected onto the surface (each lattice point once), then gathered per sub-triangle.
    Sub-triangles keep the orientation of their parent."""
    n = 2**levels
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    inside = i + j <= n
    index = np.full((n + 1, n + 1), -1)
    index[inside] = np.arange(np.count_nonzero(inside))
    bary = np.column_stack((n - i[inside] - j[inside], i[inside], j[inside])) / n
    lattice = np.einsum("pv,tvd->tpd", bary, vertices[triangles])
    lattice = project_to_ellipsoid(lattice.reshape(-1, 3), semi).reshape(lattice.shape)
    i, j = i[:n, :n].ravel(), j[:n, :n].ravel()
    up, down = i + j <= n - 1, i + j <= n - 2  # n(n+1)/2 + n(n-1)/2 = n^2
    sub = np.concatenate(
        (
            np.column_stack((index[i, j], index[i + 1, j], index[i, j + 1]))[up],
            np.column_stack((index[i + 1, j], index[i + 1, j + 1], index[i, j + 1]))[down],
        )
    )
    return lattice[:, sub]


def flat_areas(corners: np.ndarray) -> np.ndarray:
    """Areas (...) of flat triangles with corners (..., 3, 3)."""
    return 0.5 * np.linalg.norm(
        np.cross(corners[..., 1, :] - corners[..., 0, :], corners[..., 2, :] - corners[..., 0, :]),
        axis=-1,
    )
