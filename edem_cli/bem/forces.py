"""Electrostatic forces, torques and energy from a solved surface charge (docs/physics.md
section 5).

Medium-scaled form (eps = eps0 kappa_m; free charges with their real values). On meshed body b
with patch charges q_i = sigma_i a_i at r_i,

    F_b = sum_i q_i E_other(r_i),   M_b = sum_i (r_i - x_b) x q_i E_other(r_i),

E_other = E_ext + the field of every charge not on b (b's own charges exert no net force on
it). A point charge q at x feels q E_other(x). The energy, whose gradient is minus these forces
for fixed free charges and external field sources, is

    U = 1/2 sum_k q_f,k phi'(r_k) + sum_k q_f,k phi_ext(r_k) + 1/2 sum_i q_b,i phi_ext(r_i),

phi' = potential of all charges except the body's own free charge (own bound charge included,
with the patch's own disk, sigma_b sqrt(a/pi)/(2 eps)), phi_ext = -E_ext . r; for a neutral
body in a uniform field this is -p.E/2, for a charge near a neutral body q phi_induced/2.
"""

from __future__ import annotations

import numpy as np

from edem_cli.bem.backends import own_body_field_potential
from edem_cli.bem.layout import Patches


def _per_body(values: np.ndarray, body: np.ndarray, count: int) -> np.ndarray:
    """(count, 3) sums of rows of values (M, 3) by body, in patch order (deterministic)."""
    return np.column_stack(
        [np.bincount(body, weights=values[:, k], minlength=count) for k in range(3)]
    )


def electrostatic_forces(
    patches: Patches,
    sigma: np.ndarray,
    body_position: np.ndarray,
    point_position: np.ndarray,
    point_charge: np.ndarray,
    backend,
    eps: float,
    external_field: np.ndarray,
):
    """Forces (B, 3) N and torques (B, 3) N m on the meshed bodies, forces (K, 3) on the point
    charges, and the energy U (J). body_position (B, 3) m are the meshed bodies' centres."""
    charge = sigma * patches.area
    bound = (sigma - patches.free_density) * patches.area
    m, count, points = patches.count, patches.body_start.size - 1, point_charge.size
    sources = np.concatenate((patches.position, point_position))
    body = np.concatenate((patches.body, count + np.arange(points)))
    start = np.concatenate((patches.body_start, m + 1 + np.arange(points)))
    field, potential = backend.field_potential_others(
        sources, np.concatenate((charge, point_charge)), body, start
    )
    field = field / eps + external_field
    potential /= eps
    phi_ext = -sources @ external_field

    force_on_charge = np.concatenate((charge, point_charge))[:, None] * field
    arm = patches.position - body_position[patches.body]
    body_force = _per_body(force_on_charge[:m], patches.body, count)
    body_torque = _per_body(np.cross(arm, force_on_charge[:m]), patches.body, count)

    free = patches.free_density * patches.area
    own_bound = np.zeros(m)
    if free.any():  # only a charged body's free charge sees its own bound charge
        own_bound = own_body_field_potential(
            patches.position, bound, patches.body, patches.body_start
        )[1]
    own_disk = (sigma - patches.free_density) * np.sqrt(patches.area / np.pi) / 2.0
    energy = (
        0.5 * free @ (potential[:m] + (own_bound + own_disk) / eps)
        + free @ phi_ext[:m]
        + 0.5 * bound @ phi_ext[:m]
        + 0.5 * point_charge @ potential[m:]
        + point_charge @ phi_ext[m:]
    )
    return body_force, body_torque, force_on_charge[m:], float(energy)
