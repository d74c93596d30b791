"""Benchmark A.1: a point charge near a neutral dielectric sphere (draft Appendix A.1, Fig. 1).

Checked quantity: the interaction energy U of a charge q at distance d from the surface of a
neutral sphere (radius R, relative permittivity kappa_p) in a medium kappa_m, normalised by
U0 = q^2 / (eps0 kappa_m R), against the corrected series of docs/physics.md section 7
(references.point_charge_sphere_energy):

    U/U0 = 1/(8 pi) sum_{n>=1} n (1 - kt) / ((1 + kt) n + 1) (R/(R + d))^(2n+2),  kt = kp/km.

The draft's eq. (A1) is misprinted (its factor 1/(1 + (d/R)^(2(n+1))) diverges for d < R);
the force on the charge, -dU/dd (references.point_charge_sphere_force), is reported too
(normalised by F0 = q^2/(eps0 kappa_m R^2)), not graded.

edem side: edem_cli.bem.induced_charge.InducedCharge, the solver of the electrostatics stage of
`edem run`, with the case-file defaults (tolerance, backend, local refinement) and the run's
mesh cache. The charge is a sphere of radius 1e-7 R whose permittivity equals the medium's:
the solver treats such a body as an exact point charge (bem/layout.py). Units: SI (R = 1 mm,
q = 1 pC).

Grading (per row): |U/U_ref - 1| <= 1% for d/R >= 0.2, <= 3% for 0.1 <= d/R < 0.2 and <= 5%
below 0.1. Headline: the largest error at d/R >= 0.2, at 956 patches, kt = 2.5 (the value of
A.2; the draft does not state A.1's), kappa_m = 1; the full run adds kappa_m = 2
(kappa_p = 5, same kt: same U/U0, graded alike) and an ungraded mesh-convergence series.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from edem_cli.constants import VACUUM_PERMITTIVITY
from edem_cli.mesh.cache import mesh_cache_dir
from edem_cli.validation import references
from edem_cli.validation.common import (
    Result,
    electrostatics_defaults,
    new_figure,
    panel_label,
    save_figure,
    write_csv,
)

RADIUS = 1.0e-3  # m
CHARGE = 1.0e-12  # C
POINT_RADIUS = 1.0e-7  # of RADIUS: the point charge's sphere
DIRECTION = np.array([0.36, 0.48, 0.80])
"""Unit vector from the sphere's centre to the charge: a generic direction, so that the
charge sits over no particular vertex or patch centre of the mesh."""
KAPPA_P, KAPPA_M = 2.5, 1.0
PATCHES = 956
D_OVER_R = (0.05, 0.07, 0.1, 0.14, 0.2, 0.3, 0.45, 0.65, 0.9, 1.2, 1.6, 2.0)
D_OVER_R_QUICK = (0.05, 0.1, 0.2, 0.5, 1.0, 2.0)
CONVERGENCE = {True: (400, 956, 2500), False: (400, 956, 2500, 5000)}
"""patches_per_unit_sphere of the convergence series (full run), with (True) and without local
refinement. A refined solve builds and inverts its body's dense block for every new
refinement pattern (bem/solve.py), about 10 s at 5000 patches, hence no refined 5000."""
TOLERANCE = 0.01


def row_tolerance(d_over_r: float) -> float:
    """Bound on |U/U_ref - 1| at d/R: 1% from 0.2, 3% from 0.1, 5% below."""
    return 0.01 if d_over_r >= 0.2 else (0.03 if d_over_r >= 0.1 else 0.05)


def build(kappa_p: float, kappa_m: float, patches: int, refine: bool | None = None):
    """The induced-charge solver of the sphere (particle 0) and the point charge (particle 1),
    with the [electrostatics] defaults of a case file unless `refine` is given."""
    from edem_cli.bem.induced_charge import InducedCharge

    config = electrostatics_defaults()
    semi_axes = np.array([[RADIUS] * 3, [POINT_RADIUS * RADIUS] * 3])
    return InducedCharge(
        semi_axes,
        np.array([0.0, CHARGE]),
        np.array([kappa_p, kappa_m]),
        kappa_m,
        np.zeros(3),
        patches,
        config.tolerance,
        config.backend,
        config.local_refinement if refine is None else refine,
        mesh_cache_dir(),
    )


def reference(d_over_r, kappa_p: float, kappa_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(U/U0, F/F0) of the series at d/R, U0 = q^2/(eps0 km R), F0 = q^2/(eps0 km R^2)."""
    d = np.asarray(d_over_r, dtype=float) * RADIUS
    scale = CHARGE**2 / (VACUUM_PERMITTIVITY * kappa_m * RADIUS)
    energy = references.point_charge_sphere_energy(CHARGE, d, RADIUS, kappa_p, kappa_m)
    force = references.point_charge_sphere_force(CHARGE, d, RADIUS, kappa_p, kappa_m)
    return np.asarray(energy) / scale, np.asarray(force) * RADIUS / scale


