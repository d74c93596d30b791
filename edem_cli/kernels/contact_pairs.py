"""Per-pair contact kernels and the deterministic per-particle gather.

Pairs are processed in parallel (each pair writes only its own slots); forces and torques are
then summed per particle in the fixed order of the pair list (DESIGN.md rule 8), so the result
does not depend on the thread count. Force on i is F, on j exactly -F, both applied at the
common contact point x_C: M_i = (x_C - x_i) x F, M_j = (x_C - x_j) x (-F) (PHYSICS.md sec. 3).
"""

import numpy as np
from numba import njit, prange

from edem_cli.kernels.ellipsoid_pair import (OVERLAPPING, PATHOLOGICAL, SEPARATED,
                                             mean_curvature, pair_contact)
from edem_cli.kernels.hertz import contact_force
from edem_cli.kernels.quaternion import rotation_rows


@njit(cache=True, inline="always")
def _support(q, s, n):
    """Half-width |diag(s) R(q) n| of an ellipsoid along the unit direction n (m)."""
    r = rotation_rows(q)
    p0 = s[0] * (r[0] * n[0] + r[1] * n[1] + r[2] * n[2])
    p1 = s[1] * (r[3] * n[0] + r[4] * n[1] + r[5] * n[2])
    p2 = s[2] * (r[6] * n[0] + r[7] * n[1] + r[8] * n[2])
    return np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)


@njit(cache=True, inline="always")
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True)
def _pair_forces_range(lo, hi, pairs, position, quaternion, velocity, omega_in, semi_axes,
                       bounding, is_sphere, mass, material, e_star, g_star, box_length,
                       periodic, alpha, mu, dt, model, tau1, tau2, history, force, arm_i,
                       arm_j, energy, overlap, status):
    """Contact forces of the candidate pairs lo..hi-1 of `pairs` (P, 2).

    In: positions (N, 3) m, quaternions (N, 4), velocities (N, 3) m/s, inertial angular
    velocities (N, 3) rad/s, semi-axes (N, 3) m, bounding radii (N,) m, is_sphere (N,),
    masses (N,) kg, material indices (N,), E* and G* tables (M, M) Pa (stiffness scale
    applied), box (3,) and periodic (3,) for the minimum image, alpha, mu, dt s, friction model.
    In/out per pair: tau1, tau2 (warm starts), history (P, 3) m.
    Out per pair: force on i (P, 3) N, lever arms x_C - x_i and x_C - x_j (P, 3) m, elastic
    energy (P,) J, overlap (P,) m, status (P,) (OVERLAPPING, SEPARATED, PATHOLOGICAL)."""
    for p in range(lo, hi):
        i, j = pairs[p, 0], pairs[p, 1]
        d0 = position[j, 0] - position[i, 0]
        d1 = position[j, 1] - position[i, 1]
        d2 = position[j, 2] - position[i, 2]
        if periodic[0]:
            d0 -= box_length[0] * np.round(d0 / box_length[0])
        if periodic[1]:
            d1 -= box_length[1] * np.round(d1 / box_length[1])
        if periodic[2]:
            d2 -= box_length[2] * np.round(d2 / box_length[2])
        dist = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        state = SEPARATED
        delta = 0.0
        n = (0.0, 0.0, 0.0)
        mid = (0.0, 0.0, 0.0)
        h1 = h2 = r_star = 0.0
        if dist < bounding[i] + bounding[j] and dist > 0.0:
            inv = 1.0 / dist
            e = (d0 * inv, d1 * inv, d2 * inv)
            if is_sphere[i] and is_sphere[j]:
                delta = bounding[i] + bounding[j] - dist
                state = OVERLAPPING
                n = e
                reach = bounding[i] - 0.5 * delta
                mid = (reach * e[0], reach * e[1], reach * e[2])
                h1 = 1.0 / bounding[i]
                h2 = 1.0 / bounding[j]
                r_star = bounding[i] * bounding[j] / (bounding[i] + bounding[j])
            elif (_support(quaternion[i], semi_axes[i], e)
                  + _support(quaternion[j], semi_axes[j], e)) > dist:
                # Centre-line projections overlap: run the exact test (ellipsoid_pair).
                # Tuples, not array views: no reference counting per call.
                state, delta, n, mid, h1, h2, t1, t2 = pair_contact(
                    (quaternion[i, 0], quaternion[i, 1], quaternion[i, 2], quaternion[i, 3]),
                    (semi_axes[i, 0], semi_axes[i, 1], semi_axes[i, 2]),
                    (quaternion[j, 0], quaternion[j, 1], quaternion[j, 2], quaternion[j, 3]),
                    (semi_axes[j, 0], semi_axes[j, 1], semi_axes[j, 2]), (d0, d1, d2),
                    tau1[p], tau2[p])
                tau1[p] = t1
                tau2[p] = t2
                r_star = 1.0 / (h1 + h2)
        elif dist == 0.0:
            state = PATHOLOGICAL
        status[p] = state
        overlap[p] = delta
        if state != OVERLAPPING:
            for k in range(3):
                history[p, k] = 0.0
                force[p, k] = 0.0
                arm_i[p, k] = 0.0
                arm_j[p, k] = 0.0
            energy[p] = 0.0
            continue
        arm_j0, arm_j1, arm_j2 = mid[0] - d0, mid[1] - d1, mid[2] - d2
        wi = (omega_in[i, 0], omega_in[i, 1], omega_in[i, 2])
        wj = (omega_in[j, 0], omega_in[j, 1], omega_in[j, 2])
        ci = _cross(wi, mid)
        cj = _cross(wj, (arm_j0, arm_j1, arm_j2))
        v_rel = (velocity[i, 0] + ci[0] - velocity[j, 0] - cj[0],
                 velocity[i, 1] + ci[1] - velocity[j, 1] - cj[1],
                 velocity[i, 2] + ci[2] - velocity[j, 2] - cj[2])
        m_star = mass[i] * mass[j] / (mass[i] + mass[j])
        mi, mj = material[i], material[j]
        f, xi, u = contact_force(delta, n, v_rel, (history[p, 0], history[p, 1], history[p, 2]),
                                 r_star, e_star[mi, mj], g_star[mi, mj], m_star, alpha,
                                 mu, dt, model)
        for k in range(3):
            force[p, k] = f[k]
            history[p, k] = xi[k]
            arm_i[p, k] = mid[k]
        arm_j[p, 0] = arm_j0
        arm_j[p, 1] = arm_j1
        arm_j[p, 2] = arm_j2
        energy[p] = u


