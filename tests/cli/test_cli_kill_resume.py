"""SIGKILL at random moments, start-up and the first frames included, then `edem run` again
(`--resume` when the folder holds a checkpoint, plain when the kill came before the first
one): the finished run equals an uninterrupted one bit for bit, frames and checkpoint, for a
contact case and an electrostatics case (induced charges re-solved every other step,
surface charges written). The default suite kills the contact case three times; `-m slow`
kills each case 25 times (and the electrostatics case twice)."""

from __future__ import annotations

import subprocess
import time

import numpy as np
import pytest
from cli_helpers import (
    assert_ok,
    assert_runs_identical,
    case_text,
    colliding_case,
    edem_command,
    material,
    particle,
    run_edem,
    table,
    write,
)


def _charged_case() -> str:
    axes = [[0.5e-3, 0.3e-3, 0.3e-3], [0.4e-3, 0.4e-3, 0.25e-3]]
    particles = [
        particle(
            semi_axes=axes[k % 2],
            position=[1.1e-3 * k, 0.0, 0.05e-3 * k],
            velocity=[0.0, 0.0, -0.05 * k],
            euler=[0.3 * k, 0.2, 0.1],
            charge=(-1) ** k * 2e-12,
        )
        for k in range(4)
    ]
    return case_text(
        name="charged",
        dt=2e-6,
        steps=60,
        output_every=5,
        checkpoint_every=8,
        materials=[material(permittivity=4.0)],
        particles=particles,
        extra=table(
            "electrostatics",
            enabled=True,
            patches_per_unit_sphere=60,
            update_every=2,
            local_refinement=False,
            write_surface_charge=True,
        ),
    )


CASES = {
    "contact": lambda: colliding_case(steps=500, output_every=23, checkpoint_every=40),
    "electrostatics": _charged_case,
}


def _args(folder) -> list[str]:
    resume = ["--resume"] if (folder / "checkpoint.h5").exists() else []
    return ["run", "case.toml", "--out", "killed", *resume]


def _kill_and_finish(work, kills: int, longest: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    folder = work / "killed"
    for _ in range(kills):
        process = subprocess.Popen(
            edem_command(*_args(folder)),
            cwd=work,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        time.sleep(rng.uniform(0.0, longest))
        process.kill()
        _, stderr = process.communicate(timeout=60)
        assert "Traceback" not in stderr, stderr
    assert_ok(run_edem(work, *_args(folder)))


@pytest.mark.parametrize(
    "name, kills",
    [
        pytest.param("contact", 3, id="contact"),
        pytest.param("electrostatics", 2, id="electrostatics", marks=pytest.mark.slow),
        pytest.param("contact", 25, id="contact-25", marks=pytest.mark.slow),
        pytest.param("electrostatics", 25, id="electrostatics-25", marks=pytest.mark.slow),
    ],
)
def test_killed_anywhere_the_run_finishes_as_an_uninterrupted_one(tmp_path, name, kills):
    write(tmp_path / "case.toml", CASES[name]())
    started = time.perf_counter()
    straight = run_edem(tmp_path, "run", "case.toml", "--out", "straight")
    assert_ok(straight)
    # Kills fall anywhere from the interpreter's start to the end of a whole run.
    longest = time.perf_counter() - started
    _kill_and_finish(tmp_path, kills, longest, seed=kills)
    assert_runs_identical(tmp_path / "straight", tmp_path / "killed")
