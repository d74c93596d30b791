"""The boundary-element system for the total surface charge and its GMRES solve.

With sigma = sigma_f + sigma_b the total density on each patch, the corrected equation of
docs/physics.md section 5 (medium-scaled form: kt = kappa_p/kappa_m, kbar = (kt + 1)/2,
dkappa = 1 - kt, eps = eps0 kappa_m) plus kbar sigma_f + dkappa eps E_f . n on both sides is

    kbar_i sigma_i + dkappa_i [ sum_{j != i} n_i . I_ij sigma_j + s_i sigma_i ]
        = sigma_f,i - dkappa_i eps (E_ext + E_points)(r_i) . n_i,

I_ij sigma_j the field at r_i of patch j's uniform density sigma_j, s_i = H_i sqrt(a_i/pi)/4
the curvature self-term and E_points the field of the point charges. I_ij comes from the
3-point rule, or from the accurate integral for close pairs (bem/near.py). The operator is
linear in sigma. GMRES (right preconditioned, restarted) stops at ||b - A sigma|| <=
tolerance ||b|| (its residual estimate).

Own-body part: a body whose patches are its coarse mesh uses its (shape, kt) group's block,
Nself (P, P), built once in the normalised particle frame (it is scale-invariant) with the
accurate integrals for its near pairs; a refined body is summed over its own patches,
two-level when the backend is clustered (bem/clusters.py), else directly, with its near
corrections. A backend that sums all bodies at once (bem/octree.py) gives the 3-point sums of
the own body too; a coarse body then adds its block's part beyond them (shape_block), a refined
one its self-terms and near corrections.

Preconditioner: block Jacobi with each group's LU factors of kbar I + dkappa Nself: refined
patches are restricted to their parent (area-weighted mean), the block system solved, the
result prolonged to the children, and the children's deviation from their parent scaled by
the inverse diagonal; then the close pairs across bodies, solved sparse
(bem/near_smoother.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lu_factor, lu_solve
from scipy.linalg.blas import dtrmm, strmm
from scipy.sparse import csr_matrix

from edem_cli.bem.backends import columns
from edem_cli.bem.layout import Bodies, Patches, near_pairs
from edem_cli.bem.near import NEAR_FACTOR, OperatorCorrections
from edem_cli.bem.near_smoother import NearSmoother
from edem_cli.kernels.coulomb import block_normal_field, normal_field, rows_times_matrix_transposed
from edem_cli.kernels.near_field import gauss_points, patch_integrals
from edem_cli.stop import never

RESTART = 60
BLAS_FROM = 4
"""Apply a block to this many bodies at once with BLAS (a matrix product), fewer by numba."""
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


def shape_block(mesh) -> tuple[np.ndarray, csr_matrix]:
    """Nself (P, P) of a coarse mesh in its normalised frame: the 3-point rule for every pair,
    the accurate integral for pairs closer than NEAR_FACTOR patch sizes, the curvature
    self-term H sqrt(a/pi)/4 on the diagonal (dimensionless: a field per unit density); and,
    sparse, what it holds beyond the 3-point sums: those near pairs' differences and the
    diagonal (for backends that take the 3-point sums of every body, bem/octree.py)."""
    corners = np.ascontiguousarray(mesh.vertices[mesh.triangles])
    inv2 = 1.0 / mesh.semi_axes**2
    sources = gauss_points(corners, inv2).reshape(-1, 3)
    area = np.asarray(mesh.area)
    block = block_normal_field(
        *columns(mesh.centre), *columns(mesh.normal), *columns(sources), np.repeat(area / 3.0, 3)
    )
    size = np.sqrt(4.0 / np.sqrt(3.0) * area)
    pairs = near_pairs(np.asarray(mesh.centre), np.asarray(mesh.centre), NEAR_FACTOR * size)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    i, j = pairs[:, 0], pairs[:, 1]
    exact = np.empty((pairs.shape[0], 5))
    patch_integrals(
        np.ascontiguousarray(mesh.centre[i]),
        corners[j],
        np.ascontiguousarray(np.broadcast_to(inv2, (pairs.shape[0], 3))),
        exact,
    )
    accurate = np.einsum("kd,kd->k", mesh.normal[i], exact[:, :3]) * area[j] / exact[:, 4]
    self_term = mesh.mean_curvature * np.sqrt(area / np.pi) / 4.0
    diagonal = np.arange(block.shape[0])
    beyond = csr_matrix(
        (
            np.concatenate((accurate - block[i, j], self_term)),
            (np.concatenate((i, diagonal)), np.concatenate((j, diagonal))),
        ),
        shape=block.shape,
    )
    block[i, j] = accurate
    block[diagonal, diagonal] = self_term
    return block, beyond


class FactorProduct:
    """A x from scipy's LU factors (lu, piv) of a square A, without A: LAPACK's row
    interchanges give P^T A = A[order] = L U, so A x = (L (U x))[argsort(order)], two
    triangular products (BLAS trmm) of the packed factors."""

    def __init__(self, factors):
        self.lu, pivots = factors
        order = np.arange(self.lu.shape[0])
        for k, swap in enumerate(pivots):  # once per run and shape
            order[k], order[swap] = order[swap], order[k]
        self.unpermute = np.argsort(order)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """A x for x (P, n), in the factors' precision (float32 or float64), returned as
        float64."""
        trmm = strmm if self.lu.dtype == np.float32 else dtrmm
        x = x.astype(self.lu.dtype)
        upper = trmm(1.0, self.lu, x, lower=0, diag=0)
        product = trmm(1.0, self.lu, upper, lower=1, diag=1, overwrite_b=True)
        return product[self.unpermute].astype(np.float64)


class OwnBlock:
    """One (shape, kt) group's own-body operator, fixed for the run: the LU factors of
    kbar I + dkappa Nself (the preconditioner), Nself's part beyond the 3-point sums and its
    diagonal (shape_block), and Nself itself unless the backend sums every body
    (`dense = False`): then Nself z is recovered from the factors, (P L U z - kbar z) / dkappa,
    for the preconditioner's smoother only. The factors are single precision, so a group
    costs one P x P float32 matrix instead of two float64 ones (the 64-body pile: 0.65 GB
    instead of 2.6)."""

    def __init__(self, mesh, kt: float, dense: bool = True):
        block, self.beyond = shape_block(mesh)
        self.size = block.shape[0]
        self.kt = float(kt)
        self.diagonal = np.diagonal(block).copy()
        system = (1.0 - kt) * block
        system[np.diag_indices_from(system)] += (kt + 1.0) / 2.0
        # single precision: the factors only precondition (GMRES keeps the preconditioned
        # vectors, so their rounding does not reach the solution), at half the memory
        self.factors = lu_factor(system.astype(np.float32), overwrite_a=True)
        del system
        dense = dense or kt == 1.0  # dkappa = 0: Nself cannot be recovered (nor is it used)
        self.block = block if dense else None
        self.factor_product = None if dense else FactorProduct(self.factors)

    def product(self, rows: np.ndarray) -> np.ndarray:
        """rows (n, P) @ Nself.T: Nself applied to each of n bodies' densities."""
        if self.block is not None:
            return apply_block(self.block, rows)
        product = self.factor_product(rows.T).T
        return (product - (self.kt + 1.0) / 2.0 * rows) / (1.0 - self.kt)

    def solve(self, rows: np.ndarray) -> np.ndarray:
        """rows (n, P) -> (kbar I + dkappa Nself)^-1 applied to each row (single precision)."""
        return lu_solve(self.factors, rows.T.astype(np.float32)).T.astype(np.float64)


