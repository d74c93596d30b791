"""Checkpoints: the complete state needed to continue a run bit for bit (docs/architecture.md,
rule 5).

`checkpoint.h5` holds every array of the ParticleState, one group per stage that keeps state
between steps (`contacts`: the contact list with its history; `electrostatics`: the warm start,
the held energy and the adaptive re-solve rule's state), the step, dt and the resolved case.
It is written to a temporary file in the same folder and moved into place with os.replace, so
a reader only ever sees a complete checkpoint; a write that fails removes the temporary file.
The attribute `checksum` is the SHA-256 of every dataset (path, dtype, shape and bytes, in
path order) and of the step; read_checkpoint recomputes it and checks every array's presence
and shape against the particle count, so a damaged checkpoint is refused rather than run.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from edem_cli import __version__
from edem_cli.io.atomic import write_atomically
from edem_cli.state import ParticleState

FORMAT = "edem-checkpoint"
FORMAT_VERSION = 1


@dataclass
class Checkpoint:
    state: ParticleState
    stages: dict[str, dict[str, np.ndarray]]
    """Per stage, its arrays (stepper.Stepper.stage_arrays)."""
    dt: float
    case_toml: str
    edem_version: str


def write_checkpoint(
    path: Path,
    state: ParticleState,
    stages: dict[str, dict[str, np.ndarray]],
    dt: float,
    case_toml: str,
) -> None:
    """Atomically write `state` and the stages' arrays to `path`; on any failure the
    temporary file is removed and the checkpoint already at `path` stays."""
    write_atomically(
        path, lambda temporary: _write(temporary, state, stages, dt, case_toml), durable=True
    )


def _checksum(groups: dict[str, dict[str, np.ndarray]], step: int) -> str:
    digest = hashlib.sha256(f"step {step}".encode())
    for group in sorted(groups):
        for name in sorted(groups[group]):
            array = np.ascontiguousarray(groups[group][name])
            digest.update(f"{group}/{name} {array.dtype.str} {array.shape}".encode())
            digest.update(array.tobytes())
    return digest.hexdigest()


def _write(path: Path, state, stages, dt: float, case_toml: str) -> None:
    groups = {"state": state.arrays(), **stages}
    with h5py.File(path, "w") as file:
        file.attrs.update(
            {
                "format": FORMAT,
                "format_version": FORMAT_VERSION,
                "edem_version": __version__,
                "step": state.step,
                "dt": dt,
                "case_toml": case_toml,
                "checksum": _checksum(groups, state.step),
            }
        )
        for stage, arrays in groups.items():
            group = file.create_group(stage)
            for name, array in arrays.items():
                group.create_dataset(name, data=array)


def read_checkpoint(path: Path) -> Checkpoint:
    """The checkpoint at `path`; ValueError if it is not an edem checkpoint or is damaged
    (a dataset missing or of the wrong shape, or the checksum does not match)."""
    with h5py.File(path, "r") as file:
        if file.attrs.get("format") != FORMAT:
            raise ValueError(f"{path} is not an edem checkpoint")
        if int(file.attrs["format_version"]) != FORMAT_VERSION:
            raise ValueError(
                f"{path} has checkpoint format version "
                f"{file.attrs['format_version']}; this edem reads {FORMAT_VERSION}"
            )
        groups = {
            stage: {name: np.asarray(dataset[()]) for name, dataset in group.items()}
            for stage, group in file.items()
        }
        step = int(file.attrs["step"])
        if "checksum" in file.attrs and file.attrs["checksum"] != _checksum(groups, step):
            raise ValueError("its checksum does not match its content: it is damaged")
        _check_shapes(groups)
        state = ParticleState(**groups.pop("state"), step=step)
        return Checkpoint(
            state=state,
            stages=groups,
            dt=float(file.attrs["dt"]),
            case_toml=str(file.attrs["case_toml"]),
            edem_version=str(file.attrs["edem_version"]),
        )


STATE_WIDTHS = {"quaternion": (4,), "mass": (), "charge": (), "permittivity": (),
                "material": ()}  # fmt: skip
"""Trailing shape of the ParticleState arrays that are not (N, 3)."""
CONTACT_SHAPES = {"pairs": ("P", 2), "tau1": ("P",), "tau2": ("P",), "history": ("P", None),
                  "wall_history": ("N", None, None), "reference": ("N", 3),
                  "reference_quaternion": ("N", 4), "rebuilds": ()}  # fmt: skip
"""Shapes of the contact list's arrays: P pairs, N particles, None any length."""


def _check_shapes(groups: dict[str, dict[str, np.ndarray]]) -> None:
    """ValueError naming the first array missing or of a shape that does not fit."""
    names = [f.name for f in dataclasses.fields(ParticleState) if f.name != "step"]
    state, contacts = groups.get("state", {}), groups.get("contacts")
    if contacts is None:
        raise ValueError("it has no contact list")
    for name in names:
        if name not in state:
            raise ValueError(f"state/{name} is missing")
    count = state["position"].shape[0] if state["position"].ndim else -1
    for name in names:
        want = (count, *STATE_WIDTHS.get(name, (3,)))
        if state[name].shape != want:
            raise ValueError(f"state/{name} has shape {state[name].shape}, not {want}")
    sizes = {"N": count, "P": contacts["pairs"].shape[0] if "pairs" in contacts else -1}
    for name, shape in CONTACT_SHAPES.items():
        if name == "reference_quaternion" and name not in contacts:
            continue  # written since the tightened list; ContactList.from_arrays fills it
        if name not in contacts:
            raise ValueError(f"contacts/{name} is missing")
        have = contacts[name].shape
        want = tuple(sizes.get(d, d) if isinstance(d, str) else d for d in shape)
        if len(have) != len(want) or any(w is not None and h != w for h, w in zip(have, want)):
            raise ValueError(f"contacts/{name} has shape {have}, which does not fit {shape}")
