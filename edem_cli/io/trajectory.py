"""The trajectory file `trajectory.h5` (docs/architecture.md, section 6).

Layout (SI units, float64): root attributes format, format_version, edem_version, case_toml,
dt; particles/{semi_axes, mass, inertia, charge, permittivity, material}; frames/step (T,),
frames/time (T,), frames/{position, velocity, angular_velocity, force_contact, force_electric,
torque_contact, torque_electric} (T, N, 3), frames/quaternion (T, N, 4), frames/shape
(T, N, 3, 3) and frames/energy/<name> (T,). Frames grow along T as the run proceeds.
frames/shape is each particle's shape tensor R(q)^T diag(a, b, c) R(q), m: its eigenvectors
are the body axes in the inertial frame and its eigenvalues the semi-axes, which is what
ParaView's Tensor Glyph filter needs to draw the particle as its ellipsoid (io/xdmf.py).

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

Reading a running run: the file is written in HDF5's single-writer/multiple-reader (SWMR)
mode, in the file format of HDF5 1.10, so that readers opening it with `swmr=True` (h5py) see
a consistent file while frames are added. A frame is complete once its frames/step entry is
written: the other datasets of the frame are flushed before it, and an entry not yet written
reads as -1 (the dataset's fill value). readable_frames() counts the complete frames, and
open_for_reading() opens a trajectory in whatever state it is: running, finished, or left by
a killed run (which HDF5 opens only for SWMR reading until the run is resumed).
"""

from __future__ import annotations

import contextlib
import errno
import time as clock
from pathlib import Path

import h5py
import numpy as np

from edem_cli import __version__
from edem_cli.io.atomic import write_atomically
from edem_cli.io.writers import kept_on_resume
from edem_cli.kernels.quaternion import rotation_matrices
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
LIBVER = ("v110", "v110")
"""HDF5 file format of the trajectory: that of HDF5 1.10, the oldest with SWMR (ParaView,
MATLAB and older h5py builds read it)."""
UNFINISHED_STEP = -1
"""frames/step's fill value: the entry of a frame that is not complete yet."""
UNCLOSED = "file consistency flags"
"""What HDF5 says of a file whose writer was killed (it opens only for SWMR reading)."""
READ_ATTEMPTS = 20
"""Attempts of open_for_reading while a starting run still holds the file locked."""


def shape_tensors(quaternion: np.ndarray, semi_axes: np.ndarray) -> np.ndarray:
    """S = R(q)^T diag(a, b, c) R(q) per particle, (N, 3, 3), m (R maps inertial to body
    coordinates, docs/physics.md section 1)."""
    rotation = rotation_matrices(np.ascontiguousarray(quaternion))
    return np.einsum("nki,nk,nkj->nij", rotation, semi_axes, rotation)


def _frame_values(state: ParticleState) -> dict[str, np.ndarray]:
    values = {name: getattr(state, name) for name in VECTOR_FIELDS if name != "angular_velocity"}
    values["angular_velocity"] = state.angular_velocity_inertial()
    values["quaternion"] = state.quaternion
    values["shape"] = shape_tensors(state.quaternion, state.semi_axes)
    return values


def _open(path: Path, mode: str) -> h5py.File:
    """h5py.File(path, mode) for writing, in the LIBVER format; a file that another program
    holds open (HDF5 locks files against writers) is an OSError that says so and names the
    file."""
    try:
        return h5py.File(path, mode, libver=LIBVER)
    except OSError as exc:
        if "unable to lock file" not in str(exc):
            raise
        raise OSError(
            errno.EAGAIN,
            "the trajectory is open in another program (HDF5 locks it against writers); "
            "close it there",
            str(path),
        ) from None


def open_for_reading(path: Path) -> h5py.File:
    """The trajectory opened read-only in SWMR mode: consistent while a run appends to it,
    and readable after a kill. A run that is creating the file holds it locked for a moment:
    retried for about a second, then the OSError is raised."""
    for attempt in range(READ_ATTEMPTS):
        try:
            return h5py.File(path, "r", swmr=True)
        except OSError as exc:
            if "unable to lock file" not in str(exc) or attempt == READ_ATTEMPTS - 1:
                raise
            clock.sleep(0.05)
    raise AssertionError("unreachable")


def readable_frames(file: h5py.File) -> int:
    """The complete frames of an open trajectory: the longest run of frames from the first
    whose steps increase (an unfinished frame's step is UNFINISHED_STEP) and that every
    per-frame dataset holds."""
    steps = file["frames/step"][()]
    valid = steps >= 0
    if len(steps) > 1:
        valid[1:] &= steps[1:] > steps[:-1]
    complete = int(np.argmin(valid)) if not valid.all() else len(steps)
    return min([complete] + [dataset.shape[0] for dataset in per_frame_datasets(file)])


