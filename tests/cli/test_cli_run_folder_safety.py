"""The run folder under concurrency, signals and I/O failure (README, "One run per
folder"): one run per folder (a second exits 2 naming the holder, the first finishes
intact), a start killed before its first checkpoint is started again by a plain run, a
signal during start-up exits 130 with one line, a folder that cannot be created is bad
input, a reader holding the trajectory is a one-line I/O error, and a file-size limit
reached mid-run (as a full disk) exits 4 with one line, keeps the last checkpoint, leaves
no partial one, and resumes bit for bit."""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import time
from pathlib import Path

import h5py
import pytest
from cli_helpers import (
    assert_ok,
    checkpoint_step,
    describe,
    edem_command,
    exactly_equal,
    h5_datasets,
    run_edem,
    start_edem,
    tumbling_case,
    wait_for,
    write,
)

LONG_STEPS = 100_000_000
"""Far more than can run during a test: such a run ends by a signal."""


def _stop(process: subprocess.Popen, sig=signal.SIGTERM) -> subprocess.CompletedProcess:
    if process.poll() is None:
        process.send_signal(sig)
    try:
        stdout, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    return subprocess.CompletedProcess(process.args, process.returncode, stdout, stderr)


def _logged(folder, text: str) -> bool:
    log = folder / "log.txt"
    return log.is_file() and text in log.read_text()


def _assert_one_line_error(result, code: int, *fragments: str) -> None:
    """Exit `code` and, besides warnings, one line on stderr: "error: ..." with the
    fragments."""
    assert result.returncode == code, describe(result)
    lines = [line for line in result.stderr.splitlines() if not line.startswith("warning:")]
    assert len(lines) == 1 and lines[0].startswith("error: "), describe(result)
    for fragment in fragments:
        assert fragment in lines[0], describe(result)


def test_a_second_run_on_a_running_folder_exits_2_naming_the_first(tmp_path):
    write(tmp_path / "case.toml",
          tumbling_case(steps=LONG_STEPS, output_every=500, checkpoint_every=400))  # fmt: skip
    first = start_edem(tmp_path, "run", "case.toml", "--out", "run")
    try:
        wait_for(lambda: _logged(tmp_path / "run", "checkpoint at") or first.poll() is not None,
                 timeout=60, what="the first run's first periodic checkpoint")  # fmt: skip
        for args in (("--resume",), ("--overwrite",), ()):
            second = run_edem(tmp_path, "run", "case.toml", "--out", "run", *args)
            _assert_one_line_error(second, 2, "in use by another edem run", f"pid {first.pid}")
        assert first.poll() is None, "the first run was disturbed"
    finally:
        result = _stop(first)
    assert result.returncode == 130, describe(result)
    # The first run's folder is whole: its checkpoint resumes.
    kept = checkpoint_step(tmp_path / "run/checkpoint.h5")
    resumed = run_edem(tmp_path, "run", "case.toml", "--out", "run", "--resume",
                       "--set", f"time.steps={kept + 10}")  # fmt: skip
    assert_ok(resumed)


def test_two_runs_started_together_into_one_new_folder(tmp_path):
    write(tmp_path / "case.toml", tumbling_case(steps=LONG_STEPS, output_every=500))
    runs = [start_edem(tmp_path, "run", "case.toml", "--out", "run") for _ in range(2)]
    try:
        wait_for(lambda: any(p.poll() is not None for p in runs), timeout=60,
                 what="one of the two runs to be refused")  # fmt: skip
    finally:
        results = [_stop(p) for p in runs]
    codes = sorted(r.returncode for r in results)
    assert codes == [2, 130], [describe(r) for r in results]
    refused = next(r for r in results if r.returncode == 2)
    _assert_one_line_error(refused, 2)
    with h5py.File(tmp_path / "run/trajectory.h5", "r") as file:
        assert file["particles/mass"][()].min() > 0.0
        assert file["frames/step"].shape[0] >= 1


def test_a_start_killed_before_its_first_checkpoint_is_started_again(tmp_path):
    """What a kill leaves between the folder's creation and the step-0 checkpoint: the lock
    file, case.toml, log.txt and a trajectory without frames."""
    write(tmp_path / "case.toml", tumbling_case(steps=20, output_every=10))
    folder = tmp_path / "run"
    folder.mkdir()
    for name, text in (("edem.lock", ""), ("case.toml", "name = 'x'\n"), ("log.txt", "start\n"),
                       ("trajectory.h5", "")):  # fmt: skip
        (folder / name).write_text(text)
    assert_ok(run_edem(tmp_path, "run", "case.toml", "--out", "run"))
    assert checkpoint_step(folder / "checkpoint.h5") == 20
    assert "interrupted before its first checkpoint" in (folder / "log.txt").read_text()
    # A folder holding a checkpoint is a run: refused as before.
    refused = run_edem(tmp_path, "run", "case.toml", "--out", "run")
    _assert_one_line_error(refused, 2, "already exists")


