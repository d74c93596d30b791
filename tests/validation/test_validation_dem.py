"""Benchmark dem (`edem validate dem`): the quick run passes and writes its figures; the
references of dem_theory.py against closed forms and limits they must reach."""

from __future__ import annotations

import math

import pytest

from edem_cli.derived import hertz_contact_time
from edem_cli.validation import dem
from edem_cli.validation.dem_theory import Hertz, coulomb_tangential_impulse, microslip_impact


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("dem")
    return dem.run(out, quick=True), out


def test_quick_dem_passes_every_test(quick):
    result, out = quick
    assert result.passed, result.headline
    assert {row["test"] for row in result.rows} == set(range(1, 9))
    assert all(row["error"] <= dem.TOLERANCE for row in result.rows)
    for n in range(1, 9):
        assert (out / f"dem_test{n}.png").stat().st_size > 10_000
        assert (out / f"dem_test{n}.csv").stat().st_size > 0


def test_oblique_tests_grade_sliding_points_and_show_sticking_ones(quick):
    result, _ = quick
    details = result.details
    for n in (4, 5, 6, 7, 8):
        assert 0 < details["graded_points_by_test"][n] < details["points_by_test"][n], n


def test_hertz_reference_closed_forms_agree_with_the_integrated_impact():
    theory = Hertz(m_star=0.01, r_star=0.005, e_star=2.7e10, speed=3.0)
    assert theory.duration == pytest.approx(hertz_contact_time(0.01, 0.005, 2.7e10, 3.0), rel=1e-3)
    times = [k * theory.duration / 2000 for k in range(2001)] + [1.001 * theory.duration]
    force = theory.force_history(times)
    assert force.max() == pytest.approx(theory.largest_force, rel=1e-6)
    assert force[1000] == pytest.approx(theory.largest_force, rel=1e-6)  # peak at t_c / 2
    assert force[-1] == 0.0 and force[-3] > 0.0


def test_coulomb_theory_branches():
    # K = 3.5/m for a solid sphere on a plane, m = 1, J_n = 2, mu = 0.5: threshold v_ct = 3.5
    assert coulomb_tangential_impulse(2.0, 7.0, 0.5, 3.5) == (1.0, True)
    impulse, sliding = coulomb_tangential_impulse(2.0, 1.75, 0.5, 3.5)
    assert not sliding and impulse == pytest.approx(0.5)  # the contact point stops


@pytest.mark.parametrize("incidence", [8.0, 12.0])
def test_microslip_theory_slides_throughout_above_the_rigid_threshold(incidence):
    # e = 1: rigid-body threshold Psi1 = 3.5 (1 + e) = 7; above it J_t = mu J_n exactly
    theory = microslip_impact(0.3, 0.2, incidence)
    assert theory.impulse_ratio == pytest.approx(1.0, abs=1e-5)
    assert theory.slip_ratio * incidence == pytest.approx(incidence - 7.0, abs=1e-4)


def test_microslip_theory_reverses_the_contact_velocity_below_the_threshold():
    """Tangential compliance: the contact point rebounds backwards (Maw et al.'s hallmark),
    never faster than it came (no energy from nowhere)."""
    for incidence in (2.0, 4.0):
        theory = microslip_impact(0.3, 0.2, incidence)
        assert -1.0 < theory.slip_ratio < 0.0
        assert theory.impulse_ratio < 1.0
    assert math.isfinite(microslip_impact(1e9, 0.2, 1e-9).slip_ratio)
