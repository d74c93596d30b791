"""`trajectory.xdmf`: the description of trajectory.h5 that ParaView (and VisIt) read.

XDMF 3 is XML that points into HDF5 files: it copies no data. The file holds a temporal
collection with one grid per complete frame: the particles as points (a Polyvertex topology
on frames/position), their per-frame vectors (velocity, angular velocity, forces, torques),
the quaternion, and the shape tensor frames/shape as a Tensor attribute, with the static
particle data (semi-axes, mass, charge, permittivity, material) on every frame. Each frame is
an HDF5 hyperslab: frame t of a (T, N, ...) dataset.

To see the particles as ellipsoids in ParaView: open trajectory.xdmf (reader "Xdmf3 Reader
S"), apply the Tensor Glyph filter with tensors "shape", "Extract Eigenvalues" on and a
Sphere glyph of radius 1: each glyph is scaled by the semi-axes along the body axes. A
trajectory written before frames/shape existed gets the tensors from `edem export`, which
writes them to trajectory_shape.h5 beside it (computed from the quaternions).

With `[electrostatics] write_surface_charge`, a second collection holds the surface meshes:
each frame a triangle mesh of every meshed body (written to trajectory_surface.h5 by
`edem export`, vertices placed and rotated at that frame) with the charge density per
triangle.
"""

from __future__ import annotations

import os
from pathlib import Path
from xml.sax.saxutils import quoteattr

import h5py
import numpy as np

from edem_cli.io.atomic import write_atomically
from edem_cli.io.trajectory import VECTOR_FIELDS, readable_frames, shape_tensors
from edem_cli.kernels.quaternion import rotation_matrices

SHAPE_FILE = "trajectory_shape.h5"
"""Shape tensors computed by `edem export` for a trajectory that has no frames/shape."""
SURFACE_FILE = "trajectory_surface.h5"
"""Placed surface meshes, written by `edem export` for a trajectory with surface charge."""
STATIC_ATTRIBUTES = {
    "semi_axes": "Vector",
    "mass": "Scalar",
    "charge": "Scalar",
    "permittivity": "Scalar",
    "material": "Scalar",
}
"""particles/* datasets shown on every frame, and their XDMF attribute types."""


def _number_type(dataset: h5py.Dataset) -> str:
    kind = dataset.dtype.kind
    name = {"f": "Float", "i": "Int", "u": "UInt", "b": "UChar"}[kind]
    return f'NumberType="{name}" Precision="{dataset.dtype.itemsize}"'


def _dims(shape) -> str:
    return " ".join(str(int(n)) for n in shape)


def _whole(file_name: str, dataset: h5py.Dataset) -> str:
    """A DataItem of a whole dataset."""
    return (
        f'<DataItem Dimensions="{_dims(dataset.shape)}" {_number_type(dataset)} '
        f'Format="HDF">{file_name}:{dataset.name}</DataItem>'
    )


def _frame(file_name: str, dataset: h5py.Dataset) -> str:
    """A DataItem of frame {t} of a (T, ...) dataset, a hyperslab of one entry along T: a
    template for str.format(t=...), since each frame's grid differs only in t and time."""
    shape = dataset.shape
    rank = len(shape)
    start = " ".join(["{t}"] + ["0"] * (rank - 1))
    stride = _dims([1] * rank)
    count = _dims([1, *shape[1:]])
    return (
        f'<DataItem ItemType="HyperSlab" Dimensions="{_dims(shape[1:])}" Type="HyperSlab">'
        f'<DataItem Dimensions="3 {rank}" Format="XML">{start} {stride} {count}</DataItem>'
        f"{_whole(file_name, dataset)}</DataItem>"
    )


def _attribute(name: str, kind: str, item: str, center: str = "Node") -> str:
    return (
        f'<Attribute Name={quoteattr(name)} AttributeType="{kind}" Center="{center}">'
        f"{item}</Attribute>"
    )


def _particle_grids(file: h5py.File, name: str, shape_source, frames: int) -> list[str]:
    """One Uniform grid per frame: the particles as points with their attributes."""
    group = file["frames"]
    count = file["particles/mass"].shape[0]
    statics = [
        _attribute(key, kind, _whole(name, file[f"particles/{key}"]))
        for key, kind in STATIC_ATTRIBUTES.items()
    ]
    shape_name, shape_dataset = shape_source
    vectors = [
        _attribute(key, "Vector", _frame(name, group[key]))
        for key in VECTOR_FIELDS
        if key != "position"
    ]
    template = (
        '<Grid Name="frame {t}" GridType="Uniform"><Time Value="{time}"/>'
        f'<Topology TopologyType="Polyvertex" NumberOfElements="{count}" NodesPerElement="1"/>'
        f'<Geometry GeometryType="XYZ">{_frame(name, group["position"])}</Geometry>'
        + "".join(vectors)
        + _attribute("quaternion", "Matrix", _frame(name, group["quaternion"]))
        + _attribute("shape", "Tensor", _frame(shape_name, shape_dataset))
        + "".join(statics).replace("{", "{{").replace("}", "}}")
        + "</Grid>"
    )
    times = group["time"][:frames]
    return [template.format(t=t, time=repr(float(times[t]))) for t in range(frames)]


