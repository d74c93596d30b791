"""Per-pair contact kernels (wall contacts: kernels/walls.py).

Pairs are processed in parallel, in chunks of whole particles (the list is sorted by the first
member i): each pair writes only its own slots, and each particle the sums over the pairs in
which it is the first member. The particle pass adds the pairs in which it is the second,
also in the fixed order of the pair list (docs/architecture.md, rule 8), so the result does
not depend on the thread count. Force on i is F, on j exactly -F, both applied at the common
contact point x_C: M_i = (x_C - x_i) x F, M_j = (x_C - x_j) x (-F) (docs/physics.md section 3).
Reductions (energy, worst overlap) are per fixed chunk of the list, summed in chunk order.
Orientations come in as rotation rows, (N, 9) row-major R(q), computed once per step.
Helpers take and return tuples, never arrays (see kernels.integrate). The gather of pair
forces per particle is part of the particle pass (kernels.step).
"""

import numpy as np
from numba import njit, prange

from edem_cli.kernels import FUSED_MULTIPLY_ADD, argument_tuple
from edem_cli.kernels.ellipsoid_pair import (
    OVERLAPPING,
    PATHOLOGICAL,
    SEPARATED,
    pair_contact_inverse,
)
from edem_cli.kernels.hertz import HISTORY, contact_force, pair_law
from edem_cli.kernels.periodic import minimum_image_component
from edem_cli.kernels.quaternion import to_body_frame

UNSET = 2
"""Status of a pair slot not written since the list was built: every slot is written then."""
CHUNKS = 64
"""Fixed partition of pair and particle loops: threads take whole chunks, and per-chunk
results are combined in chunk order, so any thread count gives the same bits."""
RUNS = 8
"""Parallel work items, each a run of CHUNKS // RUNS chunks: one call per run rather than
per chunk, since every call of a kernel with array arguments costs two atomic reference
counts per array."""


@njit(cache=True, inline="always")
def half_width(r, s, n):
    """|diag(s) R n|: for a unit n the half-width of an ellipsoid along n (m), for any n that
    times |n| (support functions are homogeneous), so the centre-line test
    support_i(e) + support_j(e) > |d| reads half_width(d) + half_width(d) > |d|^2 without the
    unit vector; r: rows of R, s: semi-axes (tuples)."""
    rn = to_body_frame(r, n)
    p0, p1, p2 = s[0] * rn[0], s[1] * rn[1], s[2] * rn[2]
    return np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)


@njit(cache=True, inline="always")
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True, inline="always")
def stored_rows(rotation, n):
    """Row n of a (N, 9) rotation-rows array as a 9-tuple."""
    return (
        rotation[n, 0],
        rotation[n, 1],
        rotation[n, 2],
        rotation[n, 3],
        rotation[n, 4],
        rotation[n, 5],
        rotation[n, 6],
        rotation[n, 7],
        rotation[n, 8],
    )


