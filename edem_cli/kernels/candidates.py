"""Tightening of the bounding-sphere candidate list for ellipsoids, and the motion bound that
keeps the tightened list valid between builds.

A pair whose bounding spheres come within the skin s of each other may still be far apart
if one of them is elongated: aligned ellipsoids side by side, or two long bodies crossing.
Along the unit centre line e of the build, the gap

    g = |d| - h_i(e) - h_j(e),   h(e) = |diag(a) R e| (the half-width, support function),

separates the two bodies whenever it is positive (e is a separating axis). A pair is dropped
at the build when g >= s. It stays apart as long as every particle's motion bound

    m = |x - x_ref| + 2 a_max sin(theta / 2),   sin^2(theta / 2) = 1 - (q . q_ref)^2,

stays below s / 2: the centre moves by |x - x_ref|, and a rotation by theta moves every surface
point by at most the chord 2 a_max sin(theta / 2), so along the fixed axis e the separation
shrinks by at most m_i + m_j <= s. The bounding-sphere pairs outside the list need only
|x - x_ref| <= s / 2, which m bounds too. Spheres do not change shape when they turn, so their
bound is the displacement alone (rotation_reach = 0).
"""

import numpy as np
from numba import njit, prange

from edem_cli.kernels.contact_pairs import half_width
from edem_cli.kernels.periodic import minimum_image_component
from edem_cli.kernels.quaternion import rotation_rows


@njit(cache=True, inline="always")
def _separation(position, i, j, k, box_length, inverse_box, periodic):
    """Component k of x_j - x_i (m), the minimum image on a periodic axis."""
    d = position[j, k] - position[i, k]
    return minimum_image_component(d, box_length[k], inverse_box[k]) if periodic[k] else d


@njit(cache=True, parallel=True)
def within_skin_along_centre_line(
    pairs, position, quaternion, semi_axes, is_sphere, skin, box_length, periodic
):
    """Per candidate pair (P, 2) of the bounding-sphere search, whether it is kept: True for
    a sphere pair (the bounding test is then exact), else whether the gap along the centre
    line (module docstring) is below skin (m). Positions (N, 3) m, quaternions (N, 4), semi-axes
    (N, 3) m, box (3,) and periodic (3,) for the minimum image. Returns (P,) bool; the pairs
    are independent, so they run on all threads."""
    keep = np.ones(pairs.shape[0], dtype=np.bool_)
    inverse_box = (1.0 / box_length[0], 1.0 / box_length[1], 1.0 / box_length[2])
    for p in prange(pairs.shape[0]):
        i, j = pairs[p, 0], pairs[p, 1]
        if is_sphere[i] and is_sphere[j]:
            continue
        d0 = _separation(position, i, j, 0, box_length, inverse_box, periodic)
        d1 = _separation(position, i, j, 1, box_length, inverse_box, periodic)
        d2 = _separation(position, i, j, 2, box_length, inverse_box, periodic)
        centre_line = (d0, d1, d2)
        dist2 = d0 * d0 + d1 * d1 + d2 * d2
        # half_width is homogeneous, h(d) = |d| h(e): g < skin reads as below, times |d|.
        reach = half_width(
            rotation_rows((quaternion[i, 0], quaternion[i, 1], quaternion[i, 2], quaternion[i, 3])),
            (semi_axes[i, 0], semi_axes[i, 1], semi_axes[i, 2]),
            centre_line,
        ) + half_width(
            rotation_rows((quaternion[j, 0], quaternion[j, 1], quaternion[j, 2], quaternion[j, 3])),
            (semi_axes[j, 0], semi_axes[j, 1], semi_axes[j, 2]),
            centre_line,
        )
        keep[p] = dist2 < reach + skin * np.sqrt(dist2)
    return keep


@njit(cache=True, inline="always")
def motion_squared(displacement_squared, q, q_ref, rotation_reach):
    """m^2 of the module docstring from |x - x_ref|^2 (m^2), the unit quaternions q and q_ref
    (4-tuples) and rotation_reach = 2 a_max (m; 0 for a sphere, whose m is the displacement).
    NaN in, NaN out (a list never built)."""
    if rotation_reach == 0.0:
        return displacement_squared
    # 1 - (q . q_ref)^2 by Lagrange's identity, |q|^2 |p|^2 - (q . p)^2 = sum_{k<l}
    # (q_k p_l - q_l p_k)^2: no cancellation for small angles, never below zero.
    p = q_ref
    sine2 = (
        (q[0] * p[1] - q[1] * p[0]) ** 2
        + (q[0] * p[2] - q[2] * p[0]) ** 2
        + (q[0] * p[3] - q[3] * p[0]) ** 2
        + (q[1] * p[2] - q[2] * p[1]) ** 2
        + (q[1] * p[3] - q[3] * p[1]) ** 2
        + (q[2] * p[3] - q[3] * p[2]) ** 2
    )
    bound = np.sqrt(displacement_squared) + rotation_reach * np.sqrt(sine2)
    return bound * bound


@njit(cache=True)
def max_motion_squared(
    position, quaternion, reference, reference_quaternion, rotation_reach, box_length, periodic
):
    """max_n m_n^2 (m^2) over the particles (motion_squared), minimum image on periodic axes;
    inf if any reference is NaN (never built)."""
    worst = 0.0
    inverse_box = (1.0 / box_length[0], 1.0 / box_length[1], 1.0 / box_length[2])
    for n in range(position.shape[0]):
        d2 = 0.0
        for k in range(3):
            d = position[n, k] - reference[n, k]
            if periodic[k]:
                d = minimum_image_component(d, box_length[k], inverse_box[k])
            d2 += d * d
        m2 = motion_squared(
            d2,
            (quaternion[n, 0], quaternion[n, 1], quaternion[n, 2], quaternion[n, 3]),
            (
                reference_quaternion[n, 0],
                reference_quaternion[n, 1],
                reference_quaternion[n, 2],
                reference_quaternion[n, 3],
            ),
            rotation_reach[n],
        )
        if not m2 <= worst:
            worst = m2 if m2 == m2 else np.inf
    return worst
