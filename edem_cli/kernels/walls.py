"""Contact of an ellipsoid with an infinite plane wall: the one definition of its depth.

For a plane through p with unit normal n pointing into the allowed half-space, an ellipsoid
with centre x, rotation rows R and semi-axes D = diag(a, b, c) reaches below the plane by

    depth = |D R n| - n . (x - p)

(|D R n| is its support, the half-width along n); its deepest point is
x - R^T D^2 R n / |D R n|. Walls use the particle-pair contact law (kernels/hertz.py) with
R* = 1/H at the deepest point (the plane is flat) and m* = m.
"""

import numpy as np
from numba import njit

from edem_cli.kernels.ellipsoid_pair import mean_curvature
from edem_cli.kernels.hertz import contact_force
from edem_cli.kernels.quaternion import rotation_rows, to_body_frame, to_inertial_frame


@njit(cache=True, inline="always")
def wall_depth(x, r, s, point, normal):
    """(depth m, R n 3-tuple, support |D R n| m) of an ellipsoid (centre x, rotation rows r,
    semi-axes s, all tuples) against the plane (point, unit normal)."""
    rn = to_body_frame(r, normal)
    support = np.sqrt((s[0] * rn[0]) ** 2 + (s[1] * rn[1]) ** 2 + (s[2] * rn[2]) ** 2)
    height = (
        normal[0] * (x[0] - point[0])
        + normal[1] * (x[1] - point[1])
        + normal[2] * (x[2] - point[2])
    )
    return support - height, rn, support


@njit(cache=True, inline="always")
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True, inline="always")
def wall_contact(x, r, s, v, w, point, normal, xi, constants, mass, dt, model):
    """Contact of one ellipsoid with one plane. Tuples in: centre x (m), rotation rows r,
    semi-axes s (m), velocity v (m/s), inertial angular velocity w (rad/s), a point of the
    plane (m), its unit normal (into the allowed side), the contact's history (HISTORY-tuple,
    kernels/hertz.py); the law's numbers of the particle's and the wall's materials
    (kernels/hertz.py pair_law).

    The force acts midway between the deepest point and the plane. Returns (depth m,
    force N, torque N m, new history, elastic energy J); with depth <= 0 there is no
    contact and force, torque, history and energy are zero."""
    depth, rn, support = wall_depth(x, r, s, point, normal)
    f = (0.0, 0.0, 0.0)
    t = (0.0, 0.0, 0.0)
    history = (0.0, 0.0, 0.0, 0.0)
    u = 0.0
    if depth > 0.0:
        pp = (
            -s[0] * s[0] * rn[0] / support,
            -s[1] * s[1] * rn[1] / support,
            -s[2] * s[2] * rn[2] / support,
        )
        curvature = mean_curvature(pp, s)
        # Lever arm: deepest point (R^T pp) moved half the depth towards the plane.
        deepest = to_inertial_frame(r, pp)
        arm = (
            deepest[0] + 0.5 * depth * normal[0],
            deepest[1] + 0.5 * depth * normal[1],
            deepest[2] + 0.5 * depth * normal[2],
        )
        c = _cross(w, arm)
        v_rel = (v[0] + c[0], v[1] + c[1], v[2] + c[2])
        f, history, u, _ = contact_force(
            depth,
            (-normal[0], -normal[1], -normal[2]),
            v_rel,
            xi,
            1.0 / curvature,
            constants,
            mass,
            dt,
            model,
        )
        t = _cross(arm, f)
    return depth, f, t, history, u


@njit(cache=True)
def wall_penetration(semi_axes, quaternion, position, wall_point, wall_normal):
    """Depth (m) by which each ellipsoid (N,) crosses one plane (point (3,), UNIT normal (3,)
    into the allowed half-space); negative when clear of it."""
    depth = np.empty(position.shape[0])
    point = (wall_point[0], wall_point[1], wall_point[2])
    normal = (wall_normal[0], wall_normal[1], wall_normal[2])
    for n in range(position.shape[0]):
        r = rotation_rows((quaternion[n, 0], quaternion[n, 1], quaternion[n, 2], quaternion[n, 3]))
        depth[n] = wall_depth(
            (position[n, 0], position[n, 1], position[n, 2]),
            r,
            (semi_axes[n, 0], semi_axes[n, 1], semi_axes[n, 2]),
            point,
            normal,
        )[0]
    return depth