@njit(cache=True, inline="always")
def _particle_range(start_i, c):
    """Particles n_lo..n_hi - 1 of chunk c: those whose pairs as first member begin in the
    chunk's share c P / CHUNKS to (c + 1) P / CHUNKS of the P pairs, so that every chunk has
    about as many pairs (with i < j, low indices hold more of them). The last chunk also
    takes the particles without pairs at the end."""
    count, pairs = start_i.shape[0] - 1, start_i[-1]
    n_lo = np.searchsorted(start_i, c * pairs // CHUNKS)
    n_hi = count if c == CHUNKS - 1 else np.searchsorted(start_i, (c + 1) * pairs // CHUNKS)
    return n_lo, n_hi


@njit(cache=True, error_model="numpy", fastmath=FUSED_MULTIPLY_ADD)
def _pair_forces_chunks(
    first,
    last,
    pairs,
    start_i,
    slot_j,
    position,
    rotation,
    velocity,
    omega_in,
    semi_axes,
    inverse_semi_axes,
    bounding,
    is_sphere,
    inverse_smallest,
    pair_mass,
    material,
    law,
    box_length,
    periodic,
    dt,
    model,
    tau1,
    tau2,
    history,
    second_force,
    second_torque,
    overlap,
    status,
    first_force,
    first_torque,
    chunk,
):
    """Contact forces of the candidate pairs (P, 2) in chunks first..last-1 (of CHUNKS): chunk
    c holds the particles of _particle_range and the pairs start_i[n]..start_i[n + 1] - 1 in
    which they are the first member (the list is sorted by i).

    In: positions (N, 3) m, rotation rows (N, 9) or None (below), velocities (N, 3) m/s,
    inertial angular velocities (N, 3) rad/s, semi-axes and their inverses (N, 3) m and 1/m,
    bounding radii (N,) m, is_sphere (N,), 1 / smallest semi-axis (N,) 1/m, the reduced mass
    m* of each pair (P,) kg (stages/contact.py), material indices (N,), the law's table
    (M, M, 5) per material pair (kernels/hertz.py law_table: E* and G* with the stiffness
    scale applied, sqrt(4 G*/E*), alpha, mu), box (3,) and periodic (3,) for the minimum
    image, dt s, friction model.
    In/out per pair: tau1, tau2 (warm starts), history (P, HISTORY) (kernels/hertz.py).
    In/out per pair: status (P,) int8, OVERLAPPING, SEPARATED or PATHOLOGICAL (UNSET after a
    list build). Out per pair: force and torque on j (P, 3) N and N m at the pair's place
    slot_j[p] in the second-member order (so that the particle pass reads them in sequence),
    overlap (P,) m; zero unless OVERLAPPING (slots of a pair that was already apart are not
    rewritten).
    Out per particle: the sums, in list order, of the forces and torques on it from the pairs
    in which it is the first member (N, 3): the particle pass adds those in which it is the
    second.
    Out per chunk, chunk[c] = (elastic energy J, largest overlap / smaller minor semi-axis,
    lowest status).

    rotation is None when every particle is a sphere: numba then prunes the ellipsoid branch
    at compile time (an argument's `is not None` test on its type), and the sphere path, with
    the registers to itself and no is_sphere lookups, is 15% faster (case (a))."""
    for c in range(first, last):
        n_lo, n_hi = _particle_range(start_i, c)
        inverse_box = (1.0 / box_length[0], 1.0 / box_length[1], 1.0 / box_length[2])
        energy_sum = 0.0
        worst = 0.0
        lowest = OVERLAPPING
        for i in range(n_lo, n_hi):
            # Sums over the pairs in which i is the first member, in list order.
            force_0 = force_1 = force_2 = torque_0 = torque_1 = torque_2 = 0.0
            for p in range(start_i[i], start_i[i + 1]):
                j = pairs[p, 1]
                d0 = position[j, 0] - position[i, 0]
                d1 = position[j, 1] - position[i, 1]
                d2 = position[j, 2] - position[i, 2]
                if periodic[0]:
                    d0 = minimum_image_component(d0, box_length[0], inverse_box[0])
                if periodic[1]:
                    d1 = minimum_image_component(d1, box_length[1], inverse_box[1])
                if periodic[2]:
                    d2 = minimum_image_component(d2, box_length[2], inverse_box[2])
                dist2 = d0 * d0 + d1 * d1 + d2 * d2
                reach = bounding[i] + bounding[j]
                state = SEPARATED
                delta = 0.0
                n = (0.0, 0.0, 0.0)
                mid = (0.0, 0.0, 0.0)
                r_star = 0.0
                spheres = False
                lever_i = lever_j = 0.0
                if dist2 < reach * reach and dist2 > 0.0:
                    # Without rotation rows every particle is a sphere (no lookups then).
                    if rotation is None or (is_sphere[i] and is_sphere[j]):
                        dist = np.sqrt(dist2)
                        inv = 1.0 / dist
                        e = (d0 * inv, d1 * inv, d2 * inv)
                        delta = reach - dist
                        state = OVERLAPPING
                        spheres = True
                        n = e
                        along = bounding[i] - 0.5 * delta
                        mid = (along * e[0], along * e[1], along * e[2])
                        r_star = bounding[i] * bounding[j] / reach
                    elif rotation is not None:
                        ri, rj = stored_rows(rotation, i), stored_rows(rotation, j)
                        si = (semi_axes[i, 0], semi_axes[i, 1], semi_axes[i, 2])
                        sj = (semi_axes[j, 0], semi_axes[j, 1], semi_axes[j, 2])
                        d = (d0, d1, d2)
                        if half_width(ri, si, d) + half_width(rj, sj, d) > dist2:
                            # Centre-line projections overlap: the exact test (ellipsoid_pair).
                            state, delta, n, mid, h1, h2, t1, t2 = pair_contact_inverse(
                                ri,
                                si,
                                (
                                    inverse_semi_axes[i, 0],
                                    inverse_semi_axes[i, 1],
                                    inverse_semi_axes[i, 2],
                                ),
                                rj,
                                sj,
                                (
                                    inverse_semi_axes[j, 0],
                                    inverse_semi_axes[j, 1],
                                    inverse_semi_axes[j, 2],
                                ),
                                d,
                                tau1[p],
                                tau2[p],
                            )
                            tau1[p] = t1
                            tau2[p] = t2
                            r_star = 1.0 / (h1 + h2)
                elif dist2 == 0.0:
                    state = PATHOLOGICAL
                lowest = min(lowest, state)
                if state != OVERLAPPING:
                    # A pair that was not touching already has zero slots: most candidate
                    # pairs are apart, and rewriting them would be most of the memory traffic.
                    if status[p] == OVERLAPPING or status[p] == UNSET:
                        overlap[p] = 0.0
                        q = slot_j[p]
                        for k in range(HISTORY):
                            history[p, k] = 0.0
                        for k in range(3):
                            second_force[q, k] = 0.0
                            second_torque[q, k] = 0.0
                    status[p] = state
                    continue
                status[p] = state
                overlap[p] = delta
                worst = max(worst, delta * max(inverse_smallest[i], inverse_smallest[j]))
                arm_j = (mid[0] - d0, mid[1] - d1, mid[2] - d2)
                if spheres:
                    # Both arms lie along n: x_C - x_i = l_i n and x_C - x_j = -l_j n with
                    # l = radius - delta/2, so the two cross products become one.
                    lever_i, lever_j = bounding[i] - 0.5 * delta, bounding[j] - 0.5 * delta
                    spin = (
                        lever_i * omega_in[i, 0] + lever_j * omega_in[j, 0],
                        lever_i * omega_in[i, 1] + lever_j * omega_in[j, 1],
                        lever_i * omega_in[i, 2] + lever_j * omega_in[j, 2],
                    )
                    turn = _cross(spin, n)
                    v_rel = (
                        velocity[i, 0] - velocity[j, 0] + turn[0],
                        velocity[i, 1] - velocity[j, 1] + turn[1],
                        velocity[i, 2] - velocity[j, 2] + turn[2],
                    )
                else:
                    ci = _cross((omega_in[i, 0], omega_in[i, 1], omega_in[i, 2]), mid)
                    cj = _cross((omega_in[j, 0], omega_in[j, 1], omega_in[j, 2]), arm_j)
                    v_rel = (
                        velocity[i, 0] + ci[0] - velocity[j, 0] - cj[0],
                        velocity[i, 1] + ci[1] - velocity[j, 1] - cj[1],
                        velocity[i, 2] + ci[2] - velocity[j, 2] - cj[2],
                    )
                f, kept, u, _ = contact_force(
                    delta,
                    n,
                    v_rel,
                    (history[p, 0], history[p, 1], history[p, 2], history[p, 3]),
                    r_star,
                    pair_law(law, material[i], material[j]),
                    pair_mass[p],
                    dt,
                    model,
                )
                if spheres:
                    nf = _cross(n, f)
                    ti = (lever_i * nf[0], lever_i * nf[1], lever_i * nf[2])
                    tj = (-lever_j * nf[0], -lever_j * nf[1], -lever_j * nf[2])
                else:
                    ti = _cross(mid, f)
                    tj = _cross(arm_j, f)
                q = slot_j[p]
                for k in range(HISTORY):
                    history[p, k] = kept[k]
                for k in range(3):
                    second_force[q, k] = -f[k]
                    second_torque[q, k] = -tj[k]
                force_0, force_1, force_2 = force_0 + f[0], force_1 + f[1], force_2 + f[2]
                torque_0, torque_1, torque_2 = torque_0 + ti[0], torque_1 + ti[1], torque_2 + ti[2]
                energy_sum += u
            first_force[i, 0] = force_0
            first_force[i, 1] = force_1
            first_force[i, 2] = force_2
            first_torque[i, 0] = torque_0
            first_torque[i, 1] = torque_1
            first_torque[i, 2] = torque_2
        chunk[c, 0] = energy_sum
        chunk[c, 1] = worst
        chunk[c, 2] = lowest


PairForceArguments = argument_tuple(_pair_forces_chunks, "PairForceArguments", skip=2)
"""The arguments of pair_forces_parallel and pair_forces_serial, by name."""


@njit(cache=True)
def _chunk_totals(chunk):
    """The per-chunk results summed (energy J) or extremised in chunk order: (elastic energy,
    largest overlap / smaller minor semi-axis, lowest status)."""
    energy, worst, lowest = 0.0, 0.0, chunk[0, 2]
    for c in range(CHUNKS):
        energy += chunk[c, 0]
        worst = max(worst, chunk[c, 1])
        lowest = min(lowest, chunk[c, 2])
    return energy, worst, lowest


@njit(cache=True, parallel=True)
def pair_forces_parallel(*args):
    """_pair_forces_chunks over the CHUNKS chunks, in RUNS runs of contiguous
    chunks over the threads; returns _chunk_totals (one call instead of three numpy
    reductions, which cost more than the pair loop of a small system)."""
    for t in prange(RUNS):
        _pair_forces_chunks(t * CHUNKS // RUNS, (t + 1) * CHUNKS // RUNS, *args)
    return _chunk_totals(args[-1])


@njit(cache=True)
def pair_forces_serial(*args):
    """_pair_forces_chunks over the CHUNKS chunks, one thread (same bits as parallel);
    returns _chunk_totals."""
    _pair_forces_chunks(0, CHUNKS, *args)
    return _chunk_totals(args[-1])