def test_a_folder_that_cannot_be_created_is_bad_input(tmp_path):
    write(tmp_path / "case.toml", tumbling_case(steps=20, output_every=10))
    (tmp_path / "file").write_text("not a folder\n")
    result = run_edem(tmp_path, "run", "case.toml", "--out", "file/run")
    _assert_one_line_error(result, 2, "file/run")


def test_a_read_only_output_location_is_bad_input(tmp_path):
    """A folder where nothing may be written: a read-only folder (root writes anywhere, so
    as root a folder of sysfs, which refuses new entries to everyone)."""
    write(tmp_path / "case.toml", tumbling_case(steps=20, output_every=10))
    if os.geteuid() == 0:
        out = Path("/sys/edem-read-only-test/run")
    else:
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o555)
        out = locked / "run"
    result = run_edem(tmp_path, "run", "case.toml", "--out", out)
    _assert_one_line_error(result, 2, str(out.parent), "cannot create or write")
    assert not out.exists()


def _limit_file_size(limit: int):
    return lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))


def test_a_full_disk_exits_4_keeping_the_last_checkpoint(tmp_path):
    """RLIMIT_FSIZE (ulimit -f) fails every write past its size as a full disk fails every
    write: the trajectory (3 bodies, a frame every 10 steps) comes within io/room.py's
    margin of 1 MiB of a limit of 1.25 MB after about 1,500 steps; the run sees it coming
    and stops cleanly."""
    limit, steps = 1_250_000, 2500
    write(tmp_path / "case.toml",
          tumbling_case(steps=steps, output_every=10, checkpoint_every=100))  # fmt: skip
    process = subprocess.run(
        edem_command("run", "case.toml", "--out", "run"), cwd=tmp_path, capture_output=True,
        text=True, timeout=120, preexec_fn=_limit_file_size(limit),
    )  # fmt: skip
    _assert_one_line_error(process, 4, "file-size limit", "--resume")
    folder = tmp_path / "run"
    assert not (folder / "checkpoint.h5.tmp").exists(), "a partial checkpoint was left"
    kept = checkpoint_step(folder / "checkpoint.h5")
    assert 0 <= kept < steps
    assert_ok(run_edem(tmp_path, "run", "case.toml", "--out", "run", "--resume"))
    assert_ok(run_edem(tmp_path, "run", "case.toml", "--out", "straight"))
    a = h5_datasets(tmp_path / "straight/trajectory.h5", "frames")
    b = h5_datasets(folder / "trajectory.h5", "frames")
    assert sorted(a) == sorted(b)
    for name in a:
        assert exactly_equal(a[name], b[name]), name


@pytest.mark.parametrize("delay", [0.5, 1.5])
def test_a_signal_during_start_up_exits_130_leaving_a_folder_a_run_can_use(tmp_path, delay):
    """SIGTERM at moments of the start-up (imports, building, the first evaluation, the
    first frame): exit 130 with one line, and the folder is absent, resumable or started
    again by a plain run."""
    write(tmp_path / "case.toml", tumbling_case(steps=30, output_every=10))
    process = start_edem(tmp_path, "run", "case.toml", "--out", "run")
    time.sleep(delay)
    result = _stop(process)
    if result.returncode == 0:
        pytest.skip(f"the run finished within {delay} s")
    _assert_one_line_error(result, 130, "interrupted")
    folder = tmp_path / "run"
    resume = ["--resume"] if (folder / "checkpoint.h5").exists() else []
    assert_ok(run_edem(tmp_path, "run", "case.toml", "--out", "run", *resume))
    assert checkpoint_step(folder / "checkpoint.h5") == 30


def test_a_reader_holding_the_trajectory_open_is_a_clean_error(tmp_path):
    """HDF5 locks a file open for reading against writers: --resume meets that lock."""
    write(tmp_path / "case.toml", tumbling_case(steps=20, output_every=10))
    assert_ok(run_edem(tmp_path, "run", "case.toml", "--out", "run", "--set", "time.steps=10"))
    with h5py.File(tmp_path / "run/trajectory.h5", "r"):
        result = run_edem(tmp_path, "run", "case.toml", "--out", "run", "--resume")
    _assert_one_line_error(result, 4, "trajectory.h5")
    assert_ok(run_edem(tmp_path, "run", "case.toml", "--out", "run", "--resume"))
