"""`edem export --format lammps-dump`: the frames as a LAMMPS text dump that OVITO (and
LAMMPS tools) read, one ITEM block per frame, SI units.

Columns: id (1-based), type (material index + 1), x y z, quatw quati quatj quatk, shapex
shapey shapez, vx vy vz, q (charge), fx fy fz (contact + electric force). OVITO maps them
by name onto Position, Orientation, Aspherical Shape, Velocity, Charge and Force, and draws
each particle as its ellipsoid. The shape columns are full lengths (2a, 2b, 2c), as LAMMPS
writes an ellipsoid's shape. The quaternion is edem's own: R(q) maps inertial to body
coordinates, so the rotation that carries the particle's body axes onto their inertial
directions, the orientation OVITO and LAMMPS expect, is R(q)^T, the active rotation by q.

The box of each frame is the case's [domain] when it has one (pp on its periodic axes, ff
on the others), else the particles' extent with their largest semi-axis around it (ff).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from edem_cli.io.atomic import write_atomically
from edem_cli.io.trajectory import open_for_reading, readable_frames

COLUMNS = "id type x y z quatw quati quatj quatk shapex shapey shapez vx vy vz q fx fy fz"


def _box(case: dict, position: np.ndarray, reach: float) -> tuple[str, np.ndarray]:
    """The BOX BOUNDS flags and (3, 2) bounds of one frame."""
    domain = case.get("domain")
    if domain is not None:
        flags = " ".join("pp" if p else "ff" for p in domain.get("periodic", [False] * 3))
        return flags, np.array([domain["min"], domain["max"]], float).T
    if len(position) == 0:
        return "ff ff ff", np.zeros((3, 2))
    return "ff ff ff", np.stack([position.min(axis=0) - reach, position.max(axis=0) + reach], 1)


def write_lammps_dump(trajectory: Path, out: Path) -> Path:
    """Write every complete frame of `trajectory` to `out` (atomically); returns `out`."""
    with open_for_reading(trajectory) as file:
        write_atomically(out, lambda temporary: _write(file, temporary))
    return out


def _write(file, path: Path) -> None:
    with open(path, "w", encoding="utf-8") as dump:
        case = tomllib.loads(str(file.attrs["case_toml"]))
        frames = readable_frames(file)
        semi_axes = file["particles/semi_axes"][()]
        count = semi_axes.shape[0]
        ids = np.arange(1, count + 1)
        types = file["particles/material"][()] + 1
        charge = file["particles/charge"][()]
        reach = float(semi_axes.max()) if count else 0.0
        for t in range(frames):
            position = file["frames/position"][t]
            q = file["frames/quaternion"][t]  # x, y, z, w
            force = file["frames/force_contact"][t] + file["frames/force_electric"][t]
            flags, bounds = _box(case, position, reach)
            dump.write(
                f"ITEM: TIMESTEP\n{int(file['frames/step'][t])}\n"
                f"ITEM: NUMBER OF ATOMS\n{count}\n"
                f"ITEM: BOX BOUNDS {flags}\n"
                + "".join(f"{float(lo)!r} {float(hi)!r}\n" for lo, hi in bounds)
                + f"ITEM: ATOMS {COLUMNS}\n"
            )
            table = np.column_stack(
                [ids, types, position, q[:, 3], q[:, :3], 2.0 * semi_axes,
                 file["frames/velocity"][t], charge, force]
            )  # fmt: skip
            np.savetxt(dump, table, fmt=["%d", "%d"] + ["%.17g"] * 17)
