"""The per-particle pass of a time step: everything between two pair-force evaluations.

Velocity Verlet with velocity-dependent contact forces (docs/physics.md section 1, stepper.py)
needs, per particle and with no coupling between particles,

    gather   F = sum of pair forces (pair-list order) + wall forces + electric force (held)
    close    v += dt/2 a,  Omega kicked by M         (completes step n)
    open     v += dt/2 a,  Omega kicked by M; drift x, q over dt   (starts step n + 1)
    frame    R(q) rows and the inertial angular velocity for the next pair evaluation;
             motion bound since the last list build (kernels.candidates); non-finite check.

One pass does any run of these (flags gather, close, open), so that the close kick of one
step and the open kick and drift of the next read each particle while it is in cache (a
chunk of particles at a time). The two kicks stay two separate updates, so a fused pass
gives the same bits as separate ones. The gathered forces go to memory (force_contact,
torque_contact, total_force, total_torque) only in a pass without open, the last of an
advance; within it the kicks take them from the gather.
"""

import numpy as np
from numba import njit, prange

from edem_cli.kernels import FUSED_MULTIPLY_ADD, argument_tuple
from edem_cli.kernels.candidates import motion_squared
from edem_cli.kernels.contact_pairs import CHUNKS, RUNS, stored_rows
from edem_cli.kernels.hertz import HISTORY, pair_law
from edem_cli.kernels.integrate import drift_rotation, kick_rotation, kick_translation
from edem_cli.kernels.periodic import minimum_image_component
from edem_cli.kernels.quaternion import rotation_rows, to_inertial_frame
from edem_cli.kernels.walls import wall_contact

# Per-chunk results of a pass, combined in chunk order.
WALL_ENERGY = 0
WALL_DEPTH = 1
MOTION = 2
NON_FINITE = 3
RESULTS = 4

WALL_FORCES = 6
"""First column of wall_load holding per-wall forces (after the summed force and torque)."""


@njit(cache=True, inline="always")
def frame_values(q, w):
    """Rotation rows R(q) (row-major 9-tuple) and Omega_in = R^T Omega (3-tuple)."""
    r = rotation_rows(q)
    return r, to_inertial_frame(r, w)


@njit(cache=True, inline="always")
def _gathered(n, first, second, start_j, walls, wall_load, column, electric):
    """Particle n's contact load, force or torque (3-tuple), and that plus the electric load:
    the pair loads in pair-list order, as first member (summed by the pair kernel) and then
    as second (stored in second-member order, delimited by start_j), then its walls
    (wall_load columns column..column + 2, when walls)."""
    l0, l1, l2 = first[n, 0], first[n, 1], first[n, 2]
    for k in range(start_j[n], start_j[n + 1]):
        l0 += second[k, 0]
        l1 += second[k, 1]
        l2 += second[k, 2]
    if walls:
        l0 += wall_load[n, column]
        l1 += wall_load[n, column + 1]
        l2 += wall_load[n, column + 2]
    return (l0, l1, l2), (l0 + electric[n, 0], l1 + electric[n, 1], l2 + electric[n, 2])


@njit(cache=True, inline="always")
def _keep(n, contact, contact_load, total, total_load):
    """Row n of contact and of total set to the two loads (3-tuples)."""
    contact[n, 0], contact[n, 1], contact[n, 2] = contact_load
    total[n, 0], total[n, 1], total[n, 2] = total_load


@njit(cache=True)
def frames(quaternion, omega_body, rotation, omega_inertial):
    """frame_values for every particle, one thread: rotation (N, 9), omega_inertial (N, 3)."""
    for n in range(quaternion.shape[0]):
        r, w = frame_values(
            (quaternion[n, 0], quaternion[n, 1], quaternion[n, 2], quaternion[n, 3]),
            (omega_body[n, 0], omega_body[n, 1], omega_body[n, 2]),
        )
        for k in range(9):
            rotation[n, k] = r[k]
        for k in range(3):
            omega_inertial[n, k] = w[k]


