"""Benchmark A.2: torque on a neutral dielectric spheroid in a uniform field (draft Appendix
A.2, Fig. 2 and Table 1).

Checked quantity: the torque M on the spheroid b = c, a = 1..8 b, kappa_p = 2.5, kappa_m = 1,
in E = E0 (1, 1, 1) (particle frame), against Jones (1995) with the corrected denominator of
docs/physics.md section 7 (references.ellipsoid_torque):

    M_x = (4 pi eps_m abc / 3) (kt - 1)^2 (L_z - L_y) E_y E_z / ([1 + (kt-1) L_y][1 + (kt-1) L_z])

and cyclic, eps_m = eps0 kappa_m, L_k the depolarisation factors. The draft's eq. (A2) drops
the "1 +" of the second bracket. Normalisation: M_hat = M / (eps_m b^3 E0^2), which makes the
reference values of docs/physics.md section 7 (|M_y| = |M_z| = 2.21272 at a = 2 ... 19.13287
at a = 8) directly comparable.

edem side: edem_cli.bem.induced_charge.InducedCharge with the case-file defaults, 956 patches per
unit sphere (the mesh scales the count with the surface area: Table 1), the run's mesh cache. The
spheroid has a generic orientation q; the inertial field is R(q)^T E0 (1, 1, 1) and the torque
is rotated back, M_p = R(q) M_in, so the frame handling of a run is exercised too.
Units: SI (b = 1 mm, E0 = 100 kV/m).

Grading: rel_error = max_k |M_k - M_ref,k| / |M_ref,y| (all three components) <= 1% for
every a; for a = 1 (reference 0) the absolute error is divided by |M_ref,y| at a = 2.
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

B = 1.0e-3  # m, the short semi-axes b = c
E0 = 1.0e5  # V/m
DIRECTION = np.array([1.0, 1.0, 1.0])
ORIENTATION = np.array([0.2, -0.3, 0.5, 0.7874007874011811])
"""A generic unit quaternion (x, y, z, w) for the spheroid."""
KAPPA_P, KAPPA_M = 2.5, 1.0
PATCHES = 956
TABLE1 = {1: 956, 2: 1564, 3: 2204, 4: 2812, 5: 3516, 6: 4092, 7: 4732, 8: 5340}
"""Draft Table 1: patch count per a (in units of b)."""
ASPECTS_QUICK = (1, 2, 3, 4)
MEDIUM_CHECK = (2, 4)
"""Aspect ratios re-run with kappa_p = 5, kappa_m = 2 (same kt) in the full run."""
TOLERANCE = 0.01


def build(aspect: float, kappa_p: float, kappa_m: float, patches: int = PATCHES):
    """The induced-charge solver of one neutral spheroid (a, b, b), a = aspect b, in the
    inertial field R(q)^T E0 (1, 1, 1)."""
    from edem_cli.bem.induced_charge import InducedCharge
    from edem_cli.kernels.quaternion import rotation_matrices

    config = electrostatics_defaults()
    rotation = rotation_matrices(ORIENTATION[None, :])[0]
    return InducedCharge(
        np.array([[aspect * B, B, B]]),
        np.zeros(1),
        np.array([kappa_p]),
        kappa_m,
        rotation.T @ (E0 * DIRECTION),
        patches,
        config.tolerance,
        config.backend,
        config.local_refinement,
        mesh_cache_dir(),
    )


def normalised_reference(aspect, kappa_p: float, kappa_m: float) -> np.ndarray:
    """M_ref / (eps_m b^3 E0^2), particle frame, (3,) or (len(aspect), 3)."""
    scale = VACUUM_PERMITTIVITY * kappa_m * B**3 * E0**2
    values = [
        references.ellipsoid_torque((a * B, B, B), kappa_p, kappa_m, E0 * DIRECTION)
        for a in np.atleast_1d(aspect)
    ]
    out = np.array(values) / scale
    return out[0] if np.ndim(aspect) == 0 else out


def compute(solver, kappa_m: float) -> np.ndarray:
    """M / (eps_m b^3 E0^2) in the particle frame from one solve."""
    from edem_cli.kernels.quaternion import rotation_matrices

    rotation = rotation_matrices(ORIENTATION[None, :])[0]
    solution = solver.solve(np.zeros((1, 3)), ORIENTATION[None, :].copy())
    scale = VACUUM_PERMITTIVITY * kappa_m * B**3 * E0**2
    return rotation @ solution.torque[0] / scale


def compare(aspect: int, torque: np.ndarray, patches: int, kappa_p: float, kappa_m: float) -> dict:
    """The report row of one aspect ratio (see the module docstring for rel_error)."""
    ref = normalised_reference(float(aspect), kappa_p, kappa_m)
    scale = abs(ref[1]) if aspect != 1 else abs(normalised_reference(2.0, kappa_p, kappa_m)[1])
    return {
        "a": int(aspect),
        "patches": int(patches),
        "computed": float(abs(torque[1])),
        "reference": float(abs(ref[1])),
        "rel_error": float(np.abs(torque - ref).max() / scale),
        "kappa_p": kappa_p,
        "kappa_m": kappa_m,
        "requested_patches": TABLE1[aspect],
        "M_x": float(torque[0]),
        "M_y": float(torque[1]),
        "M_z": float(torque[2]),
        "tolerance": TOLERANCE,
    }


def _row(aspect: int, kappa_p: float, kappa_m: float) -> tuple[dict, float]:
    start = time.perf_counter()
    solver = build(float(aspect), kappa_p, kappa_m)
    setup = time.perf_counter() - start
    row = compare(
        aspect, compute(solver, kappa_m), solver.bodies.meshes[0].area.size, kappa_p, kappa_m
    )
    return row, setup


def plot(out: Path, rows: list[dict]) -> str:
    """Fig. 2: (a) |M_y| and |M_z| / (eps_m b^3 E0^2) against a/b, curve = Jones, markers =
    edem; (b) the graded error against a/b."""
    fig, (ax, err) = new_figure(2)
    curve = np.linspace(1.0, max(r["a"] for r in rows) + 0.2, 200)
    ax.plot(
        curve,
        np.abs(normalised_reference(curve, KAPPA_P, KAPPA_M)[:, 1]),
        "k-",
        label="Jones (1995)",
    )
    for kappa_m, markers in ((1.0, ("o", "s")), (2.0, ("x", "+"))):
        sel = [r for r in rows if r["kappa_m"] == kappa_m]
        if not sel:
            continue
        a = [r["a"] for r in sel]
        ax.plot(
            a,
            [abs(r["M_y"]) for r in sel],
            markers[0],
            mfc="none",
            label=f"edem $|M_y|$, $\\kappa_m$ = {kappa_m:g}",
        )
        ax.plot(
            a,
            [abs(r["M_z"]) for r in sel],
            markers[1],
            mfc="none",
            ms=4,
            label=f"edem $|M_z|$, $\\kappa_m$ = {kappa_m:g}",
        )
        err.plot(
            a,
            [100 * r["rel_error"] for r in sel],
            markers[0] + "-",
            mfc="none",
            label=f"$\\kappa_m$ = {kappa_m:g}",
        )
    ax.set_xlabel("a / b  (aspect ratio of the spheroid, b = c, 1)")
    ax.set_ylabel(r"$|M| / (\epsilon_m b^3 E_0^2)$  (1)")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(0.0, 0.93))
    panel_label(ax, f"(a)  E = E$_0$(1, 1, 1), $\\kappa_p/\\kappa_m$ = {KAPPA_P / KAPPA_M:g}")
    err.axhline(100 * TOLERANCE, color="k", ls=":", label="grading bound")
    err.set_ylim(0.0, 100 * TOLERANCE * 1.3)
    err.set_xlabel("a / b  (1)")
    err.set_ylabel(r"max$_k |M_k - M_{\mathrm{ref},k}| / |M_{\mathrm{ref},y}|$  (%)")
    err.legend(fontsize=8)
    panel_label(err, "(b)")
    return save_figure(fig, out / "a2_torque.png")


def write_tables(out: Path, rows: list[dict]) -> list[str]:
    """a2_torque.csv (the figure's data) and a2_table1.csv (requested vs obtained patches)."""
    keys = ["a", "kappa_p", "kappa_m", "patches", "M_x", "M_y", "M_z", "reference", "rel_error"]
    lines = [[r[k] for k in keys] for r in rows]
    curve = np.linspace(1.0, 8.2, 37)
    lines += [
        [
            float(a),
            KAPPA_P,
            KAPPA_M,
            None,
            float(m[0]),
            float(m[1]),
            float(m[2]),
            float(abs(m[1])),
            None,
        ]
        for a, m in zip(curve, normalised_reference(curve, KAPPA_P, KAPPA_M))
    ]
    header = [
        "a_over_b",
        "kappa_p",
        "kappa_m",
        "patches",
        "M_x_hat",
        "M_y_hat",
        "M_z_hat",
        "M_y_hat_reference_abs",
        "rel_error",
    ]
    table = [
        [
            r["a"],
            r["requested_patches"],
            r["patches"],
            round(100.0 * (r["patches"] / r["requested_patches"] - 1.0), 2),
        ]
        for r in rows
        if r["kappa_m"] == KAPPA_M
    ]
    return [
        write_csv(out / "a2_torque.csv", header, lines),
        write_csv(
            out / "a2_table1.csv",
            ["a_over_b", "patches_table1", "patches_edem", "difference_percent"],
            table,
        ),
    ]


def run(out: Path, quick: bool = False) -> Result:
    """A.2 for a = 1..8 (1..4 with quick); writes a2_torque.png/.csv and a2_table1.csv."""
    start = time.perf_counter()
    aspects = ASPECTS_QUICK if quick else tuple(TABLE1)
    cases = [(a, KAPPA_P, KAPPA_M) for a in aspects]
    if not quick:
        cases += [(a, 2.0 * KAPPA_P, 2.0 * KAPPA_M) for a in MEDIUM_CHECK]
    rows, setup = [], {}
    for case in cases:
        row, seconds = _row(*case)
        rows.append(row)
        setup[f"a={case[0]}, kappa_m={case[2]:g}"] = round(seconds, 2)
    max_error = max(r["rel_error"] for r in rows)
    passed = all(r["rel_error"] <= TOLERANCE for r in rows)
    worst = max(rows, key=lambda r: r["rel_error"])
    headline = (
        f"torque within {100 * max_error:.2f}% (worst a = {worst['a']}), "
        f"a = {aspects[0]}..{aspects[-1]}, Table 1 patch counts within "
        f"{max(abs(r['patches'] / r['requested_patches'] - 1) for r in rows) * 100:.1f}%"
    )
    files = [plot(out, rows), *write_tables(out, rows)]
    details = {
        "b_m": B,
        "E0_V_per_m": E0,
        "orientation": ORIENTATION,
        "normalisation": "M / (eps0 kappa_m b^3 E0^2)",
        "grading": "max_k |M_k - M_ref,k| / |M_ref,y| <= 1% (a = 1: over |M_ref,y|(a=2))",
        "table1": [
            {"a": r["a"], "requested": r["requested_patches"], "obtained": r["patches"]}
            for r in rows
            if r["kappa_m"] == KAPPA_M
        ],
        "setup_seconds": setup,
    }
    return Result(
        "a2",
        "A.2 dielectric spheroid in a uniform field: torque",
        passed,
        TOLERANCE,
        max_error,
        rows,
        headline,
        details,
        files,
        time.perf_counter() - start,
    )
