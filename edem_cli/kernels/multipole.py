"""Octupole expansions of groups of source charges: the upper levels of the cluster sums.

A node of a body's cluster tree (bem/cluster_tree.py) holds coarse patches; its moments about
its centre c, from the 3-point sources (x_s, q_s) of all their children (d_s = x_s - c), are

    Q = sum q_s,   p = sum q_s d_s,   T_ab = sum q_s (3 d_a d_b - |d|^2 delta_ab),
    O_abc = sum q_s (15 d_a d_b d_c - 3 |d|^2 (d_a delta_bc + d_b delta_ac + d_c delta_ab)),

and at R = r - c, |R| = r, far from every source (kernel units times 4 pi, as coulomb.py's
field_terms), with V_a = O_abc R_b R_c:

    phi = Q/r + p.R/r^3 + R.T.R/(2 r^5) + V.R/(6 r^7),
    E = Q R/r^3 + 3 (p.R) R/r^5 - p/r^3 + 5 (R.T.R) R/(2 r^7) - T R/r^5
        + 7 (V.R) R/(6 r^9) - V/(2 r^7).

(The l-th term of 1/|R - d| is (-d.grad)^l (1/r) / l!.) With every source within rho of c the
error is of hexadecapole order, (rho/r)^4 of the sum of |q_s| / (r - rho) for the potential.
Moments are stored as (Q, p_x, p_y, p_z, T_xx, T_yy, T_zz, T_xy, T_xz, T_yz, O_xxx, O_yyy,
O_zzz, O_xxy, O_xxz, O_xyy, O_yyz, O_xzz, O_yzz, O_xyz).
"""

import numpy as np
from numba import njit, prange

MOMENTS = 20


@njit(cache=True, fastmath=True, inline="always")
def multipole_terms(moment, n, rx, ry, rz):
    """Field components and potential (kernel units times 4 pi) at offset R = (rx, ry, rz)
    from the centre of node n with moments moment[n] (module docstring)."""
    q, px, py, pz = moment[n, 0], moment[n, 1], moment[n, 2], moment[n, 3]
    txx, tyy, tzz = moment[n, 4], moment[n, 5], moment[n, 6]
    txy, txz, tyz = moment[n, 7], moment[n, 8], moment[n, 9]
    r2 = rx * rx + ry * ry + rz * rz
    inv2 = 1.0 / r2
    inv = inv2**0.5
    inv3 = inv * inv2
    inv5 = inv3 * inv2
    inv7 = inv5 * inv2
    pr = px * rx + py * ry + pz * rz
    tx = txx * rx + txy * ry + txz * rz
    ty = txy * rx + tyy * ry + tyz * rz
    tz = txz * rx + tyz * ry + tzz * rz
    rtr = rx * tx + ry * ty + rz * tz
    # octupole: V_a = O_abc R_b R_c, S = V . R
    xx, yy, zz = rx * rx, ry * ry, rz * rz
    xy, xz, yz = 2.0 * rx * ry, 2.0 * rx * rz, 2.0 * ry * rz
    oxxy, oxxz, oxyy = moment[n, 13], moment[n, 14], moment[n, 15]
    oyyz, oxzz, oyzz, oxyz = moment[n, 16], moment[n, 17], moment[n, 18], moment[n, 19]
    vx = moment[n, 10] * xx + oxyy * yy + oxzz * zz + oxxy * xy + oxxz * xz + oxyz * yz
    vy = oxxy * xx + moment[n, 11] * yy + oyzz * zz + oxyy * xy + oxyz * xz + oyyz * yz
    vz = oxxz * xx + oyyz * yy + moment[n, 12] * zz + oxyz * xy + oxzz * xz + oyzz * yz
    rvr = rx * vx + ry * vy + rz * vz
    radial = q * inv3 + 3.0 * pr * inv5 + 2.5 * rtr * inv7 + (7.0 / 6.0) * rvr * inv7 * inv2
    return (
        radial * rx - px * inv3 - tx * inv5 - 0.5 * vx * inv7,
        radial * ry - py * inv3 - ty * inv5 - 0.5 * vy * inv7,
        radial * rz - pz * inv3 - tz * inv5 - 0.5 * vz * inv7,
        q * inv + pr * inv3 + 0.5 * rtr * inv5 + rvr * inv7 / 6.0,
    )


