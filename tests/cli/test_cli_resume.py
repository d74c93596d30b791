"""`--resume` continues a run bit for bit, and refuses anything that would not.

Bitwise: running 2N steps straight and running N steps then `--resume --set time.steps=2N`
must give identical frames (every dataset under frames/, energies included) and identical
checkpoint state, whether or not output_every and checkpoint_every divide N.
"""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from cli_helpers import (
    Scenario,
    assert_bad_input,
    assert_ok,
    assert_runs_identical,
    assert_unchanged,
    checkpoint_step,
    colliding_case,
    run_edem,
    run_many,
    run_scenarios,
    snapshot,
    tumbling_case,
    write,
)


def colliding_case_with_contact_records(**keys) -> str:
    """colliding_case writing frames/contacts, whose rows a resume must cut back too."""
    return colliding_case(**keys) + "\n[output]\ncontacts = true\n"


@pytest.mark.parametrize(
    "make_case, n, output_every, checkpoint_every",
    [
        pytest.param(tumbling_case, 300, 23, 110, id="free-rotation-cadences-not-dividing-N"),
        pytest.param(tumbling_case, 300, 50, 100, id="free-rotation-cadences-dividing-N"),
        pytest.param(colliding_case, 275, 23, 110, id="resume-in-mid-contact"),
        pytest.param(colliding_case_with_contact_records, 275, 23, 110, id="with-contact-records"),
    ],
)
def test_resume_is_bitwise_identical_to_a_straight_run(
    tmp_path, make_case, n, output_every, checkpoint_every
):
    write(
        tmp_path / "case.toml",
        make_case(steps=2 * n, output_every=output_every, checkpoint_every=checkpoint_every),
    )
    for result in run_many(
        [
            (tmp_path, ["run", "case.toml", "--out", "straight"]),
            (tmp_path, ["run", "case.toml", "--out", "resumed", "--set", f"time.steps={n}"]),
        ]
    ):
        assert_ok(result)
    assert checkpoint_step(tmp_path / "resumed" / "checkpoint.h5") == n
    if make_case is not tumbling_case:
        with h5py.File(tmp_path / "resumed" / "trajectory.h5", "r") as file:
            assert file["frames/step"][-1] == n
            assert np.any(file["frames/force_contact"][-1] != 0), "not in contact at step N"
            if make_case is colliding_case_with_contact_records:
                # The off-cadence frame at N and its contact rows are cut on resume.
                assert file["frames/contacts/count"][-1] > 0
    assert_ok(
        run_edem(
            tmp_path,
            "run",
            "case.toml",
            "--out",
            "resumed",
            "--resume",
            "--set",
            f"time.steps={2 * n}",
        )
    )
    with h5py.File(tmp_path / "resumed" / "trajectory.h5", "r") as file:
        steps = file["frames/step"][()]
    expected = sorted(set(range(0, 2 * n + 1, output_every)) | {2 * n})
    np.testing.assert_array_equal(steps, expected)
    assert_runs_identical(tmp_path / "straight", tmp_path / "resumed")


# --------------------------------------------------------------------------- refusals
#
# Each scenario starts from a private copy of the contract working folder (conftest.py):
# case.toml and its finished 10-step run runs/contract/ (checkpoint at step 10); the calls
# are independent and run all at once (fixture `refusals`).

RUN = "runs/contract"
RESUME = ("run", "case.toml", "--resume")


def _delete(name):
    return lambda work: (work / RUN / name).unlink()


def _damage_checkpoint(work):
    (work / RUN / "checkpoint.h5").write_bytes(b"not a checkpoint\n")


def _edit_checkpoint(edit):
    def prepare(work):
        with h5py.File(work / RUN / "checkpoint.h5", "r+") as file:
            edit(file)

    return prepare


def _shorten_positions(file):
    position = file["state/position"][()]
    del file["state/position"]
    file.create_dataset("state/position", data=position[:-1])


def _zero_the_middle(work):
    """4 KiB of zeros in the middle of the checkpoint, as a bad disk sector would leave."""
    path = work / RUN / "checkpoint.h5"
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    data[middle : middle + 4096] = bytes(min(4096, len(data) - middle))
    path.write_bytes(bytes(data))


def _disorder_frames(work):
    with h5py.File(work / RUN / "trajectory.h5", "r+") as file:
        steps = file["frames/step"]
        steps[0], steps[1] = steps[1], steps[0]