def _surface_grids(
    file: h5py.File, surface_file: h5py.File, name: str, surface_name: str, frames: int
) -> list[str]:
    """One grid per frame: every meshed body's triangles, placed, with the charge density."""
    triangles = surface_file["triangles"]
    template = (
        '<Grid Name="surface {t}" GridType="Uniform"><Time Value="{time}"/>'
        f'<Topology TopologyType="Triangle" NumberOfElements="{triangles.shape[0]}">'
        f"{_whole(surface_name, triangles)}</Topology>"
        f'<Geometry GeometryType="XYZ">{_frame(surface_name, surface_file["vertices"])}'
        "</Geometry>"
        + _attribute(
            "charge_density", "Scalar", _frame(name, file["frames/surface_charge"]), center="Cell"
        )
        + "</Grid>"
    )
    times = file["frames/time"][:frames]
    return [template.format(t=t, time=repr(float(times[t]))) for t in range(frames)]


def _collection(name: str, grids: list[str]) -> str:
    return (
        f'<Grid Name="{name}" GridType="Collection" CollectionType="Temporal">\n'
        + "\n".join(grids)
        + "\n</Grid>"
    )


def _write_shapes(file: h5py.File, path: Path, frames: int) -> None:
    """Shape tensors of every frame from the quaternions (an older trajectory)."""
    semi_axes = file["particles/semi_axes"][()]
    count = semi_axes.shape[0]
    with h5py.File(path, "w") as out:
        dataset = out.create_dataset("shape", shape=(frames, count, 3, 3), dtype=np.float64)
        for t in range(frames):
            dataset[t] = shape_tensors(file["frames/quaternion"][t], semi_axes)


def _surface_meshes(file: h5py.File) -> tuple[np.ndarray, list[np.ndarray], np.ndarray]:
    """The meshed particles, each one's vertices in its body frame (m) and all triangles
    (C, 3) indexing the concatenated vertices, in the order of frames/surface_charge."""
    surface = file["surface"]
    particles = surface["particle"][()]
    bodies, triangles, offset = [], [], 0
    for mesh, scale in zip(surface["mesh"][()], surface["scale"][()]):
        bodies.append(surface[f"mesh_{mesh}/vertices"][()] * scale)
        triangles.append(surface[f"mesh_{mesh}/triangles"][()] + offset)
        offset += bodies[-1].shape[0]
    return particles, bodies, np.concatenate(triangles)


def _write_surfaces(file: h5py.File, path: Path, frames: int) -> None:
    """Every frame's vertices R(q)^T scale v + x_c (io/trajectory.py) and the triangles."""
    particles, bodies, triangles = _surface_meshes(file)
    count = sum(body.shape[0] for body in bodies)
    with h5py.File(path, "w") as out:
        out.create_dataset("triangles", data=triangles.astype(np.int64))
        dataset = out.create_dataset("vertices", shape=(frames, count, 3), dtype=np.float64)
        for t in range(frames):
            position = file["frames/position"][t]
            rotation = rotation_matrices(np.ascontiguousarray(file["frames/quaternion"][t]))
            dataset[t] = np.concatenate(
                [body @ rotation[n] + position[n] for n, body in zip(particles, bodies)]
            )


def write_xdmf(trajectory: Path, out: Path | None = None) -> Path:
    """Write the XDMF description of `trajectory` (default: trajectory.xdmf beside it),
    atomically; the shape tensors and placed surface meshes it needs besides the trajectory
    go beside it too (SHAPE_FILE only for a trajectory without frames/shape). Returns the
    XDMF path."""
    from edem_cli.io.trajectory import open_for_reading

    folder = trajectory.parent
    out = out if out is not None else folder / (trajectory.stem + ".xdmf")
    name = os.path.relpath(trajectory, out.parent)
    with open_for_reading(trajectory) as file:
        frames = readable_frames(file)
        if "shape" in file["frames"]:
            shape_source = (name, file["frames/shape"])
            shape_file = None
        else:
            _write_shapes(file, folder / SHAPE_FILE, frames)
            shape_file = h5py.File(folder / SHAPE_FILE, "r")
            shape_source = (os.path.relpath(folder / SHAPE_FILE, out.parent), shape_file["shape"])
        try:
            blocks = [_collection("particles", _particle_grids(file, name, shape_source, frames))]
        finally:
            if shape_file is not None:
                shape_file.close()
        if "surface" in file and "surface_charge" in file["frames"]:
            _write_surfaces(file, folder / SURFACE_FILE, frames)
            with h5py.File(folder / SURFACE_FILE, "r") as surface_file:
                surface_name = os.path.relpath(folder / SURFACE_FILE, out.parent)
                grids = _surface_grids(file, surface_file, name, surface_name, frames)
                blocks.append(_collection("surfaces", grids))
    text = (
        '<?xml version="1.0" ?>\n<Xdmf Version="3.0">\n<Domain>\n'
        + "\n".join(blocks)
        + "\n</Domain>\n</Xdmf>\n"
    )
    write_atomically(out, lambda temporary: temporary.write_text(text, encoding="utf-8"))
    return out