def _rewrite_unclosed(path: Path) -> None:
    """Copy a trajectory left open by a killed run into a new file in its place: HDF5 opens
    the original only for SWMR reading. The copy is written beside it and moved over it
    atomically; on failure the original stays."""

    def copy(temporary: Path) -> None:
        with (
            h5py.File(path, "r", swmr=True) as source,
            h5py.File(temporary, "w", libver=LIBVER) as target,
        ):
            target.attrs.update(source.attrs)
            for name in source:
                source.copy(source[name], target, name=name)

    write_atomically(path, copy, durable=True)


def per_frame_datasets(file: h5py.File):
    """The datasets of an open trajectory with one entry per frame (along axis 0)."""
    frames = file["frames"]
    yield frames["step"]
    yield frames["time"]
    yield frames["quaternion"]
    if "shape" in frames:  # not in trajectories of edem before it wrote shapes
        yield frames["shape"]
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
        # Looked up once: an h5py path lookup costs about as much as writing a small frame.
        self.per_frame = list(per_frame_datasets(file))
        self.datasets = {dataset.name.removeprefix("/frames/"): dataset
                         for dataset in self.per_frame}  # fmt: skip
        group = self.frames.get("contacts")
        self.records = {} if group is None else {name: group[name] for name in CONTACT_FIELDS}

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
        frames.create_dataset(
            "step",
            shape=(0,),
            maxshape=(None,),
            dtype=np.int64,
            chunks=(256,),
            fillvalue=UNFINISHED_STEP,
        )
        frames.create_dataset("time", shape=(0,), maxshape=(None,), dtype=np.float64, chunks=(256,))
        for name in VECTOR_FIELDS:
            frames.create_dataset(
                name, shape=(0, n, 3), maxshape=(None, n, 3), dtype=np.float64, chunks=(1, n, 3)
            )
        frames.create_dataset(
            "quaternion", shape=(0, n, 4), maxshape=(None, n, 4), dtype=np.float64, chunks=(1, n, 4)
        )
        frames.create_dataset(
            "shape",
            shape=(0, n, 3, 3),
            maxshape=(None, n, 3, 3),
            dtype=np.float64,
            chunks=(1, n, 3, 3),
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
        file.swmr_mode = True  # readers may open it from here on; no new objects after this
        return cls(file)

    @classmethod
    def reopen(
        cls, path: Path, keep_through_step: int, output_every: int, case_toml: str
    ) -> TrajectoryWriter:
        """Reopen for a resumed run: keep frames up to `keep_through_step`, except an
        off-cadence final frame at that step (an uninterrupted run would not have it)."""
        try:
            file = _open(path, "r+")
        except OSError as exc:
            if UNCLOSED not in str(exc):
                raise
            _rewrite_unclosed(path)
            file = _open(path, "r+")
        steps = file["frames/step"][: readable_frames(file)]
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
        # A trajectory written before edem used SWMR has HDF5's oldest format: no SWMR.
        with contextlib.suppress(RuntimeError):
            file.swmr_mode = True
        return writer

    def _resize(self, count: int) -> None:
        for dataset in self.per_frame:
            dataset.resize(count, axis=0)

    def _resize_contacts(self, rows: int) -> None:
        for dataset in self.records.values():
            dataset.resize(rows, axis=0)

    @property
    def frame_count(self) -> int:
        return self.datasets["step"].shape[0]

    @property
    def last_step(self) -> int | None:
        return int(self.datasets["step"][-1]) if self.frame_count else None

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
        datasets = self.datasets
        datasets["time"][t] = time
        for name, value in _frame_values(state).items():
            if name in datasets:
                datasets[name][t] = value
        for name in ENERGY_NAMES:
            datasets[f"energy/{name}"][t] = energies[name]
        if surface_charge is not None and "surface_charge" in datasets:
            datasets["surface_charge"][t] = surface_charge
        if contacts is not None and self.records:
            first = self.records["wall"].shape[0]  # the records of the frames before
            self._resize_contacts(first + contacts.count)
            if contacts.count:
                for name, dataset in self.records.items():
                    dataset[first:] = getattr(contacts, name)
            datasets["contacts/start"][t] = first
            datasets["contacts/count"][t] = contacts.count
        # The frame is complete, for a reader, once its step is written (module docstring).
        self.file.flush()
        datasets["step"][t] = state.step

    def flush(self) -> None:
        self.file.flush()

    def close(self) -> None:
        self.file.close()
