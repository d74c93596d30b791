"""Checkpoints: the complete state needed to continue a run bit for bit (docs/architecture.md,
rule 5).

`checkpoint.h5` holds every array of the ParticleState, one group per stage that keeps state
between steps (`contacts`: the contact list with its history; `electrostatics`: the warm start,
the held energy and the adaptive re-solve rule's state), the step, dt and the resolved case.
It is written to a temporary file in the same folder and moved into place with os.replace, so
a reader only ever sees a complete checkpoint.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from edem_cli import __version__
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
    """Atomically write `state` and the stages' arrays to `path`."""
    temporary = path.with_name(path.name + ".tmp")
    with h5py.File(temporary, "w") as file:
        file.attrs.update(
            {
                "format": FORMAT,
                "format_version": FORMAT_VERSION,
                "edem_version": __version__,
                "step": state.step,
                "dt": dt,
                "case_toml": case_toml,
            }
        )
        group = file.create_group("state")
        for name, array in state.arrays().items():
            group.create_dataset(name, data=array)
        for stage, arrays in stages.items():
            group = file.create_group(stage)
            for name, array in arrays.items():
                group.create_dataset(name, data=array)
    with open(temporary, "rb+") as handle:
        os.fsync(handle.fileno())
    os.replace(temporary, path)


def read_checkpoint(path: Path) -> Checkpoint:
    """The checkpoint at `path`; ValueError if it is not an edem checkpoint."""
    with h5py.File(path, "r") as file:
        if file.attrs.get("format") != FORMAT:
            raise ValueError(f"{path} is not an edem checkpoint")
        if int(file.attrs["format_version"]) != FORMAT_VERSION:
            raise ValueError(
                f"{path} has checkpoint format version "
                f"{file.attrs['format_version']}; this edem reads {FORMAT_VERSION}"
            )
        arrays = {name: np.asarray(dataset[()]) for name, dataset in file["state"].items()}
        state = ParticleState(**arrays, step=int(file.attrs["step"]))
        stages = {
            stage: {name: np.asarray(dataset[()]) for name, dataset in group.items()}
            for stage, group in file.items()
            if stage != "state"
        }
        if "contacts" not in stages:
            raise ValueError(f"{path} has no contact list")
        return Checkpoint(
            state=state,
            stages=stages,
            dt=float(file.attrs["dt"]),
            case_toml=str(file.attrs["case_toml"]),
            edem_version=str(file.attrs["edem_version"]),
        )
