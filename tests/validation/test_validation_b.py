"""Benchmark B (`edem validate b`): the same code, quick settings, must pass; the written
case files reproduce the runs; the correction is edem's own (Simulation.electric_force_scale)."""

from __future__ import annotations

import numpy as np
import pytest

from edem_cli.config.load import load_case, validate_case
from edem_cli.validation import b


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("b")
    return b.run(out, quick=True), out


def test_quick_b_passes(quick):
    result, out = quick
    assert result.passed, result.headline
    rows = {r["case"]: r for r in result.rows}
    assert set(rows) == {"reduced_unmodified", "reduced_modified"}
    modified, unmodified = rows["reduced_modified"], rows["reduced_unmodified"]
    assert max(modified["max_overlap_deviation"], modified["max_velocity_deviation"]) <= 0.02
    assert min(unmodified["max_overlap_deviation"], unmodified["max_velocity_deviation"]) > 0.05
    chi = modified["chi"]
    assert modified["steps_ratio"] > 1.0
    assert modified["electric_force_scale"] == pytest.approx(chi**0.4, rel=1e-12)
    assert unmodified["electric_force_scale"] == 1.0
    for name in (
        "b_fig3_unmodified.png",
        "b_fig4_modified.png",
        "b_fig3_unmodified.csv",
        "b_fig4_modified.csv",
        "b_original.toml",
    ):
        assert (out / name).stat().st_size > 0


def test_electrostatic_force_matters_during_contact(quick):
    # without charges the overlap curve is far from the charged original: the benchmark
    # would not see a missing correction otherwise
    overlap, velocity = quick[0].details["uncharged_vs_original"].values()
    assert overlap > 0.1 and velocity > 0.1


def test_original_follows_the_scaled_equation_b4(quick):
    overlap, velocity = quick[0].details["original_vs_B4_ode"].values()
    assert overlap < 0.01 and velocity < 0.01


def test_written_case_files_are_the_runs(quick):
    _, out = quick
    chi = b.CHIS_QUICK[0]
    for name, data in (
        (f"b_chi{chi:g}_modified.toml", b.case_data(chi, name=f"validate_b_chi{chi:g}_modified")),
        ("b_original.toml", b.case_data(1.0, name="validate_b_original")),
    ):
        case, _ = load_case(out / name)
        assert case == validate_case(data, "test")


def test_charge_scaling_reproduces_the_unmodified_run():
    # the case-file route of the README: charges times chi^(-1/5) under edem's chi^(2/5)
    chi = 0.01
    replaced = b.simulate(b.case_data(chi), unmodified=True)
    scaled = b.simulate(b.case_data(chi, charge_scale=chi**-0.2))
    assert scaled["steps"] == replaced["steps"]
    np.testing.assert_allclose(scaled["delta_hat"], replaced["delta_hat"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(scaled["v_hat"], replaced["v_hat"], rtol=0, atol=1e-9)


@pytest.mark.slow
def test_full_b_passes(tmp_path):
    result = b.run(tmp_path, quick=False)
    assert result.passed, result.headline
    assert sorted({r["chi"] for r in result.rows}) == sorted(b.CHIS)