DAMAGED = {
    "no-velocity": _edit_checkpoint(lambda f: f.__delitem__("state/velocity")),
    "no-history": _edit_checkpoint(lambda f: f.__delitem__("contacts/history")),
    "short-positions": _edit_checkpoint(_shorten_positions),
    "zeroed-middle": _zero_the_middle,
    "frames-out-of-order": _disorder_frames,
}
"""Damage done to a finished run before `--resume` (issue: each crashed or resumed wrongly)."""

REFUSALS = {
    "changed-physics": Scenario(
        (*RESUME, "--set", "time.steps=40", "--set", "field.gravity=[0, 0, -1]")
    ),
    "no-checkpoint": Scenario(
        (*RESUME, "--set", "time.steps=40"), prepare=_delete("checkpoint.h5")
    ),
    "fewer-steps": Scenario((*RESUME, "--set", "time.steps=5")),
    "already-finished": Scenario(RESUME),
    "damaged-checkpoint": Scenario((*RESUME, "--set", "time.steps=40"), prepare=_damage_checkpoint),
    "no-trajectory": Scenario(
        (*RESUME, "--set", "time.steps=40"), prepare=_delete("trajectory.h5")
    ),
    **{
        f"damaged-{name}": Scenario((*RESUME, "--set", "time.steps=40"), prepare=prepare)
        for name, prepare in DAMAGED.items()
    },
}


@pytest.fixture(scope="module")
def refusals(contract_runs, tmp_path_factory):
    return run_scenarios(REFUSALS, contract_runs.root, tmp_path_factory.mktemp("refusals"))


def test_resume_with_a_changed_physics_key_is_refused(refusals):
    outcome = refusals["changed-physics"]
    assert_bad_input(outcome.result, "field.gravity", "--resume")
    assert_unchanged(outcome.before, snapshot(outcome.work))


def test_resume_without_checkpoint_is_refused(refusals):
    outcome = refusals["no-checkpoint"]
    assert_bad_input(outcome.result, "checkpoint", RUN)
    assert_unchanged(outcome.before, snapshot(outcome.work))


def test_resume_with_fewer_steps_than_the_checkpoint_is_refused(refusals):
    outcome = refusals["fewer-steps"]
    assert_bad_input(outcome.result, "time.steps", "10")
    assert_unchanged(outcome.before, snapshot(outcome.work))


def test_resume_of_a_finished_run_changes_nothing(refusals):
    outcome = refusals["already-finished"]
    assert_ok(outcome.result)
    assert_unchanged(outcome.before, snapshot(outcome.work))


def test_resume_from_a_damaged_checkpoint_is_bad_input(refusals):
    outcome = refusals["damaged-checkpoint"]
    assert_bad_input(outcome.result, "checkpoint.h5")
    assert_unchanged(outcome.before, snapshot(outcome.work))


@pytest.mark.parametrize("damage", list(DAMAGED))
def test_resume_of_a_damaged_run_is_bad_input_naming_the_damage(refusals, damage):
    """A missing dataset, N - 1 rows, zeroed bytes (the checksum) or frames out of order:
    refused before anything is written, with --overwrite as the way out."""
    outcome = refusals[f"damaged-{damage}"]
    assert_bad_input(outcome.result, "--overwrite")
    assert_unchanged(outcome.before, snapshot(outcome.work))


def test_resume_without_trajectory_is_bad_input_and_writes_nothing(refusals):
    outcome = refusals["no-trajectory"]
    assert_unchanged(outcome.before, snapshot(outcome.work))
    assert_bad_input(outcome.result, "trajectory.h5")


def test_resume_of_a_checkpoint_written_before_new_case_keys(tmp_path):
    """A checkpoint whose stored case lacks keys added since (as an older edem writes it:
    here contact.normal_model and [output]) resumes: the stored case is read with today's
    defaults before it is compared."""
    import tomllib

    import tomli_w

    write(tmp_path / "case.toml", tumbling_case(steps=40, output_every=10, checkpoint_every=20))
    (first,) = run_many(
        [(tmp_path, ["run", "case.toml", "--out", "run", "--set", "time.steps=20"])]
    )
    assert_ok(first)
    path = tmp_path / "run" / "checkpoint.h5"
    with h5py.File(path, "r+") as file:
        stored = tomllib.loads(str(file.attrs["case_toml"]))
        del stored["contact"]["normal_model"], stored["output"]
        file.attrs["case_toml"] = tomli_w.dumps(stored)
    (resumed,) = run_many(
        [(tmp_path, ["run", "case.toml", "--out", "run", "--resume", "--set", "time.steps=40"])]
    )
    assert_ok(resumed)
    assert checkpoint_step(path) == 40
