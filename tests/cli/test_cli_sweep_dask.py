"""`edem sweep --scheduler`: a sweep on a real Dask distributed cluster, a LocalCluster and
a scheduler with two workers started as processes, one of them killed mid-sweep."""

from __future__ import annotations

import csv
import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from cli_helpers import (
    assert_runs_identical,
    colliding_case,
    describe,
    run_edem,
    run_many,
    start_edem,
    wait_for,
    write,
)

distributed = pytest.importorskip("distributed")
psutil = pytest.importorskip("psutil")


def _statuses(out: Path) -> list[str]:
    with open(out / "sweep.csv", encoding="utf-8", newline="") as handle:
        return [row["status"] for row in csv.DictReader(handle)]


def _by_hand(root: Path, frictions) -> None:
    results = run_many(
        [
            (root, ["run", "base.toml", "--out", f"by_hand/{i}", "--set", f"contact.friction={mu}"])
            for i, mu in enumerate(frictions)
        ]
    )
    assert all(r.returncode == 0 for r in results), [describe(r) for r in results]


@pytest.mark.slow
def test_a_sweep_on_a_local_cluster_equals_separate_runs(tmp_path):
    write(tmp_path / "base.toml", colliding_case())
    write(tmp_path / "s.toml", 'case = "base.toml"\n[grid]\n"contact.friction" = [0.1, 0.2]\n')
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    ) as cluster:
        result = run_edem(tmp_path, "sweep", "s.toml", "--scheduler", cluster.scheduler_address)
    assert result.returncode == 0, describe(result)
    assert _statuses(tmp_path / "runs" / "s") == ["done", "done"]
    _by_hand(tmp_path, (0.1, 0.2))
    for i in range(2):
        assert_runs_identical(tmp_path / "by_hand" / str(i), tmp_path / "runs" / "s" / f"s-00{i}")


def _dask(root: Path, *args: str) -> subprocess.Popen:
    """`dask scheduler ...` or `dask worker ...`: Dask's own command line, in this venv."""
    command = [str(Path(sys.executable).parent / "dask"), *args]
    return subprocess.Popen(command, cwd=root, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _running_a_run(worker: subprocess.Popen) -> bool:
    try:
        children = psutil.Process(worker.pid).children(recursive=True)
        return any("run" in child.cmdline() for child in children)
    except psutil.Error:
        return False


@pytest.mark.slow
def test_a_sweep_survives_a_worker_killed_mid_run(tmp_path):
    """`dask scheduler` and two `dask worker` processes (no nanny: a killed worker stays
    dead). SIGKILL to a worker while it runs a point: the scheduler gives the task to the
    other worker, which resumes the run (its process was stopped at a checkpoint when its
    worker died) and the sweep finishes with every run as an uninterrupted one."""
    write(
        tmp_path / "base.toml",
        colliding_case(steps=60000, output_every=2000, checkpoint_every=100000),
    )
    frictions = (0.1, 0.2, 0.3)
    write(
        tmp_path / "s.toml", f'case = "base.toml"\n[grid]\n"contact.friction" = {list(frictions)}\n'
    )
    file = tmp_path / "scheduler.json"
    processes = [
        _dask(
            tmp_path,
            "scheduler",
            "--scheduler-file",
            str(file),
            "--port",
            "0",
            "--dashboard-address",
            ":0",
        )
    ]
    try:
        wait_for(file.exists, 60, "the scheduler")
        address = json.loads(file.read_text())["address"]
        workers = [
            _dask(
                tmp_path,
                "worker",
                address,
                "--nthreads",
                "1",
                "--no-nanny",
                "--dashboard-address",
                ":0",
            )
            for _ in range(2)
        ]
        processes += workers
        sweep = start_edem(tmp_path, "sweep", "s.toml", "--scheduler", address)
        processes.append(sweep)
        wait_for(lambda: any(_running_a_run(w) for w in workers), 120, "a run on a worker")
        victim = next(w for w in workers if _running_a_run(w))
        wait_for(
            lambda: any((tmp_path / "runs" / "s").glob("s-00?/trajectory.h5")),
            60,
            "a run to write its trajectory",
        )
        victim.send_signal(signal.SIGKILL)
        _, stderr = sweep.communicate(timeout=600)
    finally:
        for process in processes:
            process.kill()
    assert sweep.returncode == 0, stderr
    out = tmp_path / "runs" / "s"
    assert _statuses(out) == ["done"] * 3
    logs = [(out / ".sweep" / "logs" / f"s-00{i}.txt").read_text() for i in range(3)]
    assert any(log.count("$ ") == 2 for log in logs), "no run was started twice"
    _by_hand(tmp_path, frictions)
    for i in range(3):
        assert_runs_identical(tmp_path / "by_hand" / str(i), out / f"s-00{i}")
