"""A fast multipole method for the Laplace kernel in Cartesian Taylor form (bem/fmm.py builds
and drives it).

One octree over the sources and the targets together (Morton order, bem/fmm.py); a node holds
a contiguous range of each. With G(r) = 1/|r| and multi-indices k = (k_x, k_y, k_z), |k| their
sum, k! = k_x! k_y! k_z!, x^k = x_x^k_x x_y^k_y x_z^k_z:

    multipole of node s about c_s     M_k = sum_j q_j (y_j - c_s)^k / k!
    Taylor coefficients of G at R     A_k(R) = (1/k!) d^k/dy^k G(R - y) at y = 0,
    M2L (R = c_t - c_s)               l_n = (-1)^|n| sum_k M_k A_{k+n}(R) (k+n)!/n!,
    local field of node t             phi(x) = sum_n l_n (x - c_t)^n,

all truncated at total order |k| + |n| <= P. The locals are stored scaled,
local_n = (-1)^|n| n! l_n = sum_k M_k A~_(k+n) with A~_m = m! A_m: M2L is then a plain sum of
products, and L2L and L2P take (c_t - x)^k / k! in place of (x - c_t)^k. The A_k follow from
the recurrence (Lindsay and Krasny 2001, for the Coulomb kernel)

    |k| |R|^2 A_k = (2|k| - 1) sum_i R_i A_{k - e_i} - (|k| - 1) sum_i A_{k - 2 e_i},

A_0 = 1/|R|. Shifts: M2M M'_k = sum_{j <= k} M_j d^(k - j)/(k - j)! (d = c_child - c_parent);
L2L l'_m = sum_{n >= m} l_n C(n, m) d^(n - m), C(n, m) the product of binomials. Node centres
are the middles of their points' bounding boxes. A pair of nodes interacts through M2L when
(r_t + r_s) < THETA |c_t - c_s|, r the largest distance of the node's targets or sources from
its centre: the error is of order THETA^(P+1) of the sources' absolute charge over the
distance. Other pairs are split (the larger node first) down to leaves, which sum directly.
The direct sums take every source; each target's own sources (its own patch's in the
boundary-element operator) are subtracted afterwards (remove_own), which leaves the loop
without a branch. A target's own sources are within a patch size of it, so no far pair holds
them.

The tree and its traversal are kernels/fmm_tree.py's. The traversal runs once per geometry
from subtree roots (each root's pairs in one list, bem/fmm.py); a product then runs the upward
pass level by level, each root's M2L and direct pairs in one thread (its nodes and targets
are its own, so the sums are the same bits for any thread count), the downward pass level by
level, and the evaluation at the leaves.
Potential and field are in units of 1/(4 pi) (bem/backends.py's kernel units).
"""

from typing import NamedTuple

import numpy as np
from numba import njit, prange

INV_FOUR_PI = 1.0 / (4.0 * np.pi)


class TermTables(NamedTuple):
    """Multi-indices of total degree <= P, ordered by degree (term 0 is (0, 0, 0)), and the
    index tables of the translations (module docstring)."""

    terms: np.ndarray
    """(NT, 3) the multi-indices."""
    up_parent: np.ndarray
    up_axis: np.ndarray
    """(NT,) term t > 0 is up_parent[t] + e_(up_axis[t]): monomials grow one factor a term."""
    minus_one: np.ndarray
    """(NT, 3) the terms k - e_i (-1 if none): the gradient."""
    inverse_factorial: np.ndarray
    recurrence_index: np.ndarray
    """(NT, 6) the terms k - e_i (i = 0..2), then k - 2 e_i; NT (a zero slot) if none."""
    recurrence_weight: np.ndarray
    """(NT, 6) (2|k| - 1) k_i / |k| for the first three, (|k| - 1) k_i (k_i - 1) / |k| for the
    others (derivative_coefficients)."""
    m2l_sum: np.ndarray
    """(NT, NT) the term k + n for each n and the k with |k| <= P - |n| (the first
    m2l_count[n] terms)."""
    m2l_count: np.ndarray
    shift_big: np.ndarray
    shift_small: np.ndarray
    shift_difference: np.ndarray
    shift_coefficient: np.ndarray
    """Pairs of terms big >= small (componentwise), their difference and 1/(big - small)!."""


