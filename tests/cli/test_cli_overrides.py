"""`--set KEY=VALUE` overrides any case key (value parsed as TOML, bare words as strings), and
the overridden value is what runs and what the run folder's case.toml records."""

from __future__ import annotations

import tomllib

import h5py
import numpy as np
import pytest
from cli_helpers import assert_ok, case_text, particle, run_many, write

BASE = case_text(
    name="base",
    dt=1e-5,
    steps=20,
    output_every=3,
    particles=[
        particle(position=[0.0, 0.0, 0.0], velocity=[0.1, 0.0, 0.0]),
        particle(position=[0.01, 0.0, 0.0], charge=3e-14),
    ],
)

OVERRIDES = {
    "steps": ["--set", "time.steps=3", "--set", "time.steps=7"],
    "charge": ["--set", "particle.0.charge=1e-15"],
    "dt-auto": ["--set", "time.dt=auto"],
    "name": ["--set", "name=other"],
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Each override run in its own folder (all at once); name -> working folder."""
    roots = {}
    for name in OVERRIDES:
        roots[name] = tmp_path_factory.mktemp(name)
        write(roots[name] / "case.toml", BASE)
    results = run_many(
        [(roots[name], ["run", "case.toml", *args]) for name, args in OVERRIDES.items()]
    )
    for result in results:
        assert_ok(result)
    return roots


def _resolved(folder) -> dict:
    return tomllib.loads((folder / "case.toml").read_text())


def test_set_time_steps(runs):
    """time.steps=7, given after time.steps=3: the last --set of a key wins."""
    folder = runs["steps"] / "runs" / "base"
    with h5py.File(folder / "trajectory.h5", "r") as file:
        steps = file["frames/step"][()]
    assert steps[-1] == 7
    np.testing.assert_array_equal(steps, [0, 3, 6, 7])
    assert _resolved(folder)["time"]["steps"] == 7


def test_set_particle_charge(runs):
    folder = runs["charge"] / "runs" / "base"
    with h5py.File(folder / "trajectory.h5", "r") as file:
        charge = file["particles/charge"][()]
        case_attr = tomllib.loads(file.attrs["case_toml"])
    np.testing.assert_array_equal(charge, [1e-15, 3e-14])
    assert _resolved(folder)["particle"][0]["charge"] == 1e-15
    assert _resolved(folder)["particle"][1]["charge"] == 3e-14
    assert case_attr["particle"][0]["charge"] == 1e-15


def test_set_dt_auto_as_bare_word(runs):
    """`auto` is not a TOML value; it falls back to the string "auto"."""
    folder = runs["dt-auto"] / "runs" / "base"
    assert _resolved(folder)["time"]["dt"] == "auto"
    with h5py.File(folder / "trajectory.h5", "r") as file:
        steps = file["frames/step"][()]
        times = file["frames/time"][()]
    np.testing.assert_array_equal(steps, [0, 3, 6, 9, 12, 15, 18, 20])
    dt = times[1:] / steps[1:]
    assert dt[0] > 0 and dt[0] != 1e-5
    np.testing.assert_allclose(dt, dt[0], rtol=1e-14)


def test_set_name_changes_default_run_folder(runs):
    root = runs["name"]
    assert sorted(p.name for p in (root / "runs").iterdir()) == ["other"]
    assert (root / "runs" / "other" / "trajectory.h5").is_file()
    assert _resolved(root / "runs" / "other")["name"] == "other"