def compute(solver, kappa_m: float, d_over_r) -> dict[str, np.ndarray]:
    """Solve at every d/R: U/U0, the radial force on the charge F/F0 (> 0 repulsive) and the
    patch count of each solve (coarse mesh plus local refinement)."""
    scale = CHARGE**2 / (VACUUM_PERMITTIVITY * kappa_m * RADIUS)
    quaternion = np.tile([0.0, 0.0, 0.0, 1.0], (2, 1))
    energy, force, count = [], [], []
    for d in d_over_r:
        position = np.vstack((np.zeros(3), (1.0 + d) * RADIUS * DIRECTION))
        solution = solver.solve(position, quaternion)
        energy.append(solution.energy / scale)
        force.append(solution.force[1] @ DIRECTION * RADIUS / scale)
        count.append(solution.patches.count)
    return {"energy": np.array(energy), "force": np.array(force), "solve_patches": np.array(count)}


def compare(
    d_over_r, computed: dict, kappa_p: float, kappa_m: float, mesh_patches: int, graded: bool = True
) -> list[dict]:
    """One row per distance: the report.json keys, then kappa_p, kappa_m, solve_patches, the
    row's tolerance (None when not graded) and the radial force on the charge F/F0 (> 0
    repulsive), its reference and relative error (reported, not graded)."""
    energy_ref, force_ref = reference(d_over_r, kappa_p, kappa_m)
    rows = []
    for k, d in enumerate(d_over_r):
        rows.append(
            {
                "d_over_R": float(d),
                "patches": int(mesh_patches),
                "computed": float(computed["energy"][k]),
                "reference": float(energy_ref[k]),
                "rel_error": float(abs(computed["energy"][k] / energy_ref[k] - 1.0)),
                "kappa_p": kappa_p,
                "kappa_m": kappa_m,
                "solve_patches": int(computed["solve_patches"][k]),
                "tolerance": row_tolerance(d) if graded else None,
                "F_over_F0": float(computed["force"][k]),
                "F_over_F0_reference": float(force_ref[k]),
                "force_rel_error": float(abs(computed["force"][k] / force_ref[k] - 1.0)),
            }
        )
    return rows


def _series(kappa_p, kappa_m, patches, refine, d_over_r, graded) -> list[dict]:
    solver = build(kappa_p, kappa_m, patches, refine)
    mesh_patches = solver.bodies.meshes[0].area.size
    return compare(
        d_over_r, compute(solver, kappa_m, d_over_r), kappa_p, kappa_m, mesh_patches, graded
    )


def plot(out: Path, graded: list[dict], convergence: dict[str, list[dict]]) -> str:
    """Fig. 1: (a) U/U0 against d/R, curve = series, markers = edem; (b) the relative error
    of every series (graded and convergence) with the grading bounds."""
    fig, (ax, err) = new_figure(2)
    curve = np.geomspace(0.04, 2.2, 300)
    ax.plot(
        curve,
        reference(curve, KAPPA_P, KAPPA_M)[0],
        "k-",
        label=f"corrected series, $\\kappa_p/\\kappa_m$ = {KAPPA_P / KAPPA_M:g}",
    )
    for kappa_m, marker in ((1.0, "o"), (2.0, "x")):
        rows = [r for r in graded if r["kappa_m"] == kappa_m]
        if rows:
            ax.plot(
                [r["d_over_R"] for r in rows],
                [r["computed"] for r in rows],
                marker,
                mfc="none",
                label=f"edem, {rows[0]['patches']} patches, $\\kappa_m$ = {kappa_m:g}",
            )
    ax.set_xscale("log")
    ax.set_xlabel("d / R  (charge-to-surface distance over sphere radius, 1)")
    ax.set_ylabel(r"$U / U_0$,  $U_0 = q^2/(\epsilon_0 \kappa_m R)$  (1)")
    ax.legend(fontsize=8, loc="lower right")
    panel_label(ax, "(a)")
    for label, rows in convergence.items():
        style = "--" if "no refinement" in label else "-"
        err.plot(
            [r["d_over_R"] for r in rows],
            [max(r["rel_error"], 1e-6) for r in rows],
            style,
            marker=".",
            label=label,
        )
    steps = np.array([0.04, 0.1, 0.1, 0.2, 0.2, 2.2])
    err.plot(
        steps,
        [row_tolerance(d) for d in (0.05, 0.05, 0.1, 0.1, 0.2, 0.2)],
        "k:",
        label="grading bound",
    )
    err.set_xscale("log")
    err.set_yscale("log")
    err.set_xlabel("d / R  (1)")
    err.set_ylabel(r"$|U/U_\mathrm{ref} - 1|$  (1)")
    err.legend(fontsize=7, loc="upper right")
    panel_label(err, "(b)")
    return save_figure(fig, out / "a1_energy.png")