def term_tables(order: int) -> TermTables:
    """The TermTables of total order P = order."""
    from math import factorial

    terms = [
        (a, b, g - a - b)
        for g in range(order + 1)
        for a in range(g, -1, -1)
        for b in range(g - a, -1, -1)
    ]
    number = {k: t for t, k in enumerate(terms)}

    def at(k):
        return number.get(tuple(k), -1)

    def fact(k):
        return factorial(k[0]) * factorial(k[1]) * factorial(k[2])

    count = len(terms)
    up_parent = np.zeros(count, dtype=np.int64)
    up_axis = np.zeros(count, dtype=np.int64)
    minus_one = np.full((count, 3), -1, dtype=np.int64)
    minus_two = np.full((count, 3), -1, dtype=np.int64)
    for t, k in enumerate(terms):
        for axis in range(3):
            one = list(k)
            one[axis] -= 1
            minus_one[t, axis] = at(one)
            one[axis] -= 1
            minus_two[t, axis] = at(one)
        if t:
            axis = next(a for a in range(3) if k[a] > 0)
            up_parent[t], up_axis[t] = minus_one[t, axis], axis
    m2l_sum = np.full((count, count), -1, dtype=np.int64)
    m2l_count = np.zeros(count, dtype=np.int64)
    for n, m in enumerate(terms):
        ks = [j for j, k in enumerate(terms) if sum(k) + sum(m) <= order]
        m2l_count[n] = len(ks)
        for j in ks:
            m2l_sum[n, j] = at([terms[j][a] + m[a] for a in range(3)])
    shifts = [
        (big, small, at([k[a] - i[a] for a in range(3)]),
         1.0 / fact([k[a] - i[a] for a in range(3)]))
        for big, k in enumerate(terms)
        for small, i in enumerate(terms)
        if all(i[a] <= k[a] for a in range(3))
    ]  # fmt: skip
    columns = list(zip(*shifts, strict=True))
    factorials = np.array([float(fact(k)) for k in terms])
    recurrence_index = np.where(
        np.hstack((minus_one, minus_two)) >= 0, np.hstack((minus_one, minus_two)), count
    )
    recurrence_weight = np.zeros((count, 6))
    for t, k in enumerate(terms):
        g = max(sum(k), 1)
        for axis in range(3):
            recurrence_weight[t, axis] = (2 * g - 1) * k[axis] / g
            recurrence_weight[t, 3 + axis] = (g - 1) * k[axis] * (k[axis] - 1) / g
    return TermTables(
        np.array(terms, dtype=np.int64), up_parent, up_axis, minus_one, 1.0 / factorials,
        recurrence_index, recurrence_weight, m2l_sum, m2l_count,
        np.array(columns[0], dtype=np.int64), np.array(columns[1], dtype=np.int64),
        np.array(columns[2], dtype=np.int64), np.array(columns[3]),
    )  # fmt: skip


@njit(cache=True, fastmath=True, inline="always")
def monomials(dx, dy, dz, up_parent, up_axis, out):
    """out[t] = d^terms[t] for every term."""
    out[0] = 1.0
    for t in range(1, out.size):
        a = up_axis[t]
        out[t] = out[up_parent[t]] * (dx if a == 0 else (dy if a == 1 else dz))


@njit(cache=True, fastmath=True, inline="always")
def derivative_coefficients(rx, ry, rz, recurrence_index, recurrence_weight, out):
    """out[t] = k! A_k(R), k = terms[t] (the derivatives d^k/dy^k G(R - y) at y = 0), for
    t < NT; out[NT] = 0 (the slot of missing neighbours). The recurrence of the module
    docstring times k!:

        |R|^2 A~_k = sum_i (2|k| - 1) k_i / |k| R_i A~_(k - e_i)
                     - sum_i (|k| - 1) k_i (k_i - 1) / |k| A~_(k - 2 e_i),

    without branches."""
    count = recurrence_index.shape[0]
    inv_r2 = 1.0 / (rx * rx + ry * ry + rz * rz)
    out[0] = np.sqrt(inv_r2)
    out[count] = 0.0
    for t in range(1, count):
        i, w = recurrence_index[t], recurrence_weight[t]
        out[t] = inv_r2 * (
            w[0] * rx * out[i[0]] + w[1] * ry * out[i[1]] + w[2] * rz * out[i[2]]
            - w[3] * out[i[3]] - w[4] * out[i[4]] - w[5] * out[i[5]]
        )  # fmt: skip


