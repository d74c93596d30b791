"""Electrostatic forces at and near contact, with the default mesh, against an independent
reference: the multipole re-expansion series of two dielectric spheres
(tests/physics/sphere_pair_series.py, converged in the number of terms). Where no closed form
exists (spheroids) the default mesh is checked against a finer one.

Errors are in units of the Coulomb scale F_c = |q1 q2| / (4 pi eps R^2), the size of the force
between the two free charges alone. Run with -s to see the tables. Measured (k = 10, like and
opposite charges q, +-0.2 q; gaps 1a to 0.01a): within 0.0053 F_c everywhere; k = 2 within
0.0005 F_c (docs/physics.md section 5.8).
"""

from __future__ import annotations

import numpy as np
import pytest
import sphere_pair_series as series
from electrostatics_helpers import MM, report

from edem_cli.bem.induced_charge import InducedCharge

A = 1.0 * MM
Q = 1e-12
GAPS = (1.0, 0.5, 0.2, 0.1, 0.05, 0.02, 0.01)
TURNS = np.array([[0.1, 0.2, -0.3, 0.9], [0.3, -0.2, 0.5, 0.8]])
TURNS /= np.linalg.norm(TURNS, axis=1)[:, None]


def _pair(semi, kappa, charges, separation, axis=(1.0, 0.0, 0.0), turns=TURNS, **options):
    """Solve two bodies, the second `separation` (m) from the first along `axis`."""
    solver = InducedCharge(
        np.asarray(semi, float),
        np.asarray(charges, float),
        np.full(2, kappa),
        1.0,
        np.zeros(3),
        tolerance=options.pop("tolerance", 1e-8),
        backend=options.pop("backend", "direct"),
        **options,
    )
    position = np.array([[0.0, 0.0, 0.0], separation * np.asarray(axis, float)])
    return solver.solve(position, turns)


def _sphere_force(kappa, q2, gap):
    """(edem's force on sphere 2 along the centre line, its sideways part, the series
    force (None for overlapping spheres)), for two spheres of radius A at surface gap `gap`
    (in radii)."""
    separation = (2.0 + gap) * A
    sol = _pair([[A] * 3] * 2, kappa, [Q, q2], separation)
    along = sol.force[1, 0]
    side = np.hypot(sol.force[1, 1], sol.force[1, 2])
    exact = series.force(A, A, kappa, kappa, Q, q2, separation) if gap >= 0 else None
    return along, side, exact, sol.patches.count


SLOW = pytest.mark.slow


@pytest.mark.parametrize(
    "sign, kappa",
    [
        pytest.param(+1, 2.0, id="like-2.0", marks=SLOW),
        pytest.param(+1, 10.0, id="like-10.0", marks=SLOW),
        pytest.param(-1, 2.0, id="opposite-2.0", marks=SLOW),
        # The worst case: in the default suite with the default backend (next test).
        pytest.param(-1, 10.0, id="opposite-10.0", marks=SLOW),
    ],
)
def test_two_sphere_force_matches_the_series_down_to_a_hundredth_of_a_radius(kappa, sign):
    q2 = sign * 0.2 * Q
    rows, worst = [], 0.0
    for gap in GAPS:
        along, side, exact, patches = _sphere_force(kappa, q2, gap)
        scale = abs(series.coulomb_scale(Q, q2, (2.0 + gap) * A))
        error = (along - exact) / scale
        worst = max(worst, abs(error))
        rows.append(
            f"gap {gap:5.2f} a: series {exact / scale:+.4f} F_c, edem {along / scale:+.4f}, "
            f"error {error:+.4f} F_c, sideways {side / abs(along):.1e}, {patches} patches"
        )
    report(f"two spheres, kappa_p = {kappa:g}, q and {0.2 * sign:+.1f} q", rows)
    assert worst < 0.01


