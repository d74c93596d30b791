"""The trajectory file `trajectory.h5` (docs/architecture.md, section 6).

Layout (SI units, float64): root attributes format, format_version, edem_version, case_toml,
dt; particles/{semi_axes, mass, inertia, charge, permittivity, material}; frames/step (T,),
frames/time (T,), frames/{position, velocity, angular_velocity, force_contact, force_electric,
torque_contact, torque_electric} (T, N, 3), frames/quaternion (T, N, 4) and
frames/energy/<name> (T,). Frames grow along T as the run proceeds.

With `[electrostatics] write_surface_charge`, also surface/mesh_<k>/{vertices (V, 3), triangles
(T_k, 3)}: each distinct shape's mesh in the particle frame, normalised to a smallest semi-axis
of 1; surface/{particle, mesh, scale, patch_start}: for each meshed particle its index, its mesh
k, the scale (m) to multiply the vertices by, and where its patches start in
frames/surface_charge (T, C), the total (free + induced) charge density of every patch, C/m^2.
A patch's position is R(q)^T scale vertex + x_c (docs/physics.md section 1).

With `[output] contacts`, also frames/contacts/{start, count} (T,): frame t's contacts are
rows start[t] .. start[t] + count[t] - 1 of frames/contacts/{particles (K, 2) int64,
wall (K,) int64, point (K, 3), normal (K, 3), overlap (K,), force_normal (K,),
force_tangential (K, 3), sliding (K,) bool}, the records of stages/contact_records.py.
"""

from __future__ import annotations

import errno
from pathlib import Path

import h5py
import numpy as np

from edem_cli import __version__
from edem_cli.io.writers import kept_on_resume
from edem_cli.state import ParticleState

FORMAT = "edem-trajectory"
FORMAT_VERSION = 1
ENERGY_NAMES = (
    "kinetic_translational",
    "kinetic_rotational",
    "elastic",
    "electrostatic",
    "gravitational",
)
STATIC_FIELDS = ("semi_axes", "mass", "inertia", "charge", "permittivity", "material")
VECTOR_FIELDS = (
    "position",
    "velocity",
    "angular_velocity",
    "force_contact",
    "force_electric",
    "torque_contact",
    "torque_electric",
)
CONTACT_FIELDS = {
    "particles": ((2,), np.int64),
    "wall": ((), np.int64),
    "point": ((3,), np.float64),
    "normal": ((3,), np.float64),
    "overlap": ((), np.float64),
    "force_normal": ((), np.float64),
    "force_tangential": ((3,), np.float64),
    "sliding": ((), np.bool_),
}
"""The record datasets of frames/contacts (the arrays of stages.contact_records.
ContactRecords): trailing shape and type of each."""
CONTACT_CHUNK = 4096
"""Rows per HDF5 chunk of the frames/contacts record datasets."""


def _frame_values(state: ParticleState) -> dict[str, np.ndarray]:
    values = {name: getattr(state, name) for name in VECTOR_FIELDS if name != "angular_velocity"}
    values["angular_velocity"] = state.angular_velocity_inertial()
    values["quaternion"] = state.quaternion
    return values


def _open(path: Path, mode: str) -> h5py.File:
    """h5py.File(path, mode); a file that another program holds open (HDF5 locks files
    against writers) is an OSError that says so and names the file."""
    try:
        return h5py.File(path, mode)
    except OSError as exc:
        if "unable to lock file" not in str(exc):
            raise
        raise OSError(
            errno.EAGAIN,
            "the trajectory is open in another program (HDF5 locks it against writers); "
            "close it there",
            str(path),
        ) from None


def per_frame_datasets(file: h5py.File):
    """The datasets of an open trajectory with one entry per frame (along axis 0)."""
    frames = file["frames"]
    yield frames["step"]
    yield frames["time"]
    yield frames["quaternion"]
    for name in VECTOR_FIELDS:
        yield frames[name]
    for name in ENERGY_NAMES:
        yield frames["energy"][name]
    if "surface_charge" in frames:
        yield frames["surface_charge"]
    if "contacts" in frames:
        yield frames["contacts"]["start"]
        yield frames["contacts"]["count"]