@njit(cache=True, parallel=True)
def leaf_multipoles(leaves, centre, source_range, sources, charge, up_parent, up_axis,
                    inverse_factorial, multipole):  # fmt: skip
    """P2M at the given nodes: multipole[n, k] = sum_j q_j (y_j - c)^k / k!."""
    terms = inverse_factorial.size
    for i in prange(leaves.size):
        n = leaves[i]
        power = np.empty(terms)
        acc = np.zeros(terms)
        for j in range(source_range[n, 0], source_range[n, 1]):
            monomials(
                sources[j, 0] - centre[n, 0], sources[j, 1] - centre[n, 1],
                sources[j, 2] - centre[n, 2], up_parent, up_axis, power,
            )  # fmt: skip
            for t in range(terms):
                acc[t] += charge[j] * power[t]
        for t in range(terms):
            multipole[n, t] = acc[t] * inverse_factorial[t]


@njit(cache=True, parallel=True)
def shift_multipoles(parents, first_child, child_count, centre, up_parent, up_axis,
                     shift_big, shift_small, shift_difference, shift_coefficient,
                     multipole):  # fmt: skip
    """M2M into each of parents from its children (whose multipoles are final):
    M'_k = sum_{j <= k} M_j d^(k - j)/(k - j)!, d = c_child - c_parent."""
    terms = multipole.shape[1]
    for i in prange(parents.size):
        p = parents[i]
        power = np.empty(terms)
        acc = np.zeros(terms)
        for c in range(first_child[p], first_child[p] + child_count[p]):
            monomials(
                centre[c, 0] - centre[p, 0], centre[c, 1] - centre[p, 1],
                centre[c, 2] - centre[p, 2], up_parent, up_axis, power,
            )  # fmt: skip
            for e in range(shift_big.size):
                acc[shift_big[e]] += (
                    shift_coefficient[e] * multipole[c, shift_small[e]] * power[shift_difference[e]]
                )
        for t in range(terms):
            multipole[p, t] = acc[t]


@njit(cache=True, fastmath=True)
def direct_sum(tx, ty, tz, sx, sy, sz, charge, lo, hi):
    """Field and potential (kernel units times 4 pi) at (tx, ty, tz) of sources lo..hi - 1."""
    ex, ey, ez, ph = 0.0, 0.0, 0.0, 0.0
    for j in range(lo, hi):
        dx, dy, dz = tx - sx[j], ty - sy[j], tz - sz[j]
        r2 = dx * dx + dy * dy + dz * dz
        inv = r2**-0.5 if r2 > 0.0 else 0.0  # a coincident source adds nothing; ** vectorises
        qi = charge[j] * inv
        q3 = qi * inv * inv
        ex += q3 * dx
        ey += q3 * dy
        ez += q3 * dz
        ph += qi
    return ex, ey, ez, ph


@njit(cache=True, parallel=True)
def far_and_near(far_start, near_start, far, near, centre, recurrence_index,
                 recurrence_weight, m2l_sum, m2l_count, multipole, local, source_range,
                 target_range,
                 sx, sy, sz, targets, charge, field, potential):  # fmt: skip
    """Each root's far pairs into local (scaled: local_n = sum_k M_k A~_(k+n)(c_t - c_s),
    A~_m = m! A_m) and its near pairs into field and potential (kernel units times 4 pi,
    added). Sources as columns sx, sy, sz so that the direct loop vectorises."""
    terms = multipole.shape[1]
    for r in prange(far_start.size - 1):
        derivative = np.empty(terms + 1)
        for e in range(far_start[r], far_start[r + 1]):
            t, s = far[e, 0], far[e, 1]
            derivative_coefficients(
                centre[t, 0] - centre[s, 0], centre[t, 1] - centre[s, 1],
                centre[t, 2] - centre[s, 2], recurrence_index, recurrence_weight, derivative,
            )  # fmt: skip
            for n in range(terms):
                acc = 0.0
                for k in range(m2l_count[n]):
                    acc += multipole[s, k] * derivative[m2l_sum[n, k]]
                local[t, n] += acc
        for e in range(near_start[r], near_start[r + 1]):
            t, s = near[e, 0], near[e, 1]
            s_lo, s_hi = source_range[s, 0], source_range[s, 1]
            for i in range(target_range[t, 0], target_range[t, 1]):
                ex, ey, ez, ph = direct_sum(
                    targets[i, 0], targets[i, 1], targets[i, 2], sx, sy, sz, charge, s_lo, s_hi
                )
                field[i, 0] += ex
                field[i, 1] += ey
                field[i, 2] += ez
                potential[i] += ph


