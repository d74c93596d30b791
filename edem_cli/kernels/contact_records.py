"""Per-contact records of the last force evaluation, for the trajectory's frames/contacts.

Read at a frame, never in the step loop: the pair kernel (kernels.contact_pairs) keeps each
pair's force on its second member and its overlap, the particle pass (kernels.step) each
wall's force on each particle (the one thing the step loop writes for these records, and
only with [output] contacts); the contact geometry (point, normal) is evaluated again here
from the same positions and orientations, starting from the level-surface parameters that
the pair kernel converged and stored. A record holds, for contact k: the contact point (m),
the unit normal n from body i to body j (for a wall, into the wall), the overlap (m), the
normal force F_n >= 0 (N) and the tangential force F_t on body i (N), so that the force on
i is -F_n n + F_t (kernels/hertz.py), and whether F_t is at the Coulomb limit mu F_n
(sliding).
"""

import numpy as np
from numba import njit

from edem_cli.kernels.contact_pairs import stored_rows
from edem_cli.kernels.ellipsoid_pair import pair_contact_inverse
from edem_cli.kernels.periodic import minimum_image_component
from edem_cli.kernels.quaternion import to_inertial_frame
from edem_cli.kernels.walls import wall_depth

AT_LIMIT = 1.0 - 1e-9
"""|F_t| >= AT_LIMIT mu F_n counts as at the Coulomb limit: the law scales F_t to mu F_n
exactly, and the split of the stored force into F_n and F_t rounds."""


@njit(cache=True, inline="always")
def _write(records, k, point, delta, f, n, mu):
    """Record k of `records` = (point (K, 3), normal (K, 3), overlap (K,), force_normal
    (K,), force_tangential (K, 3), sliding (K,)): the point and overlap, and the normal and
    tangential parts of the force f on body i (3-tuple) along the unit n."""
    f_n = -(f[0] * n[0] + f[1] * n[1] + f[2] * n[2])
    t0, t1, t2 = f[0] + f_n * n[0], f[1] + f_n * n[1], f[2] + f_n * n[2]
    for c in range(3):
        records[0][k, c] = point[c]
        records[1][k, c] = n[c]
    records[2][k] = delta
    records[3][k] = f_n
    records[4][k, 0], records[4][k, 1], records[4][k, 2] = t0, t1, t2
    limit = mu * f_n
    records[5][k] = limit > 0.0 and t0 * t0 + t1 * t1 + t2 * t2 >= (AT_LIMIT * limit) ** 2


@njit(cache=True)
def pair_records(
    touching,
    pairs,
    slot_j,
    second_force,
    overlap_in,
    position,
    rotation,
    semi_axes,
    inverse_semi_axes,
    bounding,
    is_sphere,
    tau1,
    tau2,
    box_length,
    periodic,
    material,
    mu,
    records,
):
    """Records 0..K-1 of the touching pairs `touching` (K,) (indices into the pair list
    (P, 2)), from the pair kernel's second_force (P, 3) at slot_j and overlap (P,), with
    positions (N, 3), rotation rows (N, 9), semi-axes and inverses (N, 3), bounding radii
    (N,), is_sphere (N,), warm starts tau1, tau2 (P,), box (3,) and periodic (3,), material
    (N,) and mu (M, M), into `records` (_write). Spheres: x_C = x_i + (R_i - delta/2) n;
    ellipsoids: the midpoint of the two deepest points (kernels.ellipsoid_pair), as in the
    force kernel."""
    for k in range(touching.shape[0]):
        p = touching[k]
        i, j = pairs[p, 0], pairs[p, 1]
        d = [position[j, c] - position[i, c] for c in range(3)]
        for c in range(3):
            if periodic[c]:
                d[c] = minimum_image_component(d[c], box_length[c], 1.0 / box_length[c])
        delta = overlap_in[p]
        if is_sphere[i] and is_sphere[j]:
            dist = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
            n = (d[0] / dist, d[1] / dist, d[2] / dist)
            along = bounding[i] - 0.5 * delta
            mid = (along * n[0], along * n[1], along * n[2])
        else:
            _, _, n, mid, _, _, _, _ = pair_contact_inverse(
                stored_rows(rotation, i),
                (semi_axes[i, 0], semi_axes[i, 1], semi_axes[i, 2]),
                (inverse_semi_axes[i, 0], inverse_semi_axes[i, 1], inverse_semi_axes[i, 2]),
                stored_rows(rotation, j),
                (semi_axes[j, 0], semi_axes[j, 1], semi_axes[j, 2]),
                (inverse_semi_axes[j, 0], inverse_semi_axes[j, 1], inverse_semi_axes[j, 2]),
                (d[0], d[1], d[2]),
                tau1[p],
                tau2[p],
            )
        q = slot_j[p]
        x_c = (position[i, 0] + mid[0], position[i, 1] + mid[1], position[i, 2] + mid[2])
        f = (-second_force[q, 0], -second_force[q, 1], -second_force[q, 2])
        _write(records, k, x_c, delta, f, n, mu[material[i], material[j]])