@njit(cache=True, error_model="numpy", fastmath=FUSED_MULTIPLY_ADD)
def _pass_chunks(
    first,
    last,
    gather,
    close,
    open_,
    dt,
    first_force,
    first_torque,
    start_j,
    second_force,
    second_torque,
    wall_point,
    wall_normal,
    wall_material,
    law,
    model,
    wall_history,
    wall_load,
    position,
    quaternion,
    velocity,
    omega_body,
    semi_axes,
    smallest,
    mass,
    inertia,
    inverse_mass,
    inverse_inertia,
    driven,
    material,
    gravity,
    force_electric,
    torque_electric,
    force_contact,
    torque_contact,
    total_force,
    total_torque,
    rotation,
    omega_inertial,
    reference,
    reference_quaternion,
    rotation_reach,
    box_length,
    periodic,
    results,
):
    """The pass over the particles of chunks first..last-1 (of CHUNKS). Arrays (N, ...) in SI
    units as in kernels.contact_pairs and kernels.integrate; first_force, first_torque (N, 3):
    the pair kernel's sums over the pairs in which a particle is the first member;
    second_force, second_torque (P, 3): force and torque on the second member of each pair,
    in second-member order, which start_j (N + 1,) delimits per particle.
    wall_point (W, 3) m, or None when there are no walls (the wall code is then pruned at
    compile time: an argument's `is not None` test is decided by its type); wall_load
    (N, WALL_FORCES) or, with [output] contacts, (N, WALL_FORCES + 3 W), and (0,
    WALL_FORCES) without walls: scratch for each particle's summed wall force and torque
    (N, N m), then the force of each wall on it (N), which the contact records of the
    trajectory read (stages/contact_records.py). driven (N,) bool,
    or None when no particle is fixed or driven (its code is then pruned, as the walls'
    are): fixed and driven particles, whose inverse mass and inertia are zero, keep their
    velocity and inertial angular velocity (no gravity either).
    rotation (N, 9), omega_inertial (N, 3) are read by the walls and rewritten after a drift;
    reference (N, 3) m, reference_quaternion (N, 4): positions and orientations at the last
    list build; rotation_reach (N,) m: 2 a_max, 0 for spheres (kernels.candidates).
    results[c] = (wall energy J, deepest wall penetration / smallest semi-axis, largest
    squared motion bound m^2 since the build (kernels.candidates), non-finite particles).

    A chunk takes three loops: the walls (from the state before the kicks), the translation
    and the rotation. Given the forces and torques the two motions are independent, and two
    short loop bodies let the processor overlap neighbouring particles better than one long
    body (the pass is 5% faster)."""
    count = position.shape[0]
    for c in range(first, last):
        lo, hi = c * count // CHUNKS, (c + 1) * count // CHUNKS
        half = 0.5 * dt
        g = (gravity[0], gravity[1], gravity[2])
        inverse_box = (1.0 / box_length[0], 1.0 / box_length[1], 1.0 / box_length[2])
        wall_energy = 0.0
        wall_depth = 0.0
        motion = 0.0
        bad = 0
        walls = False
        if wall_point is not None:
            walls = wall_point.shape[0] > 0
            if gather and walls:
                per_wall = wall_load.shape[1] > WALL_FORCES
                for n in range(lo, hi):
                    x = (position[n, 0], position[n, 1], position[n, 2])
                    v = (velocity[n, 0], velocity[n, 1], velocity[n, 2])
                    r = stored_rows(rotation, n)
                    s = (semi_axes[n, 0], semi_axes[n, 1], semi_axes[n, 2])
                    w_in = (omega_inertial[n, 0], omega_inertial[n, 1], omega_inertial[n, 2])
                    f0 = f1 = f2 = t0 = t1 = t2 = 0.0
                    for wl in range(wall_point.shape[0]):
                        depth, fw, tw, kept, u = wall_contact(
                            x,
                            r,
                            s,
                            v,
                            w_in,
                            (wall_point[wl, 0], wall_point[wl, 1], wall_point[wl, 2]),
                            (wall_normal[wl, 0], wall_normal[wl, 1], wall_normal[wl, 2]),
                            (
                                wall_history[n, wl, 0],
                                wall_history[n, wl, 1],
                                wall_history[n, wl, 2],
                                wall_history[n, wl, 3],
                            ),
                            pair_law(law, material[n], wall_material[wl]),
                            mass[n],
                            dt,
                            model,
                        )
                        for k in range(HISTORY):
                            wall_history[n, wl, k] = kept[k]
                        if per_wall:
                            for k in range(3):
                                wall_load[n, WALL_FORCES + 3 * wl + k] = fw[k]
                        f0, f1, f2 = f0 + fw[0], f1 + fw[1], f2 + fw[2]
                        t0, t1, t2 = t0 + tw[0], t1 + tw[1], t2 + tw[2]
                        wall_energy += u
                        wall_depth = max(wall_depth, depth / smallest[n])
                    wall_load[n, 0], wall_load[n, 1], wall_load[n, 2] = f0, f1, f2
                    wall_load[n, 3], wall_load[n, 4], wall_load[n, 5] = t0, t1, t2
        for n in range(lo, hi):
            # Translation.
            x = (position[n, 0], position[n, 1], position[n, 2])
            v = (velocity[n, 0], velocity[n, 1], velocity[n, 2])
            if gather:
                (f0, f1, f2), f = _gathered(
                    n, first_force, second_force, start_j, walls, wall_load, 0, force_electric
                )
                if not open_:
                    # The last pass of an advance: the forces are kept for the frames and
                    # for the next advance's opening kick. Within an advance the kicks
                    # take them straight from the gather.
                    _keep(n, force_contact, (f0, f1, f2), total_force, f)
            else:
                f = (total_force[n, 0], total_force[n, 1], total_force[n, 2])
            im = inverse_mass[n]  # 0 for a driven particle, which gravity does not move
            g_n = g
            if driven is not None and driven[n]:
                g_n = (0.0, 0.0, 0.0)
            if close:
                v = kick_translation(half, v, f, im, g_n)
            if open_:
                v = kick_translation(half, v, f, im, g_n)
                x = (x[0] + dt * v[0], x[1] + dt * v[1], x[2] + dt * v[2])
                for k in range(3):
                    position[n, k] = x[k]
            for k in range(3):
                velocity[n, k] = v[k]
            if not (
                np.isfinite(x[0])
                and np.isfinite(x[1])
                and np.isfinite(x[2])
                and np.isfinite(v[0])
                and np.isfinite(v[1])
                and np.isfinite(v[2])
            ):
                bad += 1
        for n in range(lo, hi):
            # Rotation.
            q = (quaternion[n, 0], quaternion[n, 1], quaternion[n, 2], quaternion[n, 3])
            w = (omega_body[n, 0], omega_body[n, 1], omega_body[n, 2])
            if gather:
                (t0, t1, t2), t = _gathered(
                    n, first_torque, second_torque, start_j, walls, wall_load, 3, torque_electric
                )
                if not open_:
                    _keep(n, torque_contact, (t0, t1, t2), total_torque, t)
            else:
                t = (total_torque[n, 0], total_torque[n, 1], total_torque[n, 2])
            if close or open_:
                j = (inverse_inertia[n, 0], inverse_inertia[n, 1], inverse_inertia[n, 2])
                # R(q) of the current q: written by the drift that produced q.
                r = stored_rows(rotation, n)
                if close:
                    w = kick_rotation(half, w, r, t, j)
                if open_:
                    w = kick_rotation(half, w, r, t, j)
                    if driven is not None and driven[n]:
                        # A constant inertial angular velocity: the rotation about a fixed
                        # axis, the free rotation of a sphere (the body rate stays).
                        q, w = drift_rotation(dt, q, w, (1.0, 1.0, 1.0), (1.0, 1.0, 1.0))
                    else:
                        q, w = drift_rotation(
                            dt, q, w, (inertia[n, 0], inertia[n, 1], inertia[n, 2]), j
                        )
                    r, w_in = frame_values(q, w)
                    for k in range(9):
                        rotation[n, k] = r[k]
                    # The motion bound from the new position (the translation loop's).
                    d2 = 0.0
                    for k in range(3):
                        omega_inertial[n, k] = w_in[k]
                        d = position[n, k] - reference[n, k]
                        if periodic[k]:
                            d = minimum_image_component(d, box_length[k], inverse_box[k])
                        d2 += d * d
                    for k in range(4):
                        quaternion[n, k] = q[k]
                    reach = rotation_reach[n]
                    if reach != 0.0:
                        d2 = motion_squared(
                            d2,
                            q,
                            (
                                reference_quaternion[n, 0],
                                reference_quaternion[n, 1],
                                reference_quaternion[n, 2],
                                reference_quaternion[n, 3],
                            ),
                            reach,
                        )
                    if not d2 <= motion:
                        motion = d2 if d2 == d2 else np.inf
                for k in range(3):
                    omega_body[n, k] = w[k]
        results[c, WALL_ENERGY] = wall_energy
        results[c, WALL_DEPTH] = wall_depth
        results[c, MOTION] = motion
        results[c, NON_FINITE] = bad


