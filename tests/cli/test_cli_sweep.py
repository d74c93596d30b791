"""`edem sweep` run locally and as a batch array, and `edem sweep-collect`: the same results
bit for bit as separate `edem run` calls, failures recorded, interruption and resume, one
sweep per folder."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from cli_helpers import (
    assert_bad_input,
    assert_runs_identical,
    colliding_case,
    describe,
    run_edem,
    run_many,
    start_edem,
    wait_for,
    write,
)

POINTS = {"e0.3": ["contact.restitution=0.3"], "e0.9": ["contact.restitution=0.9"]}
SWEEP = """case = "base.toml"
name = "e{contact.restitution}"
[set]
"time.steps" = 550
[[point]]
"contact.restitution" = 0.3
[[point]]
"contact.restitution" = 0.9
[[point]]                          # diverges at its first step (exit 3)
"contact.restitution" = 0.5
"particle.0.velocity" = [500.0, 0.0, 0.0]
"""


def _table(folder: Path) -> list[dict[str, str]]:
    with open(folder / "sweep.csv", encoding="utf-8", newline="") as handle:
        return list(csv.DictReader(handle))


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """The sweep with two workers, and the two good points run by hand with `edem run`."""
    root = tmp_path_factory.mktemp("sweep")
    write(root / "base.toml", colliding_case())
    write(root / "study.toml", SWEEP)
    result = run_edem(root, "sweep", "study.toml", "--workers", "2")
    by_hand = run_many(
        [
            (
                root,
                [
                    "run",
                    "base.toml",
                    "--out",
                    f"by_hand/{name}",
                    "--set",
                    "time.steps=550",
                    "--set",
                    *overrides,
                ],
            )
            for name, overrides in POINTS.items()
        ]
    )
    return root, result, by_hand


def test_a_local_sweep_equals_separate_runs_bit_for_bit(swept):
    root, _, by_hand = swept
    assert all(r.returncode == 0 for r in by_hand), [describe(r) for r in by_hand]
    for name in POINTS:
        assert_runs_identical(root / "by_hand" / name, root / "runs" / "study" / name)


def test_a_failing_run_is_recorded_and_the_others_finish(swept):
    root, result, _ = swept
    assert result.returncode == 5, describe(result)
    assert "Traceback" not in result.stderr
    rows = {row["run"]: row for row in _table(root / "runs" / "study")}
    assert [rows[n]["status"] for n in ("e0.3", "e0.9", "e0.5")] == ["done", "done", "failed"]
    assert rows["e0.5"]["exit_code"] == "3"
    assert "diverged" in rows["e0.5"]["error"]
    assert "2 done, 1 failed" in result.stderr


def test_the_summary_holds_the_swept_keys_and_the_final_state(swept):
    root, _, _ = swept
    table = _table(root / "runs" / "study")
    header = list(table[0])
    assert header[:5] == [
        "run",
        "status",
        "exit_code",
        "contact.restitution",
        "particle.0.velocity",
    ]
    assert header[5] == "wall_s" and header[-1] == "error"
    row = table[1]
    assert row["contact.restitution"] == "0.9" and row["particle.0.velocity"] == ""
    with h5py.File(root / "runs" / "study" / "e0.9" / "trajectory.h5", "r") as file:
        mass = file["particles/mass"][()]
        position = file["frames/position"][-1]
        velocity = file["frames/velocity"][-1]
        assert float(row["energy_kinetic_translational"]) == float(
            file["frames/energy/kinetic_translational"][-1]
        )
        assert int(row["steps"]) == int(file["frames/step"][-1]) == 550
    centre = mass @ position / mass.sum()
    assert float(row["com_z"]) == pytest.approx(centre[2], rel=1e-12)
    assert float(row["height_mean"]) == pytest.approx(position[:, 2].mean(), rel=1e-12)
    assert float(row["speed_max"]) == pytest.approx(np.linalg.norm(velocity, axis=1).max())
    assert 0.0 <= float(row["overlap_max"]) < 0.3
    assert float(row["wall_s"]) > 0


def test_dry_run_lists_and_validates_every_point_and_runs_nothing(tmp_path):
    write(tmp_path / "base.toml", colliding_case())
    write(tmp_path / "good.toml", 'case = "base.toml"\n[grid]\n"contact.friction" = [0.1, 0.2]\n')
    result = run_edem(tmp_path, "sweep", "good.toml", "--dry-run")
    assert result.returncode == 0, describe(result)
    assert "good-001" in result.stderr and "contact.friction=0.2" in result.stderr
    bad = 'case = "base.toml"\n[grid]\n"contact.friction" = [0.1, -2.0]\n"time.stepz" = [1]\n'
    write(tmp_path / "bad.toml", bad)
    for extra in ([], ["--dry-run"]):
        result = run_edem(tmp_path, "sweep", "bad.toml", *extra)
        assert_bad_input(result, "2 of the sweep's 2 runs", "run 1 (bad-001)", "friction", "stepz")
    assert not (tmp_path / "runs").exists()


@pytest.mark.slow
def test_a_batch_array_run_by_hand_gives_the_same_runs(swept, tmp_path):
    """The emitted SLURM script, run once per index with SLURM_ARRAY_TASK_ID set."""
    root, _, _ = swept
    out = tmp_path / "array"
    result = run_edem(root, "sweep", "study.toml", "--emit", "slurm", "--out", out)
    assert result.returncode == 0, describe(result)
    script = out / "sweep.slurm"
    text = script.read_text()
    assert "#SBATCH --array=0-2" in text and '--index "$SLURM_ARRAY_TASK_ID"' in text
    assert not (out / "e0.3").exists()
    codes = []
    for index in range(3):
        environment = dict(os.environ, SLURM_ARRAY_TASK_ID=str(index))
        task = subprocess.run(
            ["bash", str(script)], env=environment, capture_output=True, text=True, timeout=600
        )
        codes.append(task.returncode)
    assert codes == [0, 0, 5]
    for name in POINTS:
        assert_runs_identical(root / "by_hand" / name, out / name)
    assert [row["status"] for row in _table(out)] == ["done", "done", "failed"]
    pbs = run_edem(root, "sweep", "study.toml", "--emit", "pbs", "--out", out)
    assert pbs.returncode == 0 and "#PBS -J 0-2" in (out / "sweep.pbs").read_text()


def test_collect_adds_dataset_and_hook_columns_and_plots(swept, tmp_path):
    root, _, _ = swept
    folder = root / "runs" / "study"
    hook = write(
        tmp_path / "hook.py",
        "import h5py\n\ndef spread(run):\n    with h5py.File("
        "run / 'trajectory.h5', 'r') as f:\n        x = f['frames/position'][-1, :, 0]\n"
        "    return {'spread_x': float(x.max() - x.min())}\n",
    )
    result = run_edem(
        root,
        "sweep-collect",
        folder,
        "--column",
        "vz_max=frames.velocity:absmax",
        "--column",
        "kinetic=frames/energy/kinetic_rotational",
        "--hook",
        f"{hook}:spread",
        "--plot",
        "spread_x",
    )
    assert result.returncode == 0, describe(result)
    row = _table(folder)[0]
    with h5py.File(folder / "e0.3" / "trajectory.h5", "r") as file:
        x = file["frames/position"][-1, :, 0]
        assert float(row["vz_max"]) == np.abs(file["frames/velocity"][-1]).max()
        assert float(row["kinetic"]) == file["frames/energy/kinetic_rotational"][-1]
    assert float(row["spread_x"]) == float(x.max() - x.min())
    assert _table(folder)[2]["spread_x"] == ""  # the failed run
    assert (folder / "sweep_spread_x.png").stat().st_size > 5000
    unreduced = run_edem(root, "sweep-collect", folder, "--column", "v=frames.velocity")
    assert_bad_input(unreduced, "frames.velocity", ":mean")


def _long_sweep(root: Path) -> None:
    write(
        root / "base.toml", colliding_case(steps=100000, output_every=5000, checkpoint_every=10**6)
    )
    write(root / "long.toml", f'case = "base.toml"\n[grid]\n"contact.friction" = {FRICTIONS}\n')


FRICTIONS = [0.1, 0.2, 0.3]


@pytest.mark.slow
def test_an_interrupted_sweep_resumes_bit_for_bit_and_a_second_sweep_is_refused(tmp_path):
    """One worker: SIGTERM while the first run steps stops it at a checkpoint and starts no
    other; --resume continues it (bit for bit as a straight run) and runs the rest."""
    _long_sweep(tmp_path)
    out = tmp_path / "runs" / "long"
    first = start_edem(tmp_path, "sweep", "long.toml", "--workers", "1")
    try:
        wait_for(lambda: (out / "long-000" / "trajectory.h5").exists(), 120, "the first run")
        second, task = run_many(
            [
                (tmp_path, ["sweep", "long.toml", "--resume"]),
                (tmp_path, ["sweep", "long.toml", "--index", "1"]),
            ]
        )
        assert_bad_input(second, "in use by another edem sweep", "pid")
        assert_bad_input(task, "in use by another edem sweep")
        first.send_signal(signal.SIGTERM)
        _, stderr = first.communicate(timeout=120)
    finally:
        first.kill()
    assert first.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert [row["status"] for row in _table(out)] == ["interrupted", "pending", "pending"]
    assert not (out / "long-001").exists()
    again = run_edem(tmp_path, "sweep", "long.toml")
    assert_bad_input(again, "already holds a sweep", "--resume")
    resumed = run_edem(tmp_path, "sweep", "long.toml", "--resume")
    assert resumed.returncode == 0, describe(resumed)
    assert [row["status"] for row in _table(out)] == ["done"] * 3
    log = (out / ".sweep" / "logs" / "long-000.txt").read_text()
    assert log.count("$ ") == 2 and log.splitlines()[-1].startswith("done")
    assert "--resume" in [line for line in log.splitlines() if line.startswith("$ ")][1]
    straight = run_edem(
        tmp_path,
        "run",
        "base.toml",
        "--out",
        "straight",
        "--set",
        f"contact.friction={FRICTIONS[0]}",
    )
    assert straight.returncode == 0, describe(straight)
    assert_runs_identical(tmp_path / "straight", out / "long-000")


def test_the_core_install_runs_sweeps_without_dask(tmp_path):
    """With `distributed` not importable: a local sweep runs, --scheduler says what to
    install."""
    write(tmp_path / "base.toml", colliding_case(steps=20))
    write(tmp_path / "s.toml", 'case = "base.toml"\n[[point]]\n"contact.friction" = 0.1\n')
    block = "import sys; sys.modules['distributed'] = None; from edem_cli.entry import main; "

    def edem(*args):
        code = block + f"sys.argv = ['edem', *{list(args)!r}]; main()"
        return subprocess.run(
            [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=600
        )

    local = edem("sweep", "s.toml")
    assert local.returncode == 0, describe(local)
    remote = edem("sweep", "s.toml", "--out", "other", "--scheduler", "tcp://127.0.0.1:1")
    assert_bad_input(remote, "pip install 'edem[dask]'")


def test_the_parquet_table_holds_what_the_csv_holds(swept):
    """sweep.parquet (written when pyarrow is installed) has the csv's columns and values."""
    pq = pytest.importorskip("pyarrow.parquet")
    root, _, _ = swept
    folder = root / "runs" / "study"
    table = pq.read_table(folder / "sweep.parquet").to_pylist()
    rows = _table(folder)
    assert [row["run"] for row in table] == [row["run"] for row in rows]
    for parquet_row, csv_row in zip(table, rows, strict=True):
        assert parquet_row["status"] == csv_row["status"]
        assert parquet_row["exit_code"] == int(csv_row["exit_code"])
        if csv_row["status"] == "done":
            value = parquet_row["energy_kinetic_translational"]
            assert value == float(csv_row["energy_kinetic_translational"])


@pytest.mark.parametrize(
    "options, fragments",
    [
        (["nothing.toml"], ["sweep file", "does not exist"]),
        (["s.toml", "--emit", "lsf"], ["--emit", "slurm, pbs"]),
        (["s.toml", "--threads-per-run", "0"], ["--threads-per-run"]),
        (["s.toml", "--plot", "energy_kinetik"], ["--plot", "energy_kinetic_translational"]),
        (["s.toml", "--plot-against", "friction"], ["--plot-against", "contact.friction"]),
        (["s.toml", "--index", "7"], ["--index 7", "runs 0 to 1"]),
    ],
)
def test_bad_sweep_options_are_bad_input_and_run_nothing(tmp_path, options, fragments):
    write(tmp_path / "base.toml", colliding_case())
    write(tmp_path / "s.toml", 'case = "base.toml"\n[grid]\n"contact.friction" = [0.1, 0.2]\n')
    result = run_edem(tmp_path, "sweep", *options)
    assert_bad_input(result, *fragments)
    assert not any((tmp_path / "runs").glob("*/s-*"))
