"""The trajectory file and run folder contract (docs/architecture.md, section 6), checked on the
files a real `edem run` writes."""

from __future__ import annotations

import re
import tomllib

import h5py
import numpy as np
from cli_helpers import (
    CONTRACT_DT,
    CONTRACT_OUTPUT_EVERY,
    CONTRACT_PARTICLES,
    CONTRACT_STEPS,
    assert_ok,
    ellipsoid_mass,
    h5_attrs,
)

N = len(CONTRACT_PARTICLES)
VECTOR_FRAMES = (
    "position",
    "velocity",
    "angular_velocity",
    "force_contact",
    "force_electric",
    "torque_contact",
    "torque_electric",
)
ENERGIES = ("kinetic_translational", "kinetic_rotational", "elastic", "electrostatic")


def _expected_steps(steps: int, every: int) -> list[int]:
    return sorted(set(range(0, steps + 1, every)) | {steps})


def test_root_attributes(contract_runs):
    attrs = h5_attrs(contract_runs.run / "trajectory.h5")
    assert attrs["format"] == "edem-trajectory"
    assert int(attrs["format_version"]) >= 1
    assert isinstance(attrs["edem_version"], str) and attrs["edem_version"]
    case = tomllib.loads(attrs["case_toml"])
    assert case["name"] == "contract"
    assert case["time"]["steps"] == CONTRACT_STEPS


def test_particle_datasets(contract_runs):
    with h5py.File(contract_runs.run / "trajectory.h5", "r") as file:
        particles = {
            name: file[f"particles/{name}"]
            for name in ("semi_axes", "mass", "inertia", "charge", "permittivity")
        }
        shapes = {
            "semi_axes": (N, 3),
            "mass": (N,),
            "inertia": (N, 3),
            "charge": (N,),
            "permittivity": (N,),
        }
        for name, dataset in particles.items():
            assert dataset.shape == shapes[name], name
            assert dataset.dtype == np.float64, name
        values = {name: dataset[()] for name, dataset in particles.items()}
    semi_axes = np.array([keys["semi_axes"] for _, _, _, keys in CONTRACT_PARTICLES])
    np.testing.assert_array_equal(values["semi_axes"], semi_axes)
    mass = np.array(
        [ellipsoid_mass(keys["semi_axes"], density) for _, density, _, keys in CONTRACT_PARTICLES]
    )
    np.testing.assert_allclose(values["mass"], mass, rtol=1e-14)
    a2, b2, c2 = (semi_axes**2).T
    inertia = mass[:, None] / 5.0 * np.column_stack((b2 + c2, c2 + a2, a2 + b2))
    np.testing.assert_allclose(values["inertia"], inertia, rtol=1e-14)
    np.testing.assert_array_equal(
        values["charge"], [keys.get("charge", 0.0) for _, _, _, keys in CONTRACT_PARTICLES]
    )
    np.testing.assert_array_equal(
        values["permittivity"], [eps for _, _, eps, _ in CONTRACT_PARTICLES]
    )


def test_frame_datasets_shapes_and_dtypes(contract_runs):
    t = len(_expected_steps(CONTRACT_STEPS, CONTRACT_OUTPUT_EVERY))
    with h5py.File(contract_runs.run / "trajectory.h5", "r") as file:
        frames = file["frames"]
        assert frames["step"].shape == (t,)
        step_dtype = frames["step"].dtype
        assert np.issubdtype(step_dtype, np.integer) or step_dtype == np.float64
        assert frames["time"].shape == (t,) and frames["time"].dtype == np.float64
        for name in VECTOR_FRAMES:
            assert frames[name].shape == (t, N, 3), name
            assert frames[name].dtype == np.float64, name
        assert frames["quaternion"].shape == (t, N, 4)
        assert frames["quaternion"].dtype == np.float64
        for name in ENERGIES:
            dataset = frames[f"energy/{name}"]
            assert dataset.shape == (t,) and dataset.dtype == np.float64, name
        for name in [*VECTOR_FRAMES, "quaternion", "time"]:
            assert np.isfinite(frames[name][()]).all(), name


def test_frames_at_step_zero_every_output_and_last(contract_runs):
    with h5py.File(contract_runs.run / "trajectory.h5", "r") as file:
        steps = file["frames/step"][()]
        times = file["frames/time"][()]
    expected = _expected_steps(CONTRACT_STEPS, CONTRACT_OUTPUT_EVERY)
    assert expected == [0, 3, 6, 9, 10]
    np.testing.assert_array_equal(steps, expected)
    assert times[0] == 0.0
    np.testing.assert_allclose(times, np.array(expected) * CONTRACT_DT, rtol=1e-14, atol=0)


def test_frame_zero_is_the_initial_state(contract_runs):
    with h5py.File(contract_runs.run / "trajectory.h5", "r") as file:
        frame = {
            name: file[f"frames/{name}"][0]
            for name in ("position", "velocity", "angular_velocity", "quaternion")
        }
        quaternions = file["frames/quaternion"][()]
    given = [keys for _, _, _, keys in CONTRACT_PARTICLES]
    np.testing.assert_array_equal(frame["position"], [k["position"] for k in given])
    np.testing.assert_array_equal(
        frame["velocity"], [k.get("velocity", [0.0, 0.0, 0.0]) for k in given]
    )
    # angular_velocity is in the inertial frame, as given in the case
    np.testing.assert_allclose(
        frame["angular_velocity"], [k["angular_velocity"] for k in given], rtol=1e-12, atol=1e-12
    )
    np.testing.assert_array_equal(frame["quaternion"][0], [0.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(frame["quaternion"][2], [0.0, 0.0, 2**-0.5, 2**-0.5], rtol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(quaternions, axis=2), 1.0, rtol=1e-12)


def test_zero_steps_writes_exactly_one_frame(contract_runs):
    with h5py.File(contract_runs.zero / "trajectory.h5", "r") as file:
        assert file["frames/step"][()].tolist() == [0]
        assert file["frames/time"][()].tolist() == [0.0]
        for name in [*VECTOR_FRAMES, "quaternion"]:
            assert file[f"frames/{name}"].shape[0] == 1, name
        for name in ENERGIES:
            assert file[f"frames/energy/{name}"].shape == (1,), name
        position = file["frames/position"][0]
    np.testing.assert_array_equal(position, [k["position"] for _, _, _, k in CONTRACT_PARTICLES])
    with h5py.File(contract_runs.zero / "checkpoint.h5", "r") as file:
        assert int(file.attrs["step"]) == 0


def test_run_folder_holds_resolved_case_log_and_checkpoint(contract_runs):
    folder = contract_runs.run
    for name in ("case.toml", "trajectory.h5", "checkpoint.h5", "log.txt"):
        assert (folder / name).is_file(), name
    assert (folder / "log.txt").read_text().strip()
    resolved = (folder / "case.toml").read_text()
    assert resolved == h5_attrs(folder / "trajectory.h5")["case_toml"]
    case = tomllib.loads(resolved)
    assert case["time"]["steps"] == CONTRACT_STEPS
    assert len(case["particle"]) == N
    with h5py.File(folder / "checkpoint.h5", "r") as file:
        assert int(file.attrs["step"]) == CONTRACT_STEPS


def test_resolved_case_loads_back(contract_commands):
    """`edem check` accepts the run folder's case.toml as it is (same particle count)."""
    result = contract_commands["check-resolved"]
    assert_ok(result)
    assert re.search(rf"^particles\s+{N}\b", result.stdout, re.MULTILINE), result.stdout
