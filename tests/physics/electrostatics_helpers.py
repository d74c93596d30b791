"""Helpers for the electrostatics physics tests (tests/physics/test_electrostatics_*.py).

Everything here comes from outside edem_cli: rotations from scipy, closed-form laws typed out
from docs/physics.md sections 5 and 7 / textbook electrostatics, and a small dense boundary-element
solve of the docs/physics.md section 5 equation written from scratch (numpy only). edem_cli is used
only to run the code under test (InducedCharge, the CLI) and to read its patch geometry.

Run the tests with `pytest -s` to see the measured errors (each test prints one table).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation
from scipy.special import elliprg

from edem_cli.bem.induced_charge import InducedCharge

EPS0 = 8.8541878128e-12
"""Vacuum permittivity, F/m (CODATA 2018), typed out independently of edem_cli."""
MM = 1e-3
POINT_RADIUS = 1e-7
"""A sphere this small with permittivity == medium permittivity is edem's point charge."""
IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


def report(title: str, rows: list[str]) -> None:
    """Print a small table (visible with pytest -s)."""
    print(f"\n{title}")
    for row in rows:
        print(f"  {row}")


# --------------------------------------------------------------------------- rotations


def passive_matrix(q) -> np.ndarray:
    """R(q) of docs/physics.md section 1 (x_p = R (x_in - x_c)) for an (x, y, z, w) quaternion:
    the transpose of scipy's active rotation matrix (scipy also orders quaternions x, y, z, w)."""
    return Rotation.from_quat(np.asarray(q, float)).as_matrix().T


def random_quaternions(count: int, seed: int) -> np.ndarray:
    return Rotation.random(count, random_state=seed).as_quat().reshape(count, 4)


def turned(q, rotvec) -> np.ndarray:
    """The quaternion of a body of orientation q turned actively by the inertial rotation
    vector `rotvec` (rad): body axes A -> Rot A, i.e. R -> R Rot^T."""
    return (Rotation.from_rotvec(rotvec) * Rotation.from_quat(np.asarray(q, float))).as_quat()


# --------------------------------------------------------------------------- geometry


def ellipsoid_surface_area(semi_axes) -> float:
    """Exact surface area S = 4 pi abc R_G(a^-2, b^-2, c^-2) (Carlson's symmetric integral)."""
    a, b, c = (float(s) for s in semi_axes)
    return 4.0 * np.pi * a * b * c * float(elliprg(a**-2, b**-2, c**-2))


def ellipsoid_mean_curvature(points_p: np.ndarray, semi_axes) -> np.ndarray:
    """Mean curvature H = div(n)/2 of the ellipsoid x^T D x = 1 at particle-frame points on it:
    n = D x/|D x|, div n = tr D/|D x| - (D x)^T D (D x)/|D x|^3 (D = diag a^-2, b^-2, c^-2)."""
    d = 1.0 / np.asarray(semi_axes, float) ** 2
    g = points_p * d
    norm = np.linalg.norm(g, axis=1)
    return 0.5 * (d.sum() / norm - np.einsum("ij,ij->i", g, g * d) / norm**3)


def separated_ellipsoids(count: int, seed: int, gap: float = 0.3 * MM):
    """(count, 3) semi-axes (a >= b >= c, 0.5-1.5 mm) and centres whose bounding spheres are at
    least `gap` apart (rejection sampling in a cube, deterministic for a seed)."""
    rng = np.random.default_rng(seed)
    semi = np.sort(rng.uniform(0.5, 1.5, (count, 3)), axis=1)[:, ::-1] * MM
    centres: list[np.ndarray] = []
    while len(centres) < count:
        p = rng.uniform(-3.5, 3.5, 3) * MM
        k = len(centres)
        if all(
            np.linalg.norm(p - c) > semi[k, 0] + semi[i, 0] + gap for i, c in enumerate(centres)
        ):
            centres.append(p)
    return semi, np.array(centres)


# --------------------------------------------------------------------------- closed forms


def sphere_in_field_amplitude(kt: float, kbar: float, dkappa: float) -> float:
    """Amplitude s / (eps E0) of the induced density sigma_b = s cos(theta) on a neutral
    sphere in a uniform field E0, predicted by the integral equation
        kbar sigma_b + dkappa eps (E_b . n) = -dkappa eps E0 . n
    for any choice of the coefficients (kt enters only through them). For sigma_b = s cos
    theta the principal-value normal field of the sphere's own charge is E_b . n =
    s cos(theta)/(6 eps): the average of the interior value -s cos/(3 eps) (uniform field
    -s/(3 eps) inside) and the exterior value 2 s cos/(3 eps) (a dipole), which differ by the
    jump s/eps. Hence s (kbar + dkappa/6) = -dkappa eps E0."""
    return -dkappa / (kbar + dkappa / 6.0)