@njit(cache=True)
def wall_contacts(position, rotation, semi_axes, wall_point, wall_normal):
    """(K, 2) int64 (particle, wall) of every particle touching a wall (depth > 0, the
    wall force's own test), particle-major."""
    count, walls = position.shape[0], wall_point.shape[0]
    found = np.empty((count * walls, 2), np.int64)
    k = 0
    for n in range(count):
        x = (position[n, 0], position[n, 1], position[n, 2])
        r = stored_rows(rotation, n)
        s = (semi_axes[n, 0], semi_axes[n, 1], semi_axes[n, 2])
        for w in range(walls):
            p = (wall_point[w, 0], wall_point[w, 1], wall_point[w, 2])
            u = (wall_normal[w, 0], wall_normal[w, 1], wall_normal[w, 2])
            if wall_depth(x, r, s, p, u)[0] > 0.0:
                found[k, 0], found[k, 1] = n, w
                k += 1
    return found[:k]


@njit(cache=True)
def wall_records(
    touching,
    first_column,
    wall_load,
    position,
    rotation,
    semi_axes,
    wall_point,
    wall_normal,
    wall_material,
    material,
    mu,
    offset,
    records,
):
    """Records offset..offset + K - 1 of the (particle, wall) contacts `touching` (K, 2),
    from the particle pass's wall_load (N, first_column + 3 W): the point midway between the
    deepest point and the plane (kernels.walls), the normal -n_wall."""
    for k in range(touching.shape[0]):
        m, w = touching[k, 0], touching[k, 1]
        x = (position[m, 0], position[m, 1], position[m, 2])
        r = stored_rows(rotation, m)
        s = (semi_axes[m, 0], semi_axes[m, 1], semi_axes[m, 2])
        u = (wall_normal[w, 0], wall_normal[w, 1], wall_normal[w, 2])
        depth, rn, support = wall_depth(
            x, r, s, (wall_point[w, 0], wall_point[w, 1], wall_point[w, 2]), u
        )
        deepest = to_inertial_frame(
            r, (-s[0] * s[0] * rn[0] / support, -s[1] * s[1] * rn[1] / support,
                -s[2] * s[2] * rn[2] / support)
        )  # fmt: skip
        x_c = (x[0] + deepest[0] + 0.5 * depth * u[0], x[1] + deepest[1] + 0.5 * depth * u[1],
               x[2] + deepest[2] + 0.5 * depth * u[2])  # fmt: skip
        column = first_column + 3 * w
        f = (wall_load[m, column], wall_load[m, column + 1], wall_load[m, column + 2])
        _write(records, offset + k, x_c, depth, f, (-u[0], -u[1], -u[2]),
               mu[material[m], wall_material[w]])  # fmt: skip
