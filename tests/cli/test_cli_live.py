"""Watching a running run: the trajectory opens while frames are added (HDF5 SWMR), every
reader sees a prefix of complete frames that the finished file holds bit for bit, `edem info`
shows the run's progress, and the log has one thermo line per frame."""

from __future__ import annotations

import re

import h5py
import numpy as np
from cli_helpers import assert_ok, run_edem, start_edem, tumbling_case, wait_for, write

from edem_cli.io.trajectory import open_for_reading, readable_frames

STEPS, EVERY = 800, 4


def test_a_running_run_reads_as_a_consistent_prefix_and_shows_its_progress(tmp_path):
    write(tmp_path / "case.toml", tumbling_case(steps=STEPS, output_every=EVERY))
    folder = tmp_path / "run"
    process = start_edem(tmp_path, "run", "case.toml", "--out", "run")
    seen, info = [], None
    try:
        wait_for(lambda: (folder / "trajectory.h5").exists() or process.poll() is not None,
                 timeout=120, what="the trajectory")  # fmt: skip
        while process.poll() is None:
            try:
                with open_for_reading(folder / "trajectory.h5") as file:
                    frames = readable_frames(file)
                    if frames:
                        seen.append((frames, file["frames/step"][:frames],
                                     file["frames/position"][frames - 1],
                                     file["frames/shape"][frames - 1]))  # fmt: skip
            except OSError:
                continue  # the run is creating the file, or has just closed it
            if info is None and len(seen) > 5 and seen[-1][0] > 10:
                info = run_edem(tmp_path, "info", "run")
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 0, stderr
    assert len(seen) > 10, f"only {len(seen)} reads while the run ran"
    with h5py.File(folder / "trajectory.h5", "r") as file:  # a plain reader, once it ended
        steps = file["frames/step"][()]
        for frames, prefix, position, shape in seen:
            assert np.array_equal(prefix, steps[:frames])
            assert np.array_equal(position, file["frames/position"][frames - 1])
            assert np.array_equal(shape, file["frames/shape"][frames - 1])
    np.testing.assert_array_equal(steps, np.arange(0, STEPS + 1, EVERY))
    assert info is not None, "no read saw more than 10 frames while the run ran"
    assert_ok(info)
    match = re.search(r"state +running \(pid \d+.*\), step (\d+) of 800", info.stdout)
    assert match, info.stdout
    assert 0 < int(match[1]) < STEPS
    log = (folder / "log.txt").read_text().splitlines()
    thermo = [
        line for line in log if re.search(r"step \d+: t = .* contacts, largest overlap", line)
    ]
    assert len(thermo) == len(steps)
    assert all("kinetic" in line and "steps/s" in line for line in thermo)