def sphere_in_field_conventions(kt: float) -> dict[str, float]:
    """s/(eps E0) under docs/physics.md section 5 and under the draft's misprints (eqs. 2.39-2.40,
    medium-scaled): kbar without the 1/2, dkappa with the sign flipped, and both."""
    return {
        "docs/physics.md": sphere_in_field_amplitude(kt, (kt + 1) / 2, 1 - kt),
        "kbar = kp + km": sphere_in_field_amplitude(kt, kt + 1, 1 - kt),
        "dkappa flipped": sphere_in_field_amplitude(kt, (kt + 1) / 2, kt - 1),
        "draft (both)": sphere_in_field_amplitude(kt, kt + 1, kt - 1),
    }


def sphere_dipole(radius: float, kappa_p: float, kappa_m: float, field) -> np.ndarray:
    """Induced dipole of a dielectric sphere in a uniform field (Jackson 4.4):
    p = 4 pi eps_m R^3 (kt - 1)/(kt + 2) E, eps_m = eps0 kappa_m."""
    kt = kappa_p / kappa_m
    return 4 * np.pi * EPS0 * kappa_m * radius**3 * (kt - 1) / (kt + 2) * np.asarray(field, float)


# --------------------------------------------------------------------------- edem calls


def solve(semi_axes, charge, permittivity, medium, field, position, quaternion=None, **kw):
    """One InducedCharge solve; returns (solver, solution)."""
    semi_axes = np.atleast_2d(np.asarray(semi_axes, float))
    n = semi_axes.shape[0]
    position = np.atleast_2d(np.asarray(position, float))
    quaternion = np.tile(IDENTITY, (n, 1)) if quaternion is None else np.atleast_2d(quaternion)
    solver = InducedCharge(
        semi_axes,
        np.asarray(charge, float),
        np.asarray(permittivity, float),
        medium,
        np.asarray(field, float),
        **kw,
    )
    return solver, solver.solve(position, np.asarray(quaternion, float))


def bound_density(sol) -> np.ndarray:
    """sigma_b = sigma - sigma_f on every patch (C/m^2)."""
    return sol.sigma - sol.patches.free_density


# --------------------------------------------------------------------------- dense BEM


def _onto_ellipsoid(points, semi):
    """Points (n, 3) moved onto x^T D^-2 x = 1 along the gradient (Newton), particle frame."""
    inv2 = 1.0 / np.asarray(semi, float) ** 2
    p = np.array(points, dtype=float)
    for _ in range(50):
        g = p * inv2
        f = (p * g).sum(axis=1) - 1.0
        p -= (0.5 * f / (g * g).sum(axis=1))[:, None] * g
    return p


def _pieces(corners, semi, levels):
    """Centroids (T, 4**levels, 3), projected, and flat areas (T, 4**levels) of the pieces of
    curved triangles (T, 3, 3) after `levels` midpoint subdivisions (particle frame)."""
    tris = corners[:, None]
    for _ in range(levels):
        a, b, c = tris[..., 0, :], tris[..., 1, :], tris[..., 2, :]
        shape = a.shape
        ab, bc, ca = (
            _onto_ellipsoid(((u + v) / 2).reshape(-1, 3), semi).reshape(shape)
            for u, v in ((a, b), (b, c), (c, a))
        )
        kids = [(a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca)]
        tris = np.concatenate([np.stack(k, axis=-2) for k in kids], axis=1)
    centre = _onto_ellipsoid(tris.mean(axis=2).reshape(-1, 3), semi).reshape((*tris.shape[:2], 3))
    area = 0.5 * np.linalg.norm(
        np.cross(tris[..., 1, :] - tris[..., 0, :], tris[..., 2, :] - tris[..., 0, :]), axis=-1
    )
    return centre, area


