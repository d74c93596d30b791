"""Helpers for the command-line tests: build small case files as TOML text, run the real CLI
in a subprocess (`python -m edem_cli ...`, as a user would), and read its output files.

Every case is tiny (1-5 particles, tens to a few hundred steps), so that each run costs
little more than the interpreter start-up.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

TIMEOUT = 600
"""Seconds any single CLI call may take before the test fails: a guard against a hang. The
first calls of a suite on a new install compile the numba kernels (minutes on a slow, busy
machine, with both test processes compiling at once)."""

OMIT = None
"""Pass a key as None to leave it out of the generated table."""

GLASS = {
    "name": "glass",
    "density": 2500.0,
    "youngs_modulus": 1e7,
    "poisson_ratio": 0.25,
    "permittivity": 5.0,
}
STEEL = {
    "name": "steel",
    "density": 7800.0,
    "youngs_modulus": 2e8,
    "poisson_ratio": 0.3,
    "permittivity": 1.0,
}


# --------------------------------------------------------------------------- case text


def toml_value(value: Any) -> str:
    """`value` as a TOML literal; floats keep full precision (repr), so nan and inf come out
    as the TOML words `nan`, `inf`, `-inf`."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"no TOML literal for {value!r}")


def _lines(keys: dict) -> str:
    return "".join(
        f"{key} = {toml_value(value)}\n" for key, value in keys.items() if value is not OMIT
    )


def table(header: str, **keys) -> str:
    """`[header]` followed by `key = value` lines (keys given as None are left out)."""
    return f"\n[{header}]\n" + _lines(keys)


def array_entry(header: str, **keys) -> str:
    """`[[header]]` followed by `key = value` lines (keys given as None are left out)."""
    return f"\n[[{header}]]\n" + _lines(keys)


def material(**keys) -> str:
    """A [[material]] entry: glass unless overridden."""
    return array_entry("material", **{**GLASS, **keys})


def particle(**keys) -> str:
    """A [[particle]] entry: a glass tri-axial ellipsoid at the origin unless overridden."""
    defaults = {
        "material": "glass",
        "semi_axes": [1.5e-3, 1.0e-3, 0.5e-3],
        "position": [0.0, 0.0, 0.0],
    }
    return array_entry("particle", **{**defaults, **keys})


def case_text(
    *,
    name: str | None = "case",
    dt: Any = 1e-5,
    steps: Any = 10,
    duration: Any = OMIT,
    output_every: Any = 5,
    checkpoint_every: Any = OMIT,
    gravity: Sequence[float] | None = None,
    materials: Iterable[str] | None = None,
    particles: Iterable[str] | None = None,
    extra: str = "",
) -> str:
    """A complete small case file. `materials` and `particles` are lists of entries made
    with material()/particle() (one glass material and one particle by default); `extra`
    is appended verbatim (more tables, walls, populations...)."""
    head = "" if name is None else f"name = {toml_value(name)}\n"
    text = head
    if gravity is not None:
        text += table("field", gravity=list(gravity))
    text += table(
        "time",
        dt=dt,
        steps=steps,
        duration=duration,
        output_every=output_every,
        checkpoint_every=checkpoint_every,
    )
    text += "".join(materials if materials is not None else [material()])
    text += "".join(particles if particles is not None else [particle()])
    return text + extra


def replace_once(text: str, old: str, new: str) -> str:
    """`text` with the single occurrence of `old` replaced (fails loudly otherwise)."""
    assert text.count(old) == 1, f"{old!r} occurs {text.count(old)} times in the case"
    return text.replace(old, new)


