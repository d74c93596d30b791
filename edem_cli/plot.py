"""`edem plot RUN`: PNGs of a run against time, from its trajectory and its log's thermo
lines (thermo_log.py), drawn with matplotlib's headless backend.

    energies.png         the five energies of frames/energy and their sum, J
    contacts.png         touching particle pairs, and the largest overlap over the pair's
                         smaller semi-axis, %
    electrostatics.png   with induced-charge solves: solves, GMRES iterations and seconds
                         solving per frame interval
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from edem_cli.errors import CaseError
from edem_cli.io.atomic import write_atomically
from edem_cli.io.trajectory import ENERGY_NAMES, open_for_reading, readable_frames
from edem_cli.thermo_log import parse


def _figure(rows: int):
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot

    figure, axes = pyplot.subplots(rows, 1, figsize=(7, 2.6 * rows), sharex=True, squeeze=False)
    return pyplot, figure, axes[:, 0]


def _save(pyplot, figure, path: Path) -> Path:
    figure.tight_layout()
    write_atomically(path, lambda temporary: figure.savefig(temporary, dpi=110, format="png"))
    pyplot.close(figure)
    return path


def _energies(trajectory: Path, folder: Path, title: str) -> Path:
    with open_for_reading(trajectory) as file:
        frames = readable_frames(file)
        if frames == 0:
            raise CaseError(f"{str(trajectory)!r} has no complete frame to plot yet")
        time = file["frames/time"][:frames]
        energies = {name: file[f"frames/energy/{name}"][:frames] for name in ENERGY_NAMES}
    pyplot, figure, (axis,) = _figure(1)
    for name, values in energies.items():
        axis.plot(time, values, label=name.replace("_", " "))
    axis.plot(time, sum(energies.values()), "k--", label="total")
    axis.set(xlabel="time (s)", ylabel="energy (J)", title=title)
    axis.legend(fontsize="small", ncol=2)
    return _save(pyplot, figure, folder / "energies.png")


def _thermo(log: dict[str, np.ndarray], folder: Path, title: str) -> list[Path]:
    written = []
    time = log["time"]
    pyplot, figure, (contacts, overlap) = _figure(2)
    contacts.plot(time, log["contacts"], drawstyle="steps-post")
    contacts.set(ylabel="touching pairs", title=title)
    overlap.plot(time, 100 * log["overlap"])
    overlap.set(xlabel="time (s)", ylabel="largest overlap (%)")
    written.append(_save(pyplot, figure, folder / "contacts.png"))
    if log["solves"].sum() > 0:
        pyplot, figure, axes = _figure(3)
        for axis, name, label in zip(
            axes,
            ("solves", "iterations", "seconds"),
            ("solves", "GMRES iterations", "seconds solving"),
        ):
            axis.plot(time, log[name], drawstyle="steps-pre")
            axis.set(ylabel=f"{label}\nper frame")
        axes[0].set(title=title)
        axes[-1].set(xlabel="time (s)")
        written.append(_save(pyplot, figure, folder / "electrostatics.png"))
    return written


def plot_run(path: Path, out: Path | None = None) -> list[Path]:
    """Write the PNGs of the run at `path` (a folder, or its trajectory) into `out` (default:
    the run folder); returns their paths. CaseError if there is nothing to plot."""
    from edem_cli.run_export import trajectory_of

    trajectory = trajectory_of(path)
    folder = trajectory.parent
    out = out if out is not None else folder
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CaseError(f"--out {str(out)!r} cannot be created: {exc.strerror or exc}") from None
    title = str(folder)
    try:
        written = [_energies(trajectory, out, title)]
    except OSError as exc:
        raise CaseError(f"{str(trajectory)!r} cannot be read as HDF5: {exc}") from None
    log_path = folder / "log.txt"
    log = parse(log_path.read_text(encoding="utf-8")) if log_path.is_file() else None
    if log is not None and len(log["step"]):
        written += _thermo(log, out, title)
    return written
