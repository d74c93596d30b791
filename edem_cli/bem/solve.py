"""The boundary-element system for the total surface charge and its GMRES solve.

With sigma = sigma_f + sigma_b the total density on each patch, the corrected equation of
docs/physics.md section 5 (medium-scaled form: kt = kappa_p/kappa_m, kbar = (kt + 1)/2,
dkappa = 1 - kt, eps = eps0 kappa_m) plus kbar sigma_f + dkappa eps E_f . n on both sides is

    kbar_i sigma_i + dkappa_i [ sum_{j != i} n_i . I_ij a_j sigma_j + s_i sigma_i ]
        = sigma_f,i - dkappa_i eps (E_ext + E_points)(r_i) . n_i,

I_ij = (r_i - r_j)/(4 pi |r_i - r_j|^3), s_i = H_i sqrt(a_i/pi)/4 the curvature self-term and
E_points the field of the point charges. The operator is linear in sigma. GMRES (right
preconditioned, restarted) stops at ||b - A sigma|| <= tolerance ||b|| (its residual estimate).

Preconditioner: block Jacobi with each (shape, kt)'s own coarse intra-particle block, the same
in the particle frame for every body of that shape, LU-factorised once. Refined patches are
restricted to their parent (area-weighted mean), the block system solved, the result
prolonged to the children, and the children's deviation from their parent scaled by the
inverse diagonal.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lu_factor, lu_solve

from edem_cli.bem.backends import columns
from edem_cli.bem.layout import Bodies, Patches
from edem_cli.kernels.coulomb import block_normal_field, normal_field, rows_times_matrix_transposed

RESTART = 60
BLAS_FROM = 4
"""Apply a block to this many bodies at once with BLAS (a matrix product), fewer by numba."""
REFINED_CACHE_BYTES = 1 << 30
REFINED_BLOCK_MAX = 2500
"""Refined bodies with more patches are summed directly (a new pattern would cost a dense
factorisation of this size, about 0.3 s)."""
MAX_ITERATIONS = 600


@dataclass
class SolveReport:
    iterations: int
    residual: float
    """Final ||b - A x|| / ||b|| (the GMRES estimate when it converged within a cycle)."""
    converged: bool


def apply_block(matrix: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """rows (n, P) @ matrix.T: `matrix` applied to each of n bodies' densities."""
    if rows.shape[0] >= BLAS_FROM:
        return rows @ matrix.T
    return rows_times_matrix_transposed(np.ascontiguousarray(rows), matrix)


