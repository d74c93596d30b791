"""Benchmark A.2 (`edem validate a2`): the same code, quick settings, must pass; Table 1's
patch counts are reproduced within 2%."""

from __future__ import annotations

import pytest

from edem_cli.validation import a2


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("a2")
    return a2.run(out, quick=True), out


def test_quick_a2_passes(quick):
    result, out = quick
    assert result.passed, result.headline
    assert [r["a"] for r in result.rows] == list(a2.ASPECTS_QUICK)
    assert all(r["rel_error"] <= a2.TOLERANCE for r in result.rows)
    for name in ("a2_torque.png", "a2_torque.csv", "a2_table1.csv"):
        assert (out / name).stat().st_size > 0


def test_patch_counts_follow_table_1(quick):
    result, out = quick
    for row in result.rows:
        assert row["patches"] == pytest.approx(a2.TABLE1[row["a"]], rel=0.02), row
    lines = (out / "a2_table1.csv").read_text().splitlines()
    assert lines[0] == "a_over_b,patches_table1,patches_edem,difference_percent"
    assert len(lines) == 1 + len(a2.ASPECTS_QUICK)


def test_torque_turns_the_long_axis_towards_the_field(quick):
    # E = E0 (1, 1, 1): M_y < 0 < M_z, M_x = 0 by symmetry (b = c)
    for row in quick[0].rows[1:]:
        assert row["M_y"] < 0.0 < row["M_z"]
        assert abs(row["M_x"]) < 0.01 * row["reference"]


def test_normalised_reference_matches_physics_md_values():
    values = {2: 2.21272, 5: 10.59671, 8: 19.13287}
    for a, value in values.items():
        m = a2.normalised_reference(float(a), a2.KAPPA_P, a2.KAPPA_M)
        assert abs(m[1]) == pytest.approx(value, rel=1e-5)


@pytest.mark.slow
def test_full_a2_passes(tmp_path):
    result = a2.run(tmp_path, quick=False)
    assert result.passed, result.headline
    assert sorted({r["a"] for r in result.rows}) == list(range(1, 9))