def tumbling_case(
    name: str = "tumble",
    steps: int = 600,
    output_every: int = 7,
    checkpoint_every: int = 45,
    dt: float = 2e-5,
) -> str:
    """Three asymmetric ellipsoids spinning about non-principal axes, falling under gravity:
    every component of position, velocity, quaternion and angular velocity changes each
    step, so any difference between two runs shows up in the frames."""
    return case_text(
        name=name,
        dt=dt,
        steps=steps,
        output_every=output_every,
        checkpoint_every=checkpoint_every,
        gravity=[0.3, -0.2, -9.81],
        particles=[
            particle(
                semi_axes=[1.5e-3, 1.0e-3, 0.5e-3],
                position=[0.0, 0.0, 0.0],
                velocity=[0.05, 0.0, 0.2],
                angular_velocity=[30.0, 1.0, 0.5],
            ),
            particle(
                semi_axes=[2.0e-3, 0.5e-3, 0.7e-3],
                position=[0.01, 0.0, 0.0],
                euler=[0.3, 1.1, -0.7],
                angular_velocity=[0.0, 5.0, 40.0],
                charge=1e-13,
            ),
            particle(
                semi_axes=[1.2e-3, 0.9e-3, 0.6e-3],
                position=[0.02, 0.0, 0.0],
                orientation=[0.1, -0.2, 0.3826834, 0.9238795],
                velocity=[0.0, 0.1, 0.0],
                angular_velocity=[-12.0, 25.0, 7.0],
            ),
        ],
    )


def colliding_case(
    name: str = "collide", steps: int = 550, output_every: int = 23, checkpoint_every: int = 110
) -> str:
    """Two spinning tri-axial ellipsoids in an oblique, frictional collision above a floor:
    with dt = 1.5 us they touch from about step 230 to 325, so a resume at step 275 restarts
    in the middle of a contact (tangential spring history included)."""
    return case_text(
        name=name,
        dt=1.5e-6,
        steps=steps,
        output_every=output_every,
        checkpoint_every=checkpoint_every,
        gravity=[0.0, 0.0, -9.81],
        extra=table("contact", restitution=0.5, friction=0.3)
        + array_entry("wall", point=[0.0, 0.0, -0.75e-3], normal=[0.0, 0.0, 1.0], material="glass"),
        particles=[
            particle(
                semi_axes=[1.0e-3, 0.6e-3, 0.4e-3],
                position=[-1.05e-3, 0.0, 0.1e-3],
                velocity=[0.5, 0.05, 0.0],
                angular_velocity=[20.0, -10.0, 30.0],
                euler=[0.1, 0.2, 0.3],
            ),
            particle(
                semi_axes=[0.9e-3, 0.7e-3, 0.5e-3],
                position=[1.05e-3, 0.0, -0.1e-3],
                velocity=[-0.5, -0.05, 0.0],
                angular_velocity=[-15.0, 25.0, 5.0],
            ),
        ],
    )


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


# The contract case (tests of the trajectory file and of `edem check`/`edem info`).

CONTRACT_DT = 1e-5
CONTRACT_STEPS = 10
CONTRACT_OUTPUT_EVERY = 3
CONTRACT_PARTICLES = [
    # (material, density, permittivity, keys of the [[particle]] entry)
    (
        "glass",
        2500.0,
        5.0,
        {
            "semi_axes": [1.5e-3, 1.0e-3, 0.5e-3],
            "position": [0.0, 0.0, 0.0],
            "velocity": [0.05, 0.0, 0.2],
            "angular_velocity": [30.0, 1.0, 0.5],
        },
    ),
    (
        "steel",
        7800.0,
        1.0,
        {
            "semi_axes": [2.0e-3, 0.5e-3, 0.7e-3],
            "position": [0.01, 0.0, 0.0],
            "euler": [0.3, 1.1, -0.7],
            "angular_velocity": [0.0, 5.0, 40.0],
            "charge": 1e-13,
        },
    ),
    (
        "glass",
        2500.0,
        5.0,
        {
            "semi_axes": [1.2e-3, 0.9e-3, 0.6e-3],
            "position": [0.02, 0.0, 0.0],
            "orientation": [0.0, 0.0, 1.0, 1.0],
            "velocity": [0.0, 0.1, 0.0],
            "angular_velocity": [-12.0, 25.0, 7.0],
            "charge": -2e-14,
        },
    ),
]


