"""A run that blows up stops with exit 3, names the step and particles, keeps the last
checkpoint and suggests a time step; an explicit dt above the safe bound warns."""

import h5py
from cli_helpers import case_text, particle, run_edem, write


def _colliding_spheres(
    dt: float, checkpoint_every: int = 2, gap: float = 0.4e-3, output_every: int = 1
) -> str:
    return case_text(
        dt=dt,
        steps=400,
        output_every=output_every,
        checkpoint_every=checkpoint_every,
        particles=[
            particle(
                semi_axes=[1e-3] * 3, position=[-1e-3 - gap / 2, 0.0, 0.0], velocity=[1.0, 0.0, 0.0]
            ),
            particle(
                semi_axes=[1e-3] * 3, position=[1e-3 + gap / 2, 0.0, 0.0], velocity=[-1.0, 0.0, 0.0]
            ),
        ],
    )


def test_blow_up_exits_3_names_step_and_particles_and_keeps_checkpoint(tmp_path):
    """At dt = 0.4 ms the spheres close 0.8 mm per step: at step 3 they overlap by 40%."""
    write(tmp_path / "case.toml", _colliding_spheres(dt=4e-4, checkpoint_every=1, gap=2e-3))
    result = run_edem(tmp_path, "run", "case.toml")
    assert result.returncode == 3, result.stderr
    assert "diverged at step" in result.stderr
    assert "particle[0]" in result.stderr and "particle[1]" in result.stderr
    assert "time.dt" in result.stderr and "Traceback" not in result.stderr
    failed_step = int(result.stderr.split("diverged at step ")[1].split(":")[0])
    with h5py.File(tmp_path / "runs" / "case" / "checkpoint.h5") as checkpoint:
        kept = int(checkpoint.attrs["step"])
    assert 0 < kept < failed_step
    assert "diverged" in (tmp_path / "runs" / "case" / "log.txt").read_text()


def test_explicit_dt_above_the_safe_step_warns_and_runs(tmp_path):
    write(tmp_path / "case.toml", case_text(dt=1e-4, steps=3))
    result = run_edem(tmp_path, "run", "case.toml")
    assert result.returncode == 0, result.stderr
    assert "warning: time.dt" in result.stderr and "safe time step" in result.stderr


def test_auto_dt_keeps_the_same_collision_stable(tmp_path):
    write(tmp_path / "case.toml",
          _colliding_spheres(dt="auto", checkpoint_every=1000, output_every=50))  # fmt: skip
    result = run_edem(tmp_path, "run", "case.toml", "--set", "time.steps=3000")
    assert result.returncode == 0, result.stderr
    assert "warning" not in result.stderr


def test_too_deep_initial_overlap_is_bad_input_and_writes_nothing(tmp_path):
    """allow_initial_overlap accepts shallow overlaps only: a 40% overlap at step 0 is an
    input error (exit 2, no run folder), not a divergence."""
    text = case_text(
        steps=5,
        particles=[
            particle(semi_axes=[1e-3] * 3, position=[0.0, 0.0, 0.0]),
            particle(semi_axes=[1e-3] * 3, position=[1.2e-3, 0.0, 0.0]),
        ],
    )
    write(tmp_path / "case.toml", text + "\n[contact]\nallow_initial_overlap = true\n")
    result = run_edem(tmp_path, "run", "case.toml")
    assert result.returncode == 2, result.stderr
    assert "initial state" in result.stderr and "particle[0] and particle[1]" in result.stderr
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").iterdir())
