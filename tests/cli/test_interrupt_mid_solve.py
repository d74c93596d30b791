"""Ctrl-C in the middle of a long induced-charge solve (stop.py): the run ends within about
a second with exit code 130, the checkpoint is that of the last completed step, and a resumed
run gives every dataset of an uninterrupted one bit for bit."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

STEPS = 6
CASE = f"""
name = "interrupt"
[field]
external = [0.0, 0.0, 1.0e5]
[time]
dt = 1e-6
steps = {STEPS}
output_every = 1
checkpoint_every = 100
[electrostatics]
enabled = true
update_every = 1
tolerance = 1e-8  # solves long enough to be interrupted in the middle
patches_per_unit_sphere = 2500
[[material]]
name = "glass"
density = 2500.0
youngs_modulus = 1e7
poisson_ratio = 0.25
permittivity = 5.0
[[particle]]
material = "glass"
semi_axes = [0.5e-3, 0.5e-3, 0.5e-3]
position = [0.0, 0.0, 0.0]
velocity = [0.01, 0.0, 0.0]
charge = 2e-12
[[particle]]
material = "glass"
semi_axes = [0.5e-3, 0.5e-3, 0.5e-3]
position = [1.0005e-3, 0.0, 0.0]
charge = 1e-12
"""


def edem(cwd, *args, cache):
    return subprocess.Popen(
        [sys.executable, "-m", "edem_cli", *args],
        cwd=cwd,
        env=dict(os.environ, EDEM_CACHE_DIR=str(cache)),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def datasets(path):
    found = {}
    with h5py.File(path, "r") as file:
        file.visititems(
            lambda name, obj: (
                found.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None
            )
        )
    return found


@pytest.mark.slow  # a minute or more of induced-charge solves: kept out of CI's 15 minutes
def test_ctrl_c_mid_solve_stops_within_a_second_and_resumes_bit_for_bit(tmp_path):
    cache = tmp_path / "mesh-cache"
    (tmp_path / "case.toml").write_text(CASE, encoding="utf-8")
    straight = edem(tmp_path, "run", "case.toml", "--out", "straight", cache=cache)
    straight.communicate(timeout=500)
    assert straight.returncode == 0
    log = (tmp_path / "straight" / "log.txt").read_text()
    solve_seconds = [float(line.split(" s solving")[0].rsplit(", ", 1)[1]) for line in
                     log.splitlines() if " s solving" in line]  # fmt: skip
    assert min(solve_seconds[1:]) > 1.0, f"solves too quick to interrupt: {solve_seconds}"

    run = edem(tmp_path, "run", "case.toml", "--out", "stopped", cache=cache)
    log_path = tmp_path / "stopped" / "log.txt"
    deadline = time.monotonic() + 300
    while not (log_path.exists() and "step 2:" in log_path.read_text()):
        assert run.poll() is None and time.monotonic() < deadline, run.communicate()
        time.sleep(0.05)
    time.sleep(0.5 * min(solve_seconds[1:]))  # well inside the solve of step 3
    sent = time.monotonic()
    run.send_signal(signal.SIGINT)
    _, err = run.communicate(timeout=60)
    latency = time.monotonic() - sent
    assert run.returncode == 130, err
    assert "Traceback" not in err
    assert latency < 1.5, f"took {latency:.2f} s to stop"
    with h5py.File(tmp_path / "stopped" / "checkpoint.h5", "r") as file:
        stopped_at = int(file.attrs["step"])
    assert stopped_at == 2
    assert f"interrupted at step {stopped_at}" in log_path.read_text()

    resumed = edem(tmp_path, "run", "case.toml", "--out", "stopped", "--resume", cache=cache)
    _, err = resumed.communicate(timeout=500)
    assert resumed.returncode == 0, err
    for name in ("trajectory.h5", "checkpoint.h5"):
        a = datasets(tmp_path / "straight" / name)
        b = datasets(tmp_path / "stopped" / name)
        assert sorted(a) == sorted(b)
        assert [k for k in a if not np.array_equal(a[k], b[k])] == [], name