def contract_case(name: str, steps: int) -> str:
    """Three ellipsoids of two materials, one default orientation, one by Euler angles, one
    by an unnormalised quaternion, under gravity."""
    return case_text(
        name=name,
        dt=CONTRACT_DT,
        steps=steps,
        output_every=CONTRACT_OUTPUT_EVERY,
        gravity=[0.0, 0.0, -9.81],
        materials=[material(), material(**STEEL)],
        particles=[particle(material=mat, **keys) for mat, _, _, keys in CONTRACT_PARTICLES],
    )


# --------------------------------------------------------------------------- running


def edem_command(*args: str | os.PathLike) -> list[str]:
    return [sys.executable, "-m", "edem_cli", *map(str, args)]


def start_edem(cwd: Path, *args: str | os.PathLike) -> subprocess.Popen:
    """Start `edem ARGS...` in `cwd` without waiting (stdout/stderr piped, as text)."""
    return subprocess.Popen(
        edem_command(*args), cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def run_edem(
    cwd: Path, *args: str | os.PathLike, timeout: float = TIMEOUT
) -> subprocess.CompletedProcess:
    """Run `edem ARGS...` in `cwd` like a user at a shell (stdout/stderr captured)."""
    return subprocess.run(
        edem_command(*args), cwd=cwd, capture_output=True, text=True, timeout=timeout
    )


def run_many(calls: Sequence[tuple[Path, Sequence[str]]]) -> list[subprocess.CompletedProcess]:
    """Run independent `edem` calls concurrently (one per core); results in call order."""
    workers = max(2, os.cpu_count() or 2)
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(run_edem, cwd, *args) for cwd, args in calls]
        return [f.result() for f in futures]


@dataclass
class Scenario:
    """One CLI call on a private copy of a working folder: `prepare(work)` alters the copy
    first (delete a file, add one...), then `edem ARGS` runs in it."""

    args: tuple[str, ...]
    prepare: Callable[[Path], None] | None = None


@dataclass
class Outcome:
    result: subprocess.CompletedProcess
    work: Path
    before: dict
    """snapshot(work) just before the call."""


def run_scenarios(scenarios: dict[str, Scenario], source: Path, root: Path) -> dict[str, Outcome]:
    """Copy `source` to root/<name> for every scenario, prepare it, and run all the calls
    concurrently."""
    works, befores = {}, {}
    for name, scenario in scenarios.items():
        work = root / name
        shutil.copytree(source, work)
        if scenario.prepare is not None:
            scenario.prepare(work)
        works[name], befores[name] = work, snapshot(work)
    results = run_many([(works[name], list(s.args)) for name, s in scenarios.items()])
    return {
        name: Outcome(result, works[name], befores[name])
        for name, result in zip(scenarios, results)
    }


def describe(result: subprocess.CompletedProcess) -> str:
    """For assertion messages."""
    return (
        f"exit {result.returncode}\n--- stdout ---\n{result.stdout}\n"
        f"--- stderr ---\n{result.stderr}"
    )


def assert_ok(result: subprocess.CompletedProcess) -> None:
    assert result.returncode == 0, describe(result)
    assert "Traceback" not in result.stderr, describe(result)


def assert_bad_input(result: subprocess.CompletedProcess, *fragments: str) -> None:
    """Exit 2, one clean paragraph on stderr that contains every fragment, no traceback."""
    assert result.returncode == 2, describe(result)
    err = result.stderr
    assert "Traceback" not in err, describe(result)
    assert err.strip(), "no message on stderr"
    assert "\n\n" not in err.strip(), f"message is not one paragraph:\n{err}"
    assert any(line.startswith("error:") for line in err.splitlines()), (
        f"no line starts with 'error:':\n{err}"
    )
    for fragment in fragments:
        assert fragment in err, f"{fragment!r} not in the message:\n{err}"


def wait_for(predicate, timeout: float, what: str, poll: float = 0.02) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(poll)


# --------------------------------------------------------------------------- files