@njit(cache=True)
def _gather_range(lo, hi, start_i, order_i, start_j, order_j, force, arm_i, arm_j,
                  total_force, total_torque):
    """Per-particle sums, in pair-list order, of F (as i) and -F (as j) and their torques.
    start_*/order_*: CSR of the pairs in which a particle is the first / second member."""
    for n in range(lo, hi):
        f0 = f1 = f2 = t0 = t1 = t2 = 0.0
        for k in range(start_i[n], start_i[n + 1]):
            p = order_i[k]
            f = (force[p, 0], force[p, 1], force[p, 2])
            t = _cross((arm_i[p, 0], arm_i[p, 1], arm_i[p, 2]), f)
            f0 += f[0]
            f1 += f[1]
            f2 += f[2]
            t0 += t[0]
            t1 += t[1]
            t2 += t[2]
        for k in range(start_j[n], start_j[n + 1]):
            p = order_j[k]
            f = (-force[p, 0], -force[p, 1], -force[p, 2])
            t = _cross((arm_j[p, 0], arm_j[p, 1], arm_j[p, 2]), f)
            f0 += f[0]
            f1 += f[1]
            f2 += f[2]
            t0 += t[0]
            t1 += t[1]
            t2 += t[2]
        total_force[n, 0] = f0
        total_force[n, 1] = f1
        total_force[n, 2] = f2
        total_torque[n, 0] = t0
        total_torque[n, 1] = t1
        total_torque[n, 2] = t2


