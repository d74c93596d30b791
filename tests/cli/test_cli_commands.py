"""`edem check`, `edem info` and `edem --help` (run once each on the contract case by the
session fixture `contract_commands`, which also checks that they write nothing)."""

from __future__ import annotations

import re

import h5py
from cli_helpers import CONTRACT_PARTICLES, assert_bad_input, assert_ok, ellipsoid_mass


def test_check_prints_particle_count_and_mass(contract_commands):
    result = contract_commands["check"]
    assert_ok(result)
    assert re.search(r"^particles\s+3\b", result.stdout, re.MULTILINE), result.stdout
    masses = [
        ellipsoid_mass(keys["semi_axes"], density) for _, density, _, keys in CONTRACT_PARTICLES
    ]
    mass_line = next(line for line in result.stdout.splitlines() if line.startswith("mass"))
    assert f"{min(masses):.4g}" in mass_line and f"{max(masses):.4g}" in mass_line, mass_line
    assert f"total {sum(masses):.4g} kg" in mass_line, mass_line


def test_info_prints_frame_count(contract_runs, contract_commands):
    with h5py.File(contract_runs.run / "trajectory.h5", "r") as file:
        frames = file["frames/step"].shape[0]
    result = contract_commands["info"]
    assert_ok(result)
    assert re.search(rf"^frames\s+{frames}\b", result.stdout, re.MULTILINE), result.stdout


def test_info_on_missing_path_exits_2(contract_commands):
    assert_bad_input(contract_commands["info-missing"], "no/such/run")


def test_help_exits_0(contract_commands):
    result = contract_commands["help"]
    assert_ok(result)
    for command in ("run", "check", "info"):
        assert re.search(rf"^\s+{command}\b", result.stdout, re.MULTILINE), result.stdout