class ShapeBlocks:
    """Per (shape, kt) group, fixed for the run: the coarse intra-particle block of the normal
    field with the self-terms on its diagonal, Nself (P, P), in the normalised particle frame
    (it is scale-invariant), and the LU factors of kbar I + dkappa Nself; plus the coarse indices
    of the group's bodies."""

    def __init__(self, bodies: Bodies):
        self.groups = []
        self.bodies = bodies
        key = np.column_stack((bodies.shape.astype(float), bodies.kt))
        for shape, kt in np.unique(key, axis=0):
            members = np.flatnonzero((bodies.shape == shape) & (bodies.kt == kt))
            mesh = bodies.meshes[int(shape)]
            block = block_normal_field(
                *columns(mesh.centre), *columns(mesh.normal), np.asarray(mesh.area)
            )
            block[np.diag_indices_from(block)] = (
                mesh.mean_curvature * np.sqrt(mesh.area / np.pi) / 4.0
            )
            system = (1.0 - kt) * block
            system[np.diag_indices_from(system)] += (kt + 1.0) / 2.0
            self.groups.append((members, block, lu_factor(system, overwrite_a=True)))
        self.refined = OrderedDict()
        """(shape, kt, refinement pattern) -> (Nself, LU factors) of a refined body, built from
        the normalised particle-frame patches (so the same bits whenever it is built: resumed
        runs match) and kept up to REFINED_CACHE_BYTES, least recently used first out."""

    def plan(self, patches: Patches) -> SolvePlan:
        return SolvePlan(self, patches)

    def refined_block(self, patches: Patches, body: int):
        """The (Nself, LU factors) of a refined body's patch set, or None above
        REFINED_BLOCK_MAX patches (then it is summed directly)."""
        lo, hi = patches.body_start[body], patches.body_start[body + 1]
        if hi - lo > REFINED_BLOCK_MAX:
            return None
        local = patches.parent[lo:hi] - self.bodies.coarse_start[body]
        key = (int(self.bodies.shape[body]), float(self.bodies.kt[body]), local.tobytes())
        if key in self.refined:
            self.refined.move_to_end(key)
            return self.refined[key]
        rows = slice(lo, hi)
        frame = patches.frame
        block = block_normal_field(
            *columns(frame.centre[rows]), *columns(frame.normal[rows]), frame.area[rows]
        )
        block[np.diag_indices_from(block)] = (
            frame.curvature[rows] * np.sqrt(frame.area[rows] / np.pi) / 4.0
        )
        kt = self.bodies.kt[body]
        system = (1.0 - kt) * block
        system[np.diag_indices_from(system)] += (kt + 1.0) / 2.0
        entry = (block, lu_factor(system, overwrite_a=True))
        self.refined[key] = entry
        while sum(2 * b.nbytes for b, _ in self.refined.values()) > REFINED_CACHE_BYTES:
            self.refined.popitem(last=False)
        return entry


class SolvePlan:
    """The operator and preconditioner for one patch set. Bodies whose patches are their coarse
    mesh use the fixed blocks (batched matrix products), refined bodies their cached block if
    there is one; the other refined bodies are summed directly."""

    def __init__(self, blocks: ShapeBlocks, patches: Patches):
        self.patches = patches
        start = patches.body_start
        plain = np.diff(start) == np.diff(blocks.bodies.coarse_start)  # no patch refined
        cached = np.zeros(plain.size, dtype=bool)
        self.cached = []
        for body in np.flatnonzero(~plain):
            entry = blocks.refined_block(patches, body)
            if entry is not None:
                cached[body] = True
                self.cached.append((slice(start[body], start[body + 1]), *entry))
        self.groups = []
        for members, block, factors in blocks.groups:
            size = block.shape[0]
            coarse = members[~cached[members]]  # cached bodies are preconditioned exactly
            self.groups.append(
                (
                    (start[members][:, None] + np.arange(size)).ravel(),
                    (blocks.bodies.coarse_start[coarse][:, None] + np.arange(size)).ravel(),
                    plain[members].repeat(size),
                    size,
                    block,
                    factors,
                )
            )
        plain |= cached  # summed with their own blocks
        self.refined_rows = np.flatnonzero(~plain[patches.body])
        self.coarse_count = blocks.bodies.coarse_count
        self.diagonal = patches.kbar + patches.dkappa * patches.self_term
        weight = np.bincount(patches.parent, weights=patches.area, minlength=self.coarse_count)
        self.coarse_weight = np.where(weight > 0, weight, 1.0)

    def own_normal_field(self, sigma: np.ndarray) -> np.ndarray:
        """(M,) normal field at each patch of its own body's charges, self-term included."""
        p = self.patches
        out = np.empty(p.count)
        for rows, _, plain, size, block, _ in self.groups:
            rows = rows[plain]
            out[rows] = apply_block(block, sigma[rows].reshape(-1, size)).ravel()
        for rows, block, _ in self.cached:
            out[rows] = apply_block(block, sigma[rows][None, :])[0]
        if self.refined_rows.size:
            part = np.empty(self.refined_rows.size)
            normal_field(
                *columns(p.position),
                *columns(p.normal),
                sigma * p.area,
                p.body,
                p.body_start,
                self.refined_rows,
                True,
                part,
            )
            out[self.refined_rows] = (
                part + p.self_term[self.refined_rows] * sigma[self.refined_rows]
            )
        return out

    def apply(self, backend, sigma: np.ndarray) -> np.ndarray:
        """A sigma (see the module docstring)."""
        p = self.patches
        field = backend.normal_field(p.position, p.normal, sigma * p.area, p.body, p.body_start)
        field += p.self_term * sigma if backend.sums_own_body else self.own_normal_field(sigma)
        return p.kbar * sigma + p.dkappa * field

    def precondition(self, residual: np.ndarray) -> np.ndarray:
        p = self.patches
        coarse = (
            np.bincount(p.parent, weights=residual * p.area, minlength=self.coarse_count)
            / self.coarse_weight
        )
        solved = np.zeros_like(coarse)
        for _, index, _, size, _, factors in self.groups:
            solved[index] = lu_solve(factors, coarse[index].reshape(-1, size).T).T.ravel()
        out = solved[p.parent] + (residual - coarse[p.parent]) / self.diagonal
        for rows, _, factors in self.cached:
            out[rows] = lu_solve(factors, residual[rows])
        return out


