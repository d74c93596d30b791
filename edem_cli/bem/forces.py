"""Electrostatic forces, torques and energy from a solved surface charge (docs/physics.md
section 5.7).

Medium-scaled form (eps = eps0 kappa_m; free charges with their real values). Each patch's
charge q_i = sigma_i a_i sits at its three 3-point sources (a third each); on meshed body b,

    F_b = sum_{s in b} Q_s E_other(x_s),   M_b = sum_{s in b} (x_s - x_b) x Q_s E_other(x_s),

E_other = E_ext + the field of every charge not on b (b's own charges exert no net force on
it: a backend that sums all bodies at once (bem/octree.py) gives the field of every charge
but those of the source's own patch, whose own-body pairs cancel in F_b and M_b). Between two
bodies this is a sum of point-charge pair forces, so action equals reaction
and angular momentum is kept exactly; close patch pairs add the antisymmetric corrections of
bem/near.py. A point charge q at x feels q E_other(x). The energy, whose gradient is minus
these forces for fixed free charges and external field sources, is

    U = 1/2 sum_k q_f,k phi'(r_k) + sum_k q_f,k phi_ext(r_k) + 1/2 sum_i q_b,i phi_ext(r_i),

phi' = potential of all charges except the body's own free charge (own bound charge included,
with the patch's own disk, sigma_b sqrt(a/pi)/(2 eps)), phi_ext = -E_ext . r, sampled at the
3-point sources; for a neutral body in a uniform field this is -p.E/2, for a charge near a
neutral body q phi_induced/2.
"""

from __future__ import annotations

import numpy as np

from edem_cli.bem.backends import own_body_field_potential
from edem_cli.bem.layout import Patches
from edem_cli.bem.near import PairCorrections
from edem_cli.stop import never


def _per_body(values: np.ndarray, body: np.ndarray, count: int) -> np.ndarray:
    """(count, 3) sums of rows of values (M, 3) by body, in row order (deterministic)."""
    return np.column_stack(
        [np.bincount(body, weights=values[:, k], minlength=count) for k in range(3)]
    )


def electrostatic_forces(
    patches: Patches,
    sigma: np.ndarray,
    corrections: PairCorrections,
    body_position: np.ndarray,
    point_position: np.ndarray,
    point_charge: np.ndarray,
    backend,
    eps: float,
    external_field: np.ndarray,
    check=never,
    clusters=None,
):
    """Forces (B, 3) N and torques (B, 3) N m on the meshed bodies, forces (K, 3) on the point
    charges, and the energy U (J). body_position (B, 3) m are the meshed bodies' centres (the
    torque arms)."""
    m, count, points = patches.count, patches.body_start.size - 1, point_charge.size
    gauss_body = np.repeat(patches.body, 3)
    source_charge = np.concatenate((np.repeat(sigma * patches.area / 3.0, 3), point_charge))
    free = np.repeat(patches.free_density * patches.area / 3.0, 3)
    bound = np.repeat((sigma - patches.free_density) * patches.area / 3.0, 3)
    sources = np.concatenate((patches.source, point_position))
    target_body = np.concatenate((gauss_body, count + np.arange(points)))
    start = np.concatenate((patches.source_start, 3 * m + 1 + np.arange(points)))
    if backend.sums_own_bodies:  # all charges but each target's own patch's (see below)
        own = np.full((3 * m + points, 3), -1, dtype=np.int64)
        own[: 3 * m] = np.arange(3 * m).reshape(-1, 3).repeat(3, axis=0)
        own[3 * m :, 0] = 3 * m + np.arange(points)
        field, potential = backend.all_field_potential(sources, source_charge, own)
    else:
        field, potential = backend.field_potential_others(
            sources, target_body, sources, source_charge, start
        )
    potential += corrections.potentials(sigma, 3 * m + points)
    field = field / eps + external_field
    potential /= eps
    phi_ext = -sources @ external_field

    force_on_charge = source_charge[:, None] * field
    arm = patches.source - body_position[gauss_body]
    body_force = _per_body(force_on_charge[: 3 * m], gauss_body, count)
    body_torque = _per_body(np.cross(arm, force_on_charge[: 3 * m]), gauss_body, count)
    point_force = force_on_charge[3 * m :]

    # close patch pairs: antisymmetric corrections at the pair's midpoint
    i, j = corrections.first, corrections.second
    pair = 0.5 * (sigma[i] * sigma[j])[:, None] * (corrections.forward - corrections.backward) / eps
    bi, bj = patches.body[i], patches.body[j]
    body_force += _per_body(pair, bi, count) - _per_body(pair, bj, count)
    body_torque += _per_body(np.cross(corrections.midpoint - body_position[bi], pair), bi, count)
    body_torque -= _per_body(np.cross(corrections.midpoint - body_position[bj], pair), bj, count)
    # point charges near patches: the point's accurate view, the patch's body the opposite
    k, p = corrections.point, corrections.patch
    on_point = (point_charge[k] * sigma[p])[:, None] * corrections.field / eps
    point_force = point_force + _per_body(on_point, k, points)
    body_force -= _per_body(on_point, patches.body[p], count)
    body_torque -= _per_body(
        np.cross(point_position[k] - body_position[patches.body[p]], on_point),
        patches.body[p],
        count,
    )

    # phi' of the energy: the sums over all bodies (which hold the own body's free and bound
    # charges but the own patch's) less the own free charge, or the other bodies' sums plus
    # the own bound charge; only a charged body's free charge needs its own body's part
    own_part = np.zeros(3 * m)
    if free.any() and backend.sums_own_bodies:
        own_part = -backend.own_body_potential(patches.source, 3 * patches.body_start, free)
    elif free.any() and clusters is not None:  # two-level, each charged body its own list
        charged = np.flatnonzero(free != 0.0)  # only a free charge sees its own bound charge
        field_own, own_charged = np.empty((charged.size, 3)), np.empty(charged.size)
        clusters.field_potential(
            patches.source[charged], gauss_body[charged], patches.source, bound,
            np.arange(count + 1, dtype=np.int64), np.arange(count, dtype=np.int64),
            field_own, own_charged, check, target_patch=charged // 3,
        )  # fmt: skip
        own_part[charged] = own_charged
    elif free.any():  # only a charged body's free charge sees its own bound charge
        _, own_potential = own_body_field_potential(
            patches.source,
            gauss_body,
            np.repeat(np.arange(m), 3),
            patches.source,
            bound,
            patches.source_start,
            check,
        )
        own_part = own_potential
    own_disk = np.repeat((sigma - patches.free_density) * np.sqrt(patches.area / np.pi) / 2.0, 3)
    energy = (
        0.5 * free @ (potential[: 3 * m] + (own_part + own_disk) / eps)
        + free @ phi_ext[: 3 * m]
        + 0.5 * bound @ phi_ext[: 3 * m]
        + 0.5 * point_charge @ potential[3 * m :]
        + point_charge @ phi_ext[3 * m :]
    )
    return body_force, body_torque, point_force, float(energy)
