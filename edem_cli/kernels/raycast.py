"""Orthographic ray casting of ellipsoids into a depth-buffered image (edem render).

A pixel's ray x(t) = o + t d meets particle n where |D^-1 R (x(t) - c)| = 1, D = diag(a, b, c),
R = R(q) the passive rotation (docs/physics.md section 1): with p = D^-1 R (o - c) and
u = D^-1 R d, the nearer root of |p + t u|^2 = 1 is t = (-p.u - sqrt((p.u)^2 - |u|^2
(|p|^2 - 1))) / |u|^2. The surface normal there is R^T D^-2 x_p (the gradient of the
ellipsoid's quadratic form), and the pixel keeps the nearest hit. Only the pixels inside a
particle's projected bounding sphere are tested.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from edem_cli.kernels.quaternion import rotation_matrix


@njit(cache=True)
def cast(centres, quaternions, semi_axes, origin, right, up, direction, pixel, width, height):
    """Depth (along `direction`, m; inf where nothing is hit), particle index (-1) and unit
    normal (height, width, 3) of every pixel. The image plane passes through `origin` (its
    pixel (0, 0) corner) spanned by `right` and `up`, `pixel` m apart; rays go along
    `direction` (unit, normal to the plane)."""
    depth = np.full((height, width), np.inf)
    index = np.full((height, width), -1, dtype=np.int64)
    normal = np.zeros((height, width, 3))
    for n in range(centres.shape[0]):
        rotation = rotation_matrix(quaternions[n])
        reach = semi_axes[n].max()
        offset = centres[n] - origin
        column = offset @ right / pixel
        row = offset @ up / pixel
        first_column = max(int(np.floor(column - reach / pixel)), 0)
        last_column = min(int(np.ceil(column + reach / pixel)), width - 1)
        first_row = max(int(np.floor(row - reach / pixel)), 0)
        last_row = min(int(np.ceil(row + reach / pixel)), height - 1)
        u = (rotation @ direction) / semi_axes[n]
        uu = u @ u
        for i in range(first_row, last_row + 1):
            for j in range(first_column, last_column + 1):
                start = origin + (j + 0.5) * pixel * right + (i + 0.5) * pixel * up
                p = (rotation @ (start - centres[n])) / semi_axes[n]
                pu = p @ u
                discriminant = pu * pu - uu * (p @ p - 1.0)
                if discriminant < 0.0:
                    continue
                t = (-pu - np.sqrt(discriminant)) / uu
                if t >= depth[i, j]:
                    continue
                depth[i, j] = t
                index[i, j] = n
                body = (p + t * u) / semi_axes[n]  # D^-2 x_p, up to a factor
                g = rotation.T @ body
                normal[i, j] = g / np.sqrt(g @ g)
    return depth, index, normal