class TrajectoryWriter:
    """Appends frames to an open trajectory file."""

    def __init__(self, file: h5py.File):
        self.file = file
        self.frames = file["frames"]

    @classmethod
    def create(
        cls,
        path: Path,
        state: ParticleState,
        dt: float,
        case_toml: str,
        surface: dict[str, np.ndarray] | None = None,
        contacts: bool = False,
    ) -> TrajectoryWriter:
        """A new, empty trajectory for the particles of `state`; `surface` (see the module
        docstring) adds the surface-charge datasets, `contacts` the contact records."""
        file = _open(path, "w")
        file.attrs.update(
            {
                "format": FORMAT,
                "format_version": FORMAT_VERSION,
                "edem_version": __version__,
                "case_toml": case_toml,
                "dt": dt,
            }
        )
        particles = file.create_group("particles")
        for name in STATIC_FIELDS:
            particles.create_dataset(name, data=getattr(state, name))
        frames = file.create_group("frames")
        n = state.count
        for name, dtype in (("step", np.int64), ("time", np.float64)):
            frames.create_dataset(name, shape=(0,), maxshape=(None,), dtype=dtype, chunks=(256,))
        for name in VECTOR_FIELDS:
            frames.create_dataset(
                name, shape=(0, n, 3), maxshape=(None, n, 3), dtype=np.float64, chunks=(1, n, 3)
            )
        frames.create_dataset(
            "quaternion", shape=(0, n, 4), maxshape=(None, n, 4), dtype=np.float64, chunks=(1, n, 4)
        )
        energy = frames.create_group("energy")
        for name in ENERGY_NAMES:
            energy.create_dataset(
                name, shape=(0,), maxshape=(None,), dtype=np.float64, chunks=(256,)
            )
        if surface is not None:
            group = file.create_group("surface")
            for name, value in surface.items():
                group.create_dataset(name, data=value)
            count = int(surface["patch_start"][-1])
            frames.create_dataset(
                "surface_charge",
                shape=(0, count),
                maxshape=(None, count),
                dtype=np.float64,
                chunks=(1, max(count, 1)),
            )
        if contacts:
            group = frames.create_group("contacts")
            for name in ("start", "count"):
                group.create_dataset(
                    name, shape=(0,), maxshape=(None,), dtype=np.int64, chunks=(256,)
                )
            for name, (width, dtype) in CONTACT_FIELDS.items():
                group.create_dataset(
                    name,
                    shape=(0, *width),
                    maxshape=(None, *width),
                    dtype=dtype,
                    chunks=(CONTACT_CHUNK, *width),
                )
        return cls(file)

    @classmethod
    def reopen(
        cls, path: Path, keep_through_step: int, output_every: int, case_toml: str
    ) -> TrajectoryWriter:
        """Reopen for a resumed run: keep frames up to `keep_through_step`, except an
        off-cadence final frame at that step (an uninterrupted run would not have it)."""
        file = _open(path, "r+")
        steps = file["frames/step"][:]
        keep = kept_on_resume(steps, keep_through_step, output_every)
        count = int(np.count_nonzero(keep))
        if count and not keep[:count].all():
            file.close()
            raise ValueError(f"{path}: frame steps are not increasing; cannot resume it")
        writer = cls(file)
        writer._resize(count)
        if "contacts" in writer.frames:
            group = writer.frames["contacts"]
            rows = int(group["start"][count - 1] + group["count"][count - 1]) if count else 0
            writer._resize_contacts(rows)
        file.attrs["case_toml"] = case_toml
        return writer

    def _resize(self, count: int) -> None:
        for dataset in self._datasets():
            dataset.resize(count, axis=0)

    def _resize_contacts(self, rows: int) -> None:
        for name in CONTACT_FIELDS:
            self.frames["contacts"][name].resize(rows, axis=0)

    def _datasets(self):
        return per_frame_datasets(self.file)

    @property
    def frame_count(self) -> int:
        return self.frames["step"].shape[0]

    @property
    def last_step(self) -> int | None:
        return int(self.frames["step"][-1]) if self.frame_count else None

    def append(
        self,
        state: ParticleState,
        time: float,
        energies: dict[str, float],
        surface_charge: np.ndarray | None = None,
        contacts=None,
    ) -> None:
        """Write the current state as the next frame (with its ContactRecords, if the file
        has frames/contacts)."""
        t = self.frame_count
        self._resize(t + 1)
        self.frames["step"][t] = state.step
        self.frames["time"][t] = time
        for name, value in _frame_values(state).items():
            self.frames[name][t] = value
        for name in ENERGY_NAMES:
            self.frames["energy"][name][t] = energies[name]
        if surface_charge is not None and "surface_charge" in self.frames:
            self.frames["surface_charge"][t] = surface_charge
        if contacts is not None and "contacts" in self.frames:
            group = self.frames["contacts"]
            first = group["wall"].shape[0]  # the records of the frames before
            self._resize_contacts(first + contacts.count)
            if contacts.count:
                for name in CONTACT_FIELDS:
                    group[name][first:] = getattr(contacts, name)
            group["start"][t] = first
            group["count"][t] = contacts.count

    def flush(self) -> None:
        self.file.flush()

    def close(self) -> None:
        self.file.close()