class ShapeBlocks:
    """Per (shape, kt) group, fixed for the run: its OwnBlock, and the coarse indices of the
    group's bodies; `dense` as OwnBlock's."""

    def __init__(self, bodies: Bodies, dense: bool = True):
        self.groups = []
        self.bodies = bodies
        key = np.column_stack((bodies.shape.astype(float), bodies.kt))
        for shape, kt in np.unique(key, axis=0):
            members = np.flatnonzero((bodies.shape == shape) & (bodies.kt == kt))
            self.groups.append((members, OwnBlock(bodies.meshes[int(shape)], kt, dense)))

    def plan(self, patches: Patches, corrections: OperatorCorrections, clusters=None, check=never):
        return SolvePlan(self, patches, corrections, clusters, check)


class SolvePlan:
    """The operator and preconditioner for one patch set. Bodies whose patches are their coarse
    mesh use the fixed blocks (batched matrix products); refined bodies are summed over their
    own patches (two-level with clusters, else directly), with their near corrections."""

    def __init__(
        self,
        blocks: ShapeBlocks,
        patches: Patches,
        corrections: OperatorCorrections,
        clusters=None,
        check=never,
    ):
        self.check = check
        """The stop request's check (stop.py)."""
        self.patches = patches
        self.corrections = corrections
        self.clusters = clusters
        """bem/clusters.py: refined bodies' own patches summed two-level (None: directly)."""
        start = patches.body_start
        plain = ~patches.refined
        self.groups = []
        for members, own in blocks.groups:
            size = own.size
            self.groups.append(
                (
                    (start[members][:, None] + np.arange(size)).ravel(),
                    (blocks.bodies.coarse_start[members][:, None] + np.arange(size)).ravel(),
                    plain[members].repeat(size),
                    own,
                )
            )
        self.refined_rows = np.flatnonzero(patches.refined[patches.body])
        refined = np.flatnonzero(patches.refined)
        self.own_list_start = np.zeros(patches.body_start.size, dtype=np.int64)
        self.own_list_start[refined + 1] = 1
        self.own_list_start = np.cumsum(self.own_list_start)
        self.own_list = refined.astype(np.int64)
        """Per body, the bodies of its own two-level sum: itself when refined."""
        self.coarse_count = blocks.bodies.coarse_count
        self.diagonal = patches.kbar + patches.dkappa * patches.self_term
        weight = np.bincount(patches.parent, weights=patches.area, minlength=self.coarse_count)
        self.coarse_weight = np.where(weight > 0, weight, 1.0)
        self.sum_tree = None
        """The backend's tree of these patches, when it sums all bodies at once (built at the
        first product)."""
        self.smoother = NearSmoother(
            patches, corrections, self.diagonal, self.restrict, self.coarse_off_diagonal, check
        )

    def release(self) -> None:
        """Drop the sums' tree and the smoother's factors once the solve is done: the smoother
        refers back to the plan, so without this they wait for the cycle collector."""
        self.sum_tree = None
        self.smoother = None

    def source_charge(self, sigma: np.ndarray) -> np.ndarray:
        """(3 M,) the charge of each 3-point source for densities sigma (M,)."""
        return np.repeat(sigma * self.patches.area / 3.0, 3)

    def own_normal_field(self, sigma: np.ndarray) -> np.ndarray:
        """(M,) normal field at each patch of its own body's charges, self-term included."""
        p = self.patches
        out = np.empty(p.count)
        for rows, _, plain, own in self.groups:
            rows = rows[plain]
            out[rows] = own.product(sigma[rows].reshape(-1, own.size)).ravel()
        if self.refined_rows.size and self.clusters is not None:
            rows = self.refined_rows
            part = np.empty(rows.size)
            self.clusters.normal_field(
                p.position[rows], p.normal[rows], p.body[rows], rows, p.source,
                self.source_charge(sigma), self.own_list_start, self.own_list, part, self.check,
            )  # fmt: skip
        elif self.refined_rows.size:
            part = np.empty(self.refined_rows.size)
            normal_field(
                *columns(p.position),
                *columns(p.normal),
                p.body,
                *columns(p.source),
                self.source_charge(sigma),
                p.source_start,
                True,
                np.arange(p.count),
                self.refined_rows,
                part,
            )
        if self.refined_rows.size:
            rows = self.refined_rows
            out[rows] = part + p.self_term[rows] * sigma[rows]
        return out

    def apply(self, backend, sigma: np.ndarray) -> np.ndarray:
        """A sigma (see the module docstring)."""
        p = self.patches
        if backend.sums_own_bodies:
            if self.sum_tree is None:
                self.sum_tree = backend.operator_tree(p)
            field = backend.all_normal_field(self.sum_tree, p.normal, self.source_charge(sigma))
            field += self.own_part_beyond_point_sums(sigma)
        else:
            field = backend.normal_field(
                p.position, p.normal, p.body, p.source, self.source_charge(sigma), p.source_start
            )
            field += self.own_normal_field(sigma)
        field += self.corrections.normal_field(sigma, p.count)
        return p.kbar * sigma + p.dkappa * field

    def own_part_beyond_point_sums(self, sigma: np.ndarray) -> np.ndarray:
        """(M,) what a body's own part adds to the 3-point sums over all other patches of every
        body: the self-term on refined bodies (their near corrections come separately), and
        on coarse bodies their block less the 3-point sums over their own other patches."""
        p = self.patches
        out = p.self_term * sigma
        for rows, _, plain, own in self.groups:
            rows = rows[plain]
            if rows.size:  # the 3-point sums are scale- and rotation-free, as the block
                out[rows] = (own.beyond @ sigma[rows].reshape(-1, own.size).T).T.ravel()
        return out

    def restrict(self, values: np.ndarray) -> np.ndarray:
        """(C,) the area-weighted mean of values (M,) over each coarse patch's children."""
        p = self.patches
        return (
            np.bincount(p.parent, weights=values * p.area, minlength=self.coarse_count)
            / self.coarse_weight
        )

    def coarse_off_diagonal(self, coarse: np.ndarray) -> np.ndarray:
        """(C,) (Nself - diag Nself) coarse on every body: the own-body coupling of the coarse
        patches without the self-terms."""
        out = np.empty_like(coarse)
        for _, index, _, own in self.groups:
            rows = coarse[index].reshape(-1, own.size)
            out[index] = (own.product(rows) - rows * own.diagonal).ravel()
        return out

    def precondition(self, residual: np.ndarray) -> np.ndarray:
        """Block Jacobi (module docstring), then the near smoother (bem/near_smoother.py)."""
        p = self.patches
        coarse = self.restrict(residual)
        solved = np.zeros_like(coarse)
        for _, index, _, own in self.groups:
            solved[index] = own.solve(coarse[index].reshape(-1, own.size)).ravel()
        block_jacobi = solved[p.parent] + (residual - coarse[p.parent]) / self.diagonal
        return self.smoother.smooth(residual, block_jacobi)


def gmres(
    operator,
    preconditioner,
    rhs: np.ndarray,
    guess: np.ndarray,
    tolerance: float,
    restart: int = RESTART,
    max_iterations: int = MAX_ITERATIONS,
    check=never,
):
    """Right-preconditioned restarted GMRES (Saad & Schultz 1986) with modified Gram-Schmidt
    and Givens rotations. A cycle ends on the Givens residual estimate; a restart recomputes
    the true residual. check() (stop.py) runs before every iteration. Returns (x,
    SolveReport)."""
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
            check()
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