def dense_reference(
    sol,
    semi_axes,
    centres,
    quaternions,
    kt_bodies,
    medium,
    field,
    point_position=np.zeros((0, 3)),
    point_charge=np.zeros(0),
):
    """Solve docs/physics.md section 5 (medium-scaled form) from scratch on edem's patch set and
    return (sigma (M,), forces (B, 3), torques (B, 3)) on the meshed bodies.

    Taken from `sol`: the patches' collocation points, normals, areas, bodies and corners. Each
    patch's charge sits at the three points of the 3-point rule (barycentric (2/3, 1/6, 1/6),
    projected onto the ellipsoid here); a target closer than 2 patch sizes to a patch of its
    own body integrates that patch over 256 pieces instead (there must be no such pair across
    bodies: the bodies are meant to be apart); the self-term is H sqrt(a/pi)/4 with H computed
    here. The dense system kbar_i sigma_i + dkappa_i [sum_j N_ij sigma_j + s_i sigma_i] =
    sigma_f,i - dkappa_i eps (E_ext + E_points).n_i is solved by LU, any net bound charge per
    body removed (spread uniformly), then F_b = sum over b's 3-point charges of Q E_other and
    M_b = sum (x - x_b) x Q E_other. Keep M small (M^2 doubles)."""
    p = sol.patches
    eps = EPS0 * medium
    r, n, area, body = p.position, p.normal, p.area, p.body
    count = int(body.max()) + 1
    semi_axes = np.atleast_2d(semi_axes)
    matrices = [passive_matrix(q) for q in quaternions]
    scale = semi_axes.min(axis=1)
    curvature = np.empty(r.shape[0])
    gauss = np.empty((r.shape[0], 3, 3))
    for b in range(count):
        pick = np.flatnonzero(body == b)
        local = (r[pick] - centres[b]) @ matrices[b].T
        curvature[pick] = ellipsoid_mean_curvature(local, semi_axes[b])
        corners = p.frame.corners[pick] * scale[b]
        for q, w in enumerate(
            ((2 / 3, 1 / 6, 1 / 6), (1 / 6, 2 / 3, 1 / 6), (1 / 6, 1 / 6, 2 / 3))
        ):
            flat = np.einsum("k,tkd->td", np.array(w), corners)
            gauss[pick, q] = _onto_ellipsoid(flat, semi_axes[b]) @ matrices[b] + centres[b]
    diff = r[:, None, None, :] - gauss[None]
    dist = np.linalg.norm(diff, axis=3)
    kernel = np.einsum("ik,ijqk->ij", n, diff / dist[..., None] ** 3) / (4 * np.pi) * area[None] / 3
    size = np.sqrt(4 / np.sqrt(3) * area)
    centre_distance = np.linalg.norm(r[:, None] - r[None], axis=2)
    near = (centre_distance < 2 * size[None]) & ~np.eye(r.shape[0], dtype=bool)
    assert not (near & (body[:, None] != body[None])).any(), "bodies too close for this reference"
    for b in range(count):
        pick = np.flatnonzero(body == b)
        corners = p.frame.corners[pick] * scale[b]
        piece_centre, piece_area = _pieces(corners, semi_axes[b], 4)
        piece_area *= (area[pick] / piece_area.sum(axis=1))[:, None]
        piece_centre = piece_centre @ matrices[b] + centres[b]
        for i, j in zip(*np.nonzero(near[np.ix_(pick, pick)])):
            d = r[pick[i]] - piece_centre[j]
            e = (piece_area[j][:, None] * d / np.linalg.norm(d, axis=1)[:, None] ** 3).sum(axis=0)
            kernel[pick[i], pick[j]] = n[pick[i]] @ e / (4 * np.pi)
    kernel[np.diag_indices_from(kernel)] = curvature * np.sqrt(area / np.pi) / 4
    kt = np.asarray(kt_bodies, float)[body]
    system = np.diag((kt + 1) / 2) + (1 - kt)[:, None] * kernel
    surface = np.bincount(body, weights=area, minlength=count)
    free = p.free_density
    e_points = np.zeros_like(r)
    for x, q in zip(point_position, point_charge):
        d = r - x
        e_points += q * d / (4 * np.pi * eps * np.linalg.norm(d, axis=1)[:, None] ** 3)
    rhs = free - (1 - kt) * eps * np.einsum("ij,ij->i", n, np.asarray(field, float) + e_points)
    sigma = np.linalg.solve(system, rhs)
    leak = np.bincount(body, weights=(sigma - free) * area, minlength=count)
    sigma = sigma - (leak / surface)[body]
    charge = np.repeat(sigma * area / 3, 3)
    x = gauss.reshape(-1, 3)
    owner = np.repeat(body, 3)
    d = x[:, None] - x[None]
    dist = np.linalg.norm(d, axis=2)
    other = owner[:, None] != owner[None]
    green = np.where(other[..., None], d / np.where(other, dist, 1.0)[..., None] ** 3, 0.0)
    e_other = np.einsum("ijk,j->ik", green, charge) / (4 * np.pi * eps) + field
    for xp, q in zip(point_position, point_charge):
        d = x - xp
        e_other += q * d / (4 * np.pi * eps * np.linalg.norm(d, axis=1)[:, None] ** 3)
    f = charge[:, None] * e_other
    arm = x - np.asarray(centres)[owner]
    force = np.array([f[owner == b].sum(axis=0) for b in range(count)])
    torque = np.array([np.cross(arm[owner == b], f[owner == b]).sum(axis=0) for b in range(count)])
    return sigma, force, torque


# --------------------------------------------------------------------------- the CLI


def run_edem(cwd: Path, *args: str, cache: Path, timeout: float = 300):
    """`python -m edem_cli ARGS` in cwd, with the mesh cache in `cache`."""
    env = dict(os.environ, EDEM_CACHE_DIR=str(cache))
    return subprocess.run(
        [sys.executable, "-m", "edem_cli", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def check_ok(result) -> None:
    assert result.returncode == 0 and "Traceback" not in result.stderr, (
        f"exit {result.returncode}\n--- stdout ---\n{result.stdout}\n--- stderr ---\n"
        f"{result.stderr}"
    )