def gmres(
    operator,
    preconditioner,
    rhs: np.ndarray,
    guess: np.ndarray,
    tolerance: float,
    restart: int = RESTART,
    max_iterations: int = MAX_ITERATIONS,
):
    """Right-preconditioned restarted GMRES (Saad & Schultz 1986) with modified Gram-Schmidt
    and Givens rotations. A cycle ends on the Givens residual estimate; a restart recomputes
    the true residual. Returns (x, SolveReport)."""
    norm_b = np.linalg.norm(rhs)
    x = guess.copy()
    if norm_b == 0.0:
        return np.zeros_like(rhs), SolveReport(0, 0.0, True)
    iterations = 0
    r = rhs - operator(x)
    beta = np.linalg.norm(r)
    while beta > tolerance * norm_b and iterations < max_iterations:
        m = min(restart, max_iterations - iterations)
        basis = np.empty((m + 1, rhs.size))
        basis[0] = r / beta
        hessenberg = np.zeros((m + 1, m))
        cs, sn = np.zeros(m), np.zeros(m)
        g = np.zeros(m + 1)
        g[0] = beta
        zs = []
        k = 0
        for k in range(m):
            z = preconditioner(basis[k])
            zs.append(z)
            w = operator(z)
            for i in range(k + 1):
                hessenberg[i, k] = w @ basis[i]
                w -= hessenberg[i, k] * basis[i]
            next_norm = np.linalg.norm(w)
            hessenberg[k + 1, k] = next_norm
            if next_norm > 0.0:
                basis[k + 1] = w / next_norm
            for i in range(k):
                a, b = hessenberg[i, k], hessenberg[i + 1, k]
                hessenberg[i, k], hessenberg[i + 1, k] = (
                    cs[i] * a + sn[i] * b,
                    -sn[i] * a + cs[i] * b,
                )
            denom = np.hypot(hessenberg[k, k], hessenberg[k + 1, k])
            cs[k], sn[k] = hessenberg[k, k] / denom, hessenberg[k + 1, k] / denom
            hessenberg[k, k], hessenberg[k + 1, k] = denom, 0.0
            g[k + 1], g[k] = -sn[k] * g[k], cs[k] * g[k]
            iterations += 1
            if abs(g[k + 1]) <= tolerance * norm_b or next_norm == 0.0:
                break  # converged, or the Krylov space is invariant (exact solution)
        n = k + 1
        y = np.linalg.solve(np.triu(hessenberg[:n, :n]), g[:n])
        x += np.asarray(zs).T @ y
        beta = abs(g[n])  # the Givens estimate of ||b - A x||; exact in exact arithmetic
        if beta > tolerance * norm_b and iterations < max_iterations:
            r = rhs - operator(x)  # restart from the true residual
            beta = np.linalg.norm(r)
    return x, SolveReport(iterations, beta / norm_b, bool(beta <= tolerance * norm_b))
