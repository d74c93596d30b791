"""`edem export`: a run's trajectory described or converted for a viewer."""

from __future__ import annotations

from pathlib import Path

from edem_cli.errors import CaseError

FORMATS = {"xdmf": ".xdmf", "lammps-dump": ".dump"}
"""Export formats and the suffix of the file each writes: xdmf for ParaView (io/xdmf.py),
lammps-dump for OVITO (io/lammps_dump.py)."""


def trajectory_of(path: Path) -> Path:
    """The trajectory.h5 of a run folder, or the file itself; CaseError if there is none."""
    trajectory = path / "trajectory.h5" if path.is_dir() else path
    if not trajectory.is_file():
        raise CaseError(
            f"{str(path)!r} is neither a run folder with a trajectory.h5 nor a trajectory file"
        )
    return trajectory


def export_run(path: Path, form: str, out: Path | None = None) -> Path:
    """Write `form` for the run at `path` (to `out`, or beside the trajectory); returns the
    file written. CaseError for an unknown format, a missing or unreadable trajectory."""
    if form not in FORMATS:
        raise CaseError(
            f"--format {form!r} is not a known format; the allowed values are {', '.join(FORMATS)}"
        )
    trajectory = trajectory_of(path)
    if out is not None and out.is_dir():
        out = out / (trajectory.stem + FORMATS[form])
    from edem_cli.io.trajectory import FORMAT, open_for_reading

    try:
        with open_for_reading(trajectory) as file:
            if file.attrs.get("format") != FORMAT:
                raise CaseError(f"{str(trajectory)!r} is not an edem trajectory")
    except OSError as exc:
        raise CaseError(f"{str(trajectory)!r} cannot be read as HDF5: {exc}") from None
    if form == "lammps-dump":
        from edem_cli.io.lammps_dump import write_lammps_dump

        return write_lammps_dump(trajectory, out or trajectory.with_suffix(FORMATS[form]))
    from edem_cli.io.xdmf import write_xdmf

    return write_xdmf(trajectory, out)