@njit(cache=True, parallel=True)
def node_moments(
    node_lo, node_hi, order, child_start, child, cx, cy, cz, sx, sy, sz, charge, out
):  # fmt: skip
    """out (N, MOMENTS): the moments of every node about its centre (cx, cy, cz)[n], from the
    sources of the coarse patches order[node_lo[n]:node_hi[n]], their children
    child[child_start[p]:child_start[p + 1]] and each child's three sources. One node per
    thread in a fixed order: the same bits for any thread count."""
    for n in prange(node_lo.size):
        q0 = px = py = pz = txx = tyy = tzz = txy = txz = tyz = 0.0
        oxxx = oyyy = ozzz = oxxy = oxxz = oxyy = oyyz = oxzz = oyzz = oxyz = 0.0
        for k in range(node_lo[n], node_hi[n]):
            p = order[k]
            for c in range(child_start[p], child_start[p + 1]):
                j = child[c]
                for s in range(3 * j, 3 * j + 3):
                    q = charge[s]
                    dx, dy, dz = sx[s] - cx[n], sy[s] - cy[n], sz[s] - cz[n]
                    d2 = dx * dx + dy * dy + dz * dz
                    q0 += q
                    px += q * dx
                    py += q * dy
                    pz += q * dz
                    txx += q * (3.0 * dx * dx - d2)
                    tyy += q * (3.0 * dy * dy - d2)
                    tzz += q * (3.0 * dz * dz - d2)
                    txy += 3.0 * q * dx * dy
                    txz += 3.0 * q * dx * dz
                    tyz += 3.0 * q * dy * dz
                    a, b = 15.0 * q, 3.0 * q * d2
                    oxxx += dx * (a * dx * dx - 3.0 * b)
                    oyyy += dy * (a * dy * dy - 3.0 * b)
                    ozzz += dz * (a * dz * dz - 3.0 * b)
                    oxxy += dy * (a * dx * dx - b)
                    oxxz += dz * (a * dx * dx - b)
                    oxyy += dx * (a * dy * dy - b)
                    oyyz += dz * (a * dy * dy - b)
                    oxzz += dx * (a * dz * dz - b)
                    oyzz += dy * (a * dz * dz - b)
                    oxyz += a * dx * dy * dz
        out[n, 0], out[n, 1], out[n, 2], out[n, 3] = q0, px, py, pz
        out[n, 4], out[n, 5], out[n, 6] = txx, tyy, tzz
        out[n, 7], out[n, 8], out[n, 9] = txy, txz, tyz
        out[n, 10], out[n, 11], out[n, 12], out[n, 13] = oxxx, oyyy, ozzz, oxxy
        out[n, 14], out[n, 15], out[n, 16], out[n, 17] = oxxz, oxyy, oyyz, oxzz
        out[n, 18], out[n, 19] = oyzz, oxyz


@njit(cache=True)
def node_reach(node_lo, node_hi, order, cx, cy, cz, middle, rho, reach, open_ratio):
    """(N,) squared reach of every node: a target beyond it may use the node's moments. At
    least open_ratio times the node's radius (the farthest child source, |c_P - c| + rho_P
    over its coarse patches P), and beyond every coarse patch's own reach (|c_P - c| +
    reach_P), so that whatever a patch would open, its node opens first."""
    out = np.empty(node_lo.size)
    for n in range(node_lo.size):
        radius = 0.0
        far = 0.0
        for k in range(node_lo[n], node_hi[n]):
            p = order[k]
            d = np.sqrt(
                (middle[p, 0] - cx[n]) ** 2 + (middle[p, 1] - cy[n]) ** 2
                + (middle[p, 2] - cz[n]) ** 2
            )  # fmt: skip
            radius = max(radius, d + rho[p])
            far = max(far, d + reach[p])
        out[n] = max(open_ratio * radius, far) ** 2
    return out