@pytest.mark.slow
def test_the_default_backend_meets_the_series_too():
    """The worst case above (kappa_p = 10, opposite charges) with backend "auto" (two-level
    sums, bem/clusters.py) instead of exact direct sums: still within 1% of F_c (at the
    gaps where the error is largest: it grows as the gap closes)."""
    q2 = -0.2 * Q
    worst = 0.0
    for gap in (0.02, 0.01):
        separation = (2.0 + gap) * A
        sol = _pair([[A] * 3] * 2, 10.0, [Q, q2], separation, backend="auto")
        exact = series.force(A, A, 10.0, 10.0, Q, q2, separation)
        worst = max(
            worst, abs(sol.force[1, 0] - exact) / abs(series.coulomb_scale(Q, q2, separation))
        )
    report("two spheres, kappa_p = 10, q and -0.2 q, backend auto", [f"worst {worst:.4f} F_c"])
    assert worst < 0.01


@pytest.mark.slow
def test_like_charges_start_to_attract_at_the_gap_the_series_gives():
    """kappa_p = 10, q and 0.2 q: repulsive far apart, attractive close in; the series puts
    the sign change at 0.2380 a. edem's force must have changed sign within 2% of it."""
    onset = series.attraction_onset_gap(A, A, 10.0, 10.0, Q, 0.2 * Q) / A
    outside, _, _, _ = _sphere_force(10.0, 0.2 * Q, 1.02 * onset)
    inside, _, _, _ = _sphere_force(10.0, 0.2 * Q, 0.98 * onset)
    report(
        "attraction onset, kappa_p = 10, q and 0.2 q",
        [f"series: {onset:.4f} a", f"edem at 1.02 x: {outside:+.3e} N, at 0.98 x: {inside:+.3e} N"],
    )
    assert outside > 0.0 > inside


@SLOW
def test_the_force_is_continuous_through_contact_and_along_the_centre_line():
    """Two equal spheres (kappa_p = 10, q and 0.2 q) at a gap of 0.001 a, touching, and
    overlapping by 1% of a (the Hertz overlap of a contact): the electrostatics sees every
    pair at least contact_gap (1e-3 of the smaller semi-axis) apart, so the three forces agree
    to 1%, and the configuration's symmetry about the centre line keeps the sideways part below
    0.1% of the force."""
    forces = {}
    for label, gap in (("gap 0.001 a", 1e-3), ("touching", 0.0), ("overlap 0.01 a", -0.01)):
        along, side, _, _ = _sphere_force(10.0, 0.2 * Q, gap)
        forces[label] = (along, side)
    reference = forces["gap 0.001 a"][0]
    report(
        "through contact, kappa_p = 10, q and 0.2 q",
        [
            f"{k}: {v[0]:+.5e} N (change {v[0] / reference - 1:+.1e}), sideways "
            f"{v[1] / abs(v[0]):.1e}"
            for k, v in forces.items()
        ],
    )
    for along, side in forces.values():
        assert abs(along / reference - 1.0) < 0.01
        assert side < 1e-3 * abs(along)


@pytest.mark.parametrize(
    "arrangement",
    [pytest.param("side by side", marks=SLOW), pytest.param("tip to tip", marks=SLOW)],
)
def test_prolate_spheroids_are_converged_in_the_mesh(arrangement):
    """Two prolate spheroids (2, 1, 1) mm, kappa_p = 10, charges q and 0.2 q, surface gap
    0.05 mm, side by side (long axes parallel, offset across them) or tip to tip (along
    them): the default mesh (956 patches per unit sphere) against one 2.6 times finer, within
    1% of the Coulomb scale."""
    semi = [[2 * A, A, A]] * 2
    identity = np.tile([0.0, 0.0, 0.0, 1.0], (2, 1))
    if arrangement == "side by side":
        axis, separation = (0.0, 1.0, 0.0), (2.0 + 0.05) * A
    else:
        axis, separation = (1.0, 0.0, 0.0), (4.0 + 0.05) * A
    scale = abs(series.coulomb_scale(Q, 0.2 * Q, separation))
    rows, forces = [], []
    for resolution in (956, 2500):
        sol = _pair(
            semi,
            10.0,
            [Q, 0.2 * Q],
            separation,
            axis,
            identity,
            patches_per_unit_sphere=resolution,
        )
        forces.append(sol.force[1])
        rows.append(
            f"{resolution} per unit sphere ({sol.patches.count} patches): "
            f"F = {sol.force[1] / scale} F_c"
        )
    difference = np.linalg.norm(forces[0] - forces[1]) / scale
    rows.append(f"difference {difference:.4f} F_c")
    report(f"prolate spheroids {arrangement}", rows)
    assert difference < 0.01