def tree(root: Path) -> dict[str, bytes | None]:
    """Every path under `root` (relative, '/'-separated) -> file bytes (None for folders)."""
    out: dict[str, bytes | None] = {}
    for path in sorted(root.rglob("*")):
        key = path.relative_to(root).as_posix()
        out[key] = None if path.is_dir() else path.read_bytes()
    return out


def snapshot(root: Path) -> dict[str, tuple[bytes, int] | None]:
    """Every path under `root` -> (file bytes, mtime in ns), None for folders: equal
    snapshots mean nothing was created, deleted, rewritten or touched. A run folder's lock
    file is left out: every `edem run` on the folder takes the lock and writes its pid into
    it before it reads the folder (a refused --resume too); it is not output."""
    out: dict[str, tuple[bytes, int] | None] = {}
    for path in sorted(root.rglob("*")):
        if path.name == "edem.lock":
            continue
        key = path.relative_to(root).as_posix()
        out[key] = None if path.is_dir() else (path.read_bytes(), path.stat().st_mtime_ns)
    return out


def assert_unchanged(before: dict, after: dict, what: str = "files") -> None:
    """Two snapshot()/tree() results are equal; otherwise name the paths that differ."""
    changed = sorted(key for key in set(before) | set(after) if before.get(key) != after.get(key))
    assert not changed, f"{what} created, deleted or modified: {changed}"


def h5_datasets(path: Path, group: str = "/") -> dict[str, np.ndarray]:
    """Every dataset under `group` of an HDF5 file, by full name, read into memory."""
    found: dict[str, np.ndarray] = {}
    with h5py.File(path, "r") as file:

        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                found[f"{group.strip('/')}/{name}".strip("/")] = obj[()]

        file[group].visititems(visit)
    return found


def exactly_equal(a: np.ndarray, b: np.ndarray) -> bool:
    """Same shape, dtype and values (NaN equal to NaN, e.g. unset reference positions)."""
    a, b = np.asarray(a), np.asarray(b)
    return (
        a.shape == b.shape
        and a.dtype == b.dtype
        and np.array_equal(a, b, equal_nan=a.dtype.kind in "fc")
    )


def h5_attrs(path: Path, group: str = "/") -> dict[str, Any]:
    with h5py.File(path, "r") as file:
        return dict(file[group].attrs)


def checkpoint_step(path: Path) -> int:
    with h5py.File(path, "r") as file:
        return int(file.attrs["step"])


def ellipsoid_mass(semi_axes: Sequence[float], density: float) -> float:
    a, b, c = semi_axes
    return 4.0 / 3.0 * math.pi * a * b * c * density


def assert_runs_identical(straight, resumed) -> None:
    """Every frames/ and particles/ dataset and every checkpoint dataset of two run folders
    are exactly equal (np.array_equal, not allclose)."""
    for group in ("frames", "particles"):
        a = h5_datasets(straight / "trajectory.h5", group)
        b = h5_datasets(resumed / "trajectory.h5", group)
        assert sorted(a) == sorted(b), group
        for name in a:
            assert exactly_equal(a[name], b[name]), (
                f"{name} differs: max |diff| {np.max(np.abs(a[name] - b[name]))}"
            )
    energies = [
        name
        for name in h5_datasets(straight / "trajectory.h5", "frames")
        if name.startswith("frames/energy/")
    ]
    assert len(energies) >= 4
    a = h5_datasets(straight / "checkpoint.h5")
    b = h5_datasets(resumed / "checkpoint.h5")
    assert sorted(a) == sorted(b)
    assert any(name.startswith("state/") for name in a)
    for name in a:
        assert exactly_equal(a[name], b[name]), f"checkpoint {name} differs"
    with (
        h5py.File(straight / "checkpoint.h5", "r") as fa,
        h5py.File(resumed / "checkpoint.h5", "r") as fb,
    ):
        assert int(fa.attrs["step"]) == int(fb.attrs["step"])
        assert fa.attrs["dt"] == fb.attrs["dt"]
