"""Ctrl-C (SIGINT) during a run: exit 130 with a checkpoint past step 0, and
`--resume` from it completes and matches an uninterrupted run bit for bit."""

from __future__ import annotations

import signal
import subprocess

import h5py
from cli_helpers import (
    assert_ok,
    checkpoint_step,
    describe,
    exactly_equal,
    h5_datasets,
    run_many,
    start_edem,
    tumbling_case,
    wait_for,
    write,
)

LONG_STEPS = 100_000_000
"""Far more than can run during the test: the run is always stopped by the signal."""
EXTRA = 123
"""Steps the resumed run goes past the interruption."""


def _log_has_checkpoint(log) -> bool:
    return log.is_file() and "checkpoint at step" in log.read_text()


def test_ctrl_c_writes_checkpoint_and_resume_completes(tmp_path):
    write(
        tmp_path / "case.toml",
        tumbling_case(steps=LONG_STEPS, output_every=500, checkpoint_every=400),
    )
    folder = tmp_path / "run"
    process = start_edem(tmp_path, "run", "case.toml", "--out", "run")
    try:
        # The loop is running (with its signal handler) once a periodic checkpoint is logged.
        wait_for(
            lambda: _log_has_checkpoint(folder / "log.txt") or process.poll() is not None,
            timeout=60,
            what="the first periodic checkpoint",
        )
        assert process.poll() is None, "the run ended on its own"
        process.send_signal(signal.SIGINT)
        stdout, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    result = subprocess.CompletedProcess(process.args, process.returncode, stdout, stderr)
    assert process.returncode == 130, describe(result)
    assert "Traceback" not in stderr, describe(result)
    assert "--resume" in stderr, describe(result)
    stopped = checkpoint_step(folder / "checkpoint.h5")
    assert stopped > 0
    with h5py.File(folder / "trajectory.h5", "r") as file:
        steps = file["frames/step"][()]
    assert steps[0] == 0 and steps[-1] <= stopped

    target = stopped + EXTRA
    resumed, straight = run_many(
        [
            (
                tmp_path,
                ["run", "case.toml", "--out", "run", "--resume", "--set", f"time.steps={target}"],
            ),
            (tmp_path, ["run", "case.toml", "--out", "straight", "--set", f"time.steps={target}"]),
        ]
    )
    assert_ok(resumed)
    assert_ok(straight)
    assert checkpoint_step(folder / "checkpoint.h5") == target
    for name, group in (("trajectory.h5", "frames"), ("checkpoint.h5", "/")):
        a = h5_datasets(tmp_path / "straight" / name, group)
        b = h5_datasets(folder / name, group)
        assert sorted(a) == sorted(b)
        for key in a:
            assert exactly_equal(a[key], b[key]), f"{name}:{key} differs after resume"