@njit(cache=True, parallel=True)
def remove_own(targets, own_sources, sources, charge, field, potential):
    """Subtracts from each target's field (T, 3) and potential (T,) (kernel units times 4 pi)
    the direct terms of its own sources own_sources[i] (indices into sources; -1: none)."""
    for i in prange(targets.shape[0]):
        for k in range(own_sources.shape[1]):
            j = own_sources[i, k]
            if j < 0:
                continue
            dx = targets[i, 0] - sources[j, 0]
            dy = targets[i, 1] - sources[j, 1]
            dz = targets[i, 2] - sources[j, 2]
            r2 = dx * dx + dy * dy + dz * dz
            inv = r2**-0.5 if r2 > 0.0 else 0.0  # as direct_sum: the same terms taken out
            qi = charge[j] * inv
            q3 = qi * inv * inv
            field[i, 0] -= q3 * dx
            field[i, 1] -= q3 * dy
            field[i, 2] -= q3 * dz
            potential[i] -= qi


@njit(cache=True, parallel=True)
def shift_locals(children, parent, centre, up_parent, up_axis, shift_big, shift_small,
                 shift_difference, shift_coefficient, local):  # fmt: skip
    """L2L from each child's parent (whose local is final) into the child, in the scaled
    form: local'_m = sum_{n >= m} local_n (-d)^(n - m)/(n - m)!, d = c_child - c_parent."""
    terms = local.shape[1]
    for i in prange(children.size):
        c = children[i]
        p = parent[c]
        power = np.empty(terms)
        monomials(
            centre[p, 0] - centre[c, 0], centre[p, 1] - centre[c, 1],
            centre[p, 2] - centre[c, 2], up_parent, up_axis, power,
        )  # fmt: skip
        for e in range(shift_big.size):
            local[c, shift_small[e]] += (
                shift_coefficient[e] * local[p, shift_big[e]] * power[shift_difference[e]]
            )


@njit(cache=True, parallel=True)
def evaluate_locals(leaves, centre, target_range, targets, up_parent, up_axis, minus_one,
                    inverse_factorial, local, field, potential):  # fmt: skip
    """L2P at the targets of the given nodes, added (kernel units times 4 pi): with
    w_k = (c - x)^k / k!, potential sum_n local_n w_n and field_i sum_n local_n w_(n - e_i)."""
    terms = local.shape[1]
    for i in prange(leaves.size):
        n = leaves[i]
        weight = np.empty(terms)
        for j in range(target_range[n, 0], target_range[n, 1]):
            monomials(
                centre[n, 0] - targets[j, 0], centre[n, 1] - targets[j, 1],
                centre[n, 2] - targets[j, 2], up_parent, up_axis, weight,
            )  # fmt: skip
            for t in range(terms):
                weight[t] *= inverse_factorial[t]
            ph, ex, ey, ez = 0.0, 0.0, 0.0, 0.0
            for t in range(terms):
                value = local[n, t]
                ph += value * weight[t]
                k = minus_one[t, 0]
                if k >= 0:
                    ex += value * weight[k]
                k = minus_one[t, 1]
                if k >= 0:
                    ey += value * weight[k]
                k = minus_one[t, 2]
                if k >= 0:
                    ez += value * weight[k]
            potential[j] += ph
            field[j, 0] += ex
            field[j, 1] += ey
            field[j, 2] += ez
