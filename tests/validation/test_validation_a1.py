"""Benchmark A.1 (`edem validate a1`): the same code, quick settings, must pass; plus the
medium-scaling invariance the full run grades (U/U0 depends on kappa_p/kappa_m only)."""

from __future__ import annotations

import math

import pytest

from edem_cli.validation import a1


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("a1")
    return a1.run(out, quick=True), out


def test_quick_a1_passes(quick):
    result, out = quick
    assert result.passed, result.headline
    assert result.max_rel_error <= a1.TOLERANCE
    assert [r["d_over_R"] for r in result.rows] == list(a1.D_OVER_R_QUICK)
    for row in result.rows:
        assert row["patches"] == 956
        assert row["rel_error"] <= row["tolerance"], row
        assert row["computed"] < 0.0 and row["reference"] < 0.0  # attraction, kt > 1
    for name in ("a1_energy.png", "a1_energy.csv"):
        assert (out / name).stat().st_size > 0


def test_reference_is_the_corrected_series_in_units_of_u0():
    # the n = 1 term dominates far away: U/U0 -> (1 - kt)/(8 pi (2 + kt)) (R/(R+d))^4
    energy, _ = a1.reference([50.0], 2.5, 1.0)
    kt = 2.5
    leading = (1 - kt) / (8 * math.pi * (2 + kt)) * (1 / 51.0) ** 4
    assert energy[0] == pytest.approx(leading, rel=0.01)


def test_energy_depends_on_the_permittivity_ratio_only():
    values = []
    for kappa_p, kappa_m in ((2.5, 1.0), (5.0, 2.0)):
        solver = a1.build(kappa_p, kappa_m, a1.PATCHES)
        values.append(a1.compute(solver, kappa_m, [0.2])["energy"][0])
    assert values[1] == pytest.approx(values[0], rel=1e-6)


@pytest.mark.slow
def test_full_a1_passes(tmp_path):
    result = a1.run(tmp_path, quick=False)
    assert result.passed, result.headline
    assert {r["kappa_m"] for r in result.rows} == {1.0, 2.0}
    assert len(result.details["convergence"]) >= 3