@njit(cache=True)
def _wall_forces_range(lo, hi, position, quaternion, velocity, omega_in, semi_axes, mass,
                       material, wall_point, wall_normal, wall_material, e_star, g_star, alpha,
                       mu, dt, model, history, total_force, total_torque, energy, depth_out):
    """Ellipsoid-plane contacts, added to total_force/total_torque (N, 3).

    The deepest point of the ellipsoid below a plane with unit normal n (into the allowed
    side) is x_c - R^T D^2 R n / |D R n| (D = diag(a, b, c)); the depth is
    |D R n| - n . (x_c - p); R* = 1/H at that point (the plane is flat); m* = m. The force acts
    midway between the deepest point and the plane. history (N, W, 3) m; E*, G* (M, Mw)."""
    for i in range(lo, hi):
        r = rotation_rows(quaternion[i])
        s = semi_axes[i]
        u_total = 0.0
        deepest = 0.0
        for w in range(wall_point.shape[0]):
            nw = (wall_normal[w, 0], wall_normal[w, 1], wall_normal[w, 2])
            rn = (r[0] * nw[0] + r[1] * nw[1] + r[2] * nw[2],
                  r[3] * nw[0] + r[4] * nw[1] + r[5] * nw[2],
                  r[6] * nw[0] + r[7] * nw[1] + r[8] * nw[2])
            support = np.sqrt((s[0] * rn[0]) ** 2 + (s[1] * rn[1]) ** 2 + (s[2] * rn[2]) ** 2)
            height = (nw[0] * (position[i, 0] - wall_point[w, 0])
                      + nw[1] * (position[i, 1] - wall_point[w, 1])
                      + nw[2] * (position[i, 2] - wall_point[w, 2]))
            depth = support - height
            if depth <= 0.0:
                history[i, w, 0] = 0.0
                history[i, w, 1] = 0.0
                history[i, w, 2] = 0.0
                continue
            deepest = max(deepest, depth)
            pp = (-s[0] * s[0] * rn[0] / support, -s[1] * s[1] * rn[1] / support,
                  -s[2] * s[2] * rn[2] / support)
            curvature = mean_curvature(pp, s)
            # Lever arm: deepest point (R^T pp) moved half the depth towards the plane.
            arm = (r[0] * pp[0] + r[3] * pp[1] + r[6] * pp[2] + 0.5 * depth * nw[0],
                   r[1] * pp[0] + r[4] * pp[1] + r[7] * pp[2] + 0.5 * depth * nw[1],
                   r[2] * pp[0] + r[5] * pp[1] + r[8] * pp[2] + 0.5 * depth * nw[2])
            wi = (omega_in[i, 0], omega_in[i, 1], omega_in[i, 2])
            c = _cross(wi, arm)
            v_rel = (velocity[i, 0] + c[0], velocity[i, 1] + c[1], velocity[i, 2] + c[2])
            mi, mw = material[i], wall_material[w]
            f, xi, u = contact_force(depth, (-nw[0], -nw[1], -nw[2]), v_rel,
                                     (history[i, w, 0], history[i, w, 1], history[i, w, 2]),
                                     1.0 / curvature, e_star[mi, mw], g_star[mi, mw], mass[i],
                                     alpha, mu, dt, model)
            t = _cross(arm, f)
            for k in range(3):
                history[i, w, k] = xi[k]
                total_force[i, k] += f[k]
                total_torque[i, k] += t[k]
            u_total += u
        energy[i] = u_total
        depth_out[i] = deepest


# Drivers. Each item writes only its own slots, so the parallel and serial loops give the
# same bits. Threads take contiguous chunks through a range function, so that the per-item
# code is inlined and arrays are not reference-counted per item; the serial drivers avoid
# thread start-up cost on small systems.
CHUNKS = 64


@njit(cache=True, parallel=True)
def pair_forces_parallel(*args):
    """_pair_forces_range over all pairs, in CHUNKS contiguous chunks over the threads."""
    n = args[0].shape[0]
    for c in prange(CHUNKS):
        _pair_forces_range(c * n // CHUNKS, (c + 1) * n // CHUNKS, *args)


@njit(cache=True)
def pair_forces_serial(*args):
    """_pair_forces_range over all pairs, one thread."""
    _pair_forces_range(0, args[0].shape[0], *args)


@njit(cache=True, parallel=True)
def gather_parallel(*args):
    """_gather_range over all particles, in CHUNKS contiguous chunks over the threads."""
    n = args[7].shape[0]
    for c in prange(CHUNKS):
        _gather_range(c * n // CHUNKS, (c + 1) * n // CHUNKS, *args)


@njit(cache=True)
def gather_serial(*args):
    """_gather_range over all particles, one thread."""
    _gather_range(0, args[7].shape[0], *args)


@njit(cache=True, parallel=True)
def wall_forces_parallel(*args):
    """_wall_forces_range over all particles, in CHUNKS contiguous chunks over the threads."""
    n = args[0].shape[0]
    for c in prange(CHUNKS):
        _wall_forces_range(c * n // CHUNKS, (c + 1) * n // CHUNKS, *args)


@njit(cache=True)
def wall_forces_serial(*args):
    """_wall_forces_range over all particles, one thread."""
    _wall_forces_range(0, args[0].shape[0], *args)
