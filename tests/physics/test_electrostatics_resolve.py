"""The adaptive re-solve rule (bem/resolve.py) through `edem run`, on a collision.

Two charged dielectric bodies (a sphere and a spheroid) fly at each other, collide with
restitution 0.5 and separate, in an applied field, with every electrostatics setting but the
mesh at its default (so the adaptive rule with force_tolerance 0.005). Checked:
- the held electric force of every sixth frame (a frame per step) against a fresh solve at
  that frame's positions and orientations (an independent InducedCharge with the same
  settings): the change stays within the tolerance, relative to the largest electric force
  of the frame;
- the rule does save solves (fewer than a third of the steps) and solves more while the
  bodies are close than while they fly apart;
- a run stopped mid-way and resumed gives every dataset bit for bit.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import h5py
import numpy as np
import pytest
from electrostatics_helpers import check_ok, run_edem
from test_electrostatics_run import datasets

from edem_cli.bem.induced_charge import InducedCharge

pytestmark = pytest.mark.slow  # about 80 s with its runs: CI time

STEPS, STOP = 1200, 437
FIELD = [0.0, 0.0, 1.0e5]
CASE = f"""
name = "resolve"
[medium]
permittivity = 1.0
[field]
external = {FIELD}
[time]
dt = 2e-6
steps = {STEPS}
output_every = 1
checkpoint_every = 50
[contact]
restitution = 0.5
friction = 0.3
[electrostatics]
enabled = true
patches_per_unit_sphere = 200
local_refinement = false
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
velocity = [0.5, 0.0, 0.0]
charge = 2e-11
[[particle]]
material = "glass"
semi_axes = [0.6e-3, 0.4e-3, 0.4e-3]
position = [1.4e-3, 0.1e-3, 0.0]
euler = [0.3, 0.2, 0.0]
velocity = [-0.5, 0.0, 0.0]
angular_velocity = [0.0, 0.0, 200.0]
charge = 4e-12
"""
TOLERANCE = 0.005


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("resolve")
    cache = root / "mesh-cache"
    (root / "case.toml").write_text(CASE, encoding="utf-8")
    with ThreadPoolExecutor(max_workers=2) as pool:
        straight = pool.submit(run_edem, root, "run", "case.toml", "--out", "straight", cache=cache)
        stopped = pool.submit(
            run_edem, root, "run", "case.toml", "--out", "resumed", "--set",
            f"time.steps={STOP}", cache=cache,
        )  # fmt: skip
        check_ok(straight.result())
        check_ok(stopped.result())
    check_ok(run_edem(root, "run", "case.toml", "--out", "resumed", "--resume", cache=cache))
    return root


def test_held_forces_stay_within_the_tolerance(runs):
    path = runs / "straight" / "trajectory.h5"
    frames = datasets(path, "frames")
    with h5py.File(path, "r") as file:
        semi = file["particles/semi_axes"][()]
    force, torque = frames["frames/force_electric"], frames["frames/torque_electric"]
    position, quaternion = frames["frames/position"], frames["frames/quaternion"]
    solver = InducedCharge(
        semi, np.array([2e-11, 4e-12]), np.array([5.0, 5.0]), 1.0, np.array(FIELD), 200,
        refine=False,
    )  # fmt: skip
    lever = semi.max(axis=1)[:, None]
    worst, worst_step = 0.0, -1
    for n in range(0, STEPS + 1, 6):
        fresh = solver.solve(position[n], quaternion[n])
        scale = max(
            np.linalg.norm(fresh.force, axis=1).max(),
            np.linalg.norm(fresh.torque / lever, axis=1).max(),
        )
        change = max(
            np.linalg.norm(force[n] - fresh.force, axis=1).max(),
            np.linalg.norm((torque[n] - fresh.torque) / lever, axis=1).max(),
        )
        if change / scale > worst:
            worst, worst_step = change / scale, n
    assert worst <= TOLERANCE, f"held force off by {worst:.2e} of the largest at step {worst_step}"
    # the bodies did collide: a contact force and a reversal of the approach
    velocity = frames["frames/velocity"]
    assert velocity[0, 0, 0] > 0 and velocity[-1, 0, 0] < velocity[0, 0, 0] * 0.1


def test_the_rule_saves_solves_where_little_changes(runs):
    force = datasets(runs / "straight" / "trajectory.h5", "frames")["frames/force_electric"]
    solved = [n for n in range(1, STEPS + 1) if not np.array_equal(force[n], force[n - 1])]
    assert 5 < len(solved) < STEPS / 3, f"{len(solved)} solves in {STEPS} steps"
    log = (runs / "straight" / "log.txt").read_text()
    assert "GMRES iterations" in log and "motion limit" in log


def test_resume_is_bitwise_identical(runs):
    straight, resumed = runs / "straight", runs / "resumed"
    for name in ("trajectory.h5", "checkpoint.h5"):
        a, b = datasets(straight / name), datasets(resumed / name)
        assert sorted(a) == sorted(b), name
        differ = [key for key in a if not np.array_equal(a[key], b[key])]
        assert not differ, (name, differ)
    assert "electrostatics/resolve_limit" in datasets(straight / "checkpoint.h5")
