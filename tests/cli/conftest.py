"""Shared fixtures of the command-line tests (helpers live in cli_helpers.py)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest
from cli_helpers import (
    CONTRACT_STEPS,
    assert_ok,
    assert_unchanged,
    contract_case,
    run_many,
    snapshot,
    write,
)


@dataclass
class ContractRuns:
    root: Path
    """Working folder: case.toml, zero.toml, runs/contract/, runs/zero/."""
    run: Path
    """Run folder of the 10-step case."""
    zero: Path
    """Run folder of the same case with steps = 0."""


@pytest.fixture(scope="session")
def contract_runs(tmp_path_factory) -> ContractRuns:
    """The contract case run for CONTRACT_STEPS steps and for 0 steps (concurrently)."""
    root = tmp_path_factory.mktemp("contract")
    write(root / "case.toml", contract_case("contract", CONTRACT_STEPS))
    write(root / "zero.toml", contract_case("zero", 0))
    for result in run_many([(root, ["run", "case.toml"]), (root, ["run", "zero.toml"])]):
        assert_ok(result)
    return ContractRuns(root=root, run=root / "runs" / "contract", zero=root / "runs" / "zero")


COMMANDS = {
    "check": ("", ["check", "case.toml"]),
    "check-resolved": ("runs/contract", ["check", "case.toml"]),
    "info": ("", ["info", "runs/contract"]),
    "info-missing": ("", ["info", "no/such/run"]),
    "help": ("", ["--help"]),
}
"""Read-only commands on the contract runs: name -> (working folder below the root, args)."""


@pytest.fixture(scope="session")
def contract_commands(contract_runs):
    """The COMMANDS run all at once; name -> CompletedProcess. Also checks that none of them
    wrote or touched a file."""
    before = snapshot(contract_runs.root)
    calls = [(contract_runs.root / where, args) for where, args in COMMANDS.values()]
    results = dict(zip(COMMANDS, run_many(calls)))
    assert_unchanged(before, snapshot(contract_runs.root), "files (by a read-only command)")
    return results
