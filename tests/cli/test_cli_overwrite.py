"""An existing run folder is never overwritten silently (docs/architecture.md, section 6).

Every scenario starts from a private copy of the contract working folder (conftest.py):
case.toml and its finished 10-step run runs/contract/ (frames every 3 steps). The calls are
independent and run all at once (fixture `outcomes`).
"""

from __future__ import annotations

import h5py
import pytest
from cli_helpers import (
    Scenario,
    assert_bad_input,
    assert_ok,
    assert_unchanged,
    run_scenarios,
    snapshot,
    write,
)

RUN = "runs/contract"


def _add_user_data(work):
    write(work / "data" / "precious.txt", "results of last month\n")


SCENARIOS = {
    "second-run": Scenario(("run", "case.toml", "--set", "time.steps=5")),
    "overwrite": Scenario(("run", "case.toml", "--overwrite", "--set", "time.steps=5")),
    "resume-and-overwrite": Scenario(
        ("run", "case.toml", "--resume", "--overwrite", "--set", "time.steps=20")
    ),
    "overwrite-user-folder": Scenario(
        ("run", "case.toml", "--out", "data", "--overwrite"), prepare=_add_user_data
    ),
}


@pytest.fixture(scope="module")
def outcomes(contract_runs, tmp_path_factory):
    return run_scenarios(SCENARIOS, contract_runs.root, tmp_path_factory.mktemp("overwrite"))


def test_second_run_is_refused_and_leaves_the_run_untouched(outcomes):
    """Exit 2 pointing at --resume/--overwrite; trajectory.h5 and every other file keep
    their bytes and mtimes; no other run folder appears."""
    outcome = outcomes["second-run"]
    assert_bad_input(outcome.result, "--resume", "--overwrite", RUN)
    assert_unchanged(outcome.before, snapshot(outcome.work))


def test_overwrite_replaces_the_run(outcomes):
    outcome = outcomes["overwrite"]
    assert_ok(outcome.result)
    folder = outcome.work / RUN
    old_bytes, _ = outcome.before[f"{RUN}/trajectory.h5"]
    assert (folder / "trajectory.h5").read_bytes() != old_bytes
    with h5py.File(folder / "trajectory.h5", "r") as file:
        assert file["frames/step"][()].tolist() == [0, 3, 5]
    with h5py.File(folder / "checkpoint.h5", "r") as file:
        assert int(file.attrs["step"]) == 5


def test_resume_and_overwrite_exclude_each_other(outcomes):
    outcome = outcomes["resume-and-overwrite"]
    assert_bad_input(outcome.result, "--resume", "--overwrite")
    assert_unchanged(outcome.before, snapshot(outcome.work))


def test_overwrite_refuses_a_folder_that_is_not_a_run(outcomes):
    outcome = outcomes["overwrite-user-folder"]
    assert (outcome.work / "data" / "precious.txt").is_file(), (
        "a file that edem did not write was deleted"
    )
    assert_bad_input(outcome.result, "data")