def write_table(out: Path, graded: list[dict], convergence: dict[str, list[dict]]) -> str:
    """a1_energy.csv: every computed point (graded and convergence series) and the curve."""
    header = [
        "series",
        "kappa_p",
        "kappa_m",
        "patches",
        "solve_patches",
        "d_over_R",
        "U_over_U0",
        "U_over_U0_reference",
        "rel_error",
        "F_over_F0",
        "F_over_F0_reference",
        "force_rel_error",
        "tolerance",
    ]
    keys = [
        "kappa_p",
        "kappa_m",
        "patches",
        "solve_patches",
        "d_over_R",
        "computed",
        "reference",
        "rel_error",
        "F_over_F0",
        "F_over_F0_reference",
        "force_rel_error",
        "tolerance",
    ]
    lines = [["graded"] + [r[k] for k in keys] for r in graded]
    lines += [[label] + [r[k] for k in keys] for label, rows in convergence.items() for r in rows]
    curve = np.geomspace(0.04, 2.2, 60)
    energy, force = reference(curve, KAPPA_P, KAPPA_M)
    lines += [
        [
            "reference",
            KAPPA_P,
            KAPPA_M,
            None,
            None,
            float(d),
            None,
            float(u),
            None,
            None,
            float(f),
            None,
            None,
        ]
        for d, u, f in zip(curve, energy, force)
    ]
    return write_csv(out / "a1_energy.csv", header, lines)


def run(out: Path, quick: bool = False) -> Result:
    """A.1 at 956 patches (kappa_m = 1, and 2 in the full run) plus, in the full run, the
    convergence series; writes a1_energy.png and a1_energy.csv."""
    start = time.perf_counter()
    d_over_r = D_OVER_R_QUICK if quick else D_OVER_R
    graded = _series(KAPPA_P, KAPPA_M, PATCHES, None, d_over_r, True)
    if not quick:
        graded += _series(2.0 * KAPPA_P, 2.0 * KAPPA_M, PATCHES, None, d_over_r, True)
    convergence = {
        f"{graded[0]['patches']} patches (graded)": [r for r in graded if r["kappa_m"] == KAPPA_M]
    }
    if not quick:
        convergence = {}
        for refine, resolutions in CONVERGENCE.items():
            for patches in resolutions:
                label = f"{patches} patches" + ("" if refine else ", no refinement")
                convergence[label] = _series(KAPPA_P, KAPPA_M, patches, refine, d_over_r, False)
    headline_rows = [r for r in graded if r["d_over_R"] >= 0.2]
    max_error = max(r["rel_error"] for r in headline_rows)
    passed = all(r["rel_error"] <= r["tolerance"] for r in graded)
    near = {
        d: max(r["rel_error"] for r in graded if r["d_over_R"] == d)
        for d in (0.1, 0.05)
        if d in d_over_r
    }
    headline = (
        f"U/U0 within {100 * max_error:.2f}% for d/R >= 0.2"
        + "".join(f", {100 * e:.2f}% at d/R = {d:g}" for d, e in near.items())
        + f" ({graded[0]['patches']} patches, kt = {KAPPA_P / KAPPA_M:g})"
    )
    files = [plot(out, graded, convergence), write_table(out, graded, convergence)]
    details = {
        "radius_m": RADIUS,
        "charge_C": CHARGE,
        "direction": DIRECTION,
        "point_charge_radius_over_R": POINT_RADIUS,
        "grading": "|U/U_ref - 1| <= 1% for d/R >= 0.2, 3% for 0.1 <= d/R < 0.2, 5% below",
        "max_rel_error_all_rows": max(r["rel_error"] for r in graded),
        "max_force_rel_error_d_ge_0.2": max(r["force_rel_error"] for r in headline_rows),
        "convergence": {
            label: [
                {k: r[k] for k in ("d_over_R", "patches", "solve_patches", "rel_error")}
                for r in rows
            ]
            for label, rows in convergence.items()
        }
        if not quick
        else {},
    }
    return Result(
        "a1",
        "A.1 point charge and dielectric sphere: energy",
        passed,
        TOLERANCE,
        max_error,
        graded,
        headline,
        details,
        files,
        time.perf_counter() - start,
    )