PassArguments = argument_tuple(_pass_chunks, "PassArguments", skip=5)
"""The arguments of particle_pass_parallel and particle_pass_serial after the flags gather,
close and open_, by name."""


@njit(cache=True)
def _pass_totals(results):
    """The per-chunk results combined in chunk order: (wall energy J, deepest wall
    penetration / smallest semi-axis, largest squared motion bound m^2, non-finite
    particles)."""
    energy = depth = motion = 0.0
    bad = 0.0
    for c in range(CHUNKS):
        energy += results[c, WALL_ENERGY]
        depth = max(depth, results[c, WALL_DEPTH])
        motion = max(motion, results[c, MOTION])
        bad += results[c, NON_FINITE]
    return energy, depth, motion, bad


@njit(cache=True, parallel=True)
def particle_pass_parallel(*args):
    """_pass_chunks over the CHUNKS chunks, in RUNS runs of contiguous chunks
    over the threads; returns _pass_totals."""
    for t in prange(RUNS):
        _pass_chunks(t * CHUNKS // RUNS, (t + 1) * CHUNKS // RUNS, *args)
    return _pass_totals(args[-1])


@njit(cache=True)
def particle_pass_serial(*args):
    """_pass_chunks over the CHUNKS chunks, one thread (same bits as parallel); returns
    _pass_totals."""
    _pass_chunks(0, CHUNKS, *args)
    return _pass_totals(args[-1])
