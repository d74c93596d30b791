"""The summary of a sweep: sweep.csv (and sweep.parquet when pyarrow is installed), one row
per run, and the quantities a row holds.

Columns: run, status, exit_code, one per swept key (named by the key), wall_s, then the
summary scalars of the run's last frame (SCALARS), then any columns added by `edem
sweep-collect`, and error (why a failed run failed).
"""

from __future__ import annotations

import csv
import importlib.util
import io
import math
import tomllib
from collections.abc import Callable
from pathlib import Path

import numpy as np

from edem_cli.errors import CaseError
from edem_cli.io import trajectory as trajectory_file
from edem_cli.io.atomic import write_atomically
from edem_cli.sweep.execute import RunRecord
from edem_cli.sweep.spec import Sweep, toml_value
from edem_cli.thermo_log import parse as parse_thermo

SCALARS = (
    "steps",
    "time_s",
    *(f"energy_{name}" for name in trajectory_file.ENERGY_NAMES),
    "speed_max",
    "overlap_max",
    "com_x",
    "com_y",
    "com_z",
    "height_mean",
)
"""Summary scalars of a run's last frame: step and time (s); the energies (J); the largest
particle speed (m/s); the largest particle-particle overlap over the smaller semi-axis
(from the log's last thermo line); the centre of mass (m); the mean height (m) of the
particle centres along -gravity (along z without gravity)."""
REDUCTIONS: dict[str, Callable[[np.ndarray], float]] = {
    "mean": np.mean,
    "max": np.max,
    "min": np.min,
    "sum": np.sum,
    "absmax": lambda a: np.max(np.abs(a)),
    "norm_max": lambda a: np.max(np.linalg.norm(np.atleast_2d(a), axis=-1)),
}
"""How `sweep-collect --column NAME=PATH:REDUCTION` makes a scalar of an array."""


def _up(case_toml: str) -> np.ndarray:
    gravity = np.array(tomllib.loads(case_toml).get("field", {}).get("gravity", [0, 0, 0]))
    size = np.linalg.norm(gravity)
    return -gravity / size if size > 0 else np.array([0.0, 0.0, 1.0])


def final_scalars(folder: Path) -> dict[str, float | int]:
    """SCALARS of the last complete frame of a run folder's trajectory (NaN if unreadable)."""
    scalars = dict.fromkeys(SCALARS, math.nan)
    try:
        with trajectory_file.open_for_reading(folder / "trajectory.h5") as file:
            last = trajectory_file.readable_frames(file) - 1
            if last < 0:
                return scalars
            frames = file["frames"]
            mass = file["particles/mass"][()]
            position = frames["position"][last]
            speed = np.linalg.norm(frames["velocity"][last], axis=1)
            scalars["steps"] = float(frames["step"][last])
            scalars["time_s"] = float(frames["time"][last])
            for name in trajectory_file.ENERGY_NAMES:
                scalars[f"energy_{name}"] = float(frames["energy"][name][last])
            scalars["speed_max"] = float(speed.max())
            centre = mass @ position / mass.sum()
            scalars.update(com_x=centre[0], com_y=centre[1], com_z=centre[2])
            scalars["height_mean"] = float(np.mean(position @ _up(str(file.attrs["case_toml"]))))
    except (OSError, KeyError, ValueError):
        return scalars
    try:
        overlaps = parse_thermo((folder / "log.txt").read_text(encoding="utf-8"))["overlap"]
        scalars["overlap_max"] = float(overlaps[-1]) if overlaps.size else math.nan
    except OSError:
        pass
    scalars = {name: float(value) for name, value in scalars.items()}
    if not math.isnan(scalars["steps"]):
        scalars["steps"] = int(scalars["steps"])
    return scalars


def collected_value(folder: Path, path: str, reduction: str | None) -> float:
    """A user's quantity of a run: the dataset at a dotted or slashed HDF5 path of its
    trajectory (frames/... at the last complete frame), made a scalar by `reduction`."""
    name = path.replace(".", "/")
    with trajectory_file.open_for_reading(folder / "trajectory.h5") as file:
        if name not in file:
            raise CaseError(f"--column: the trajectory has no dataset {path!r}")
        dataset = file[name]
        if name.startswith("frames/") and dataset.ndim >= 1 and name != "frames/contacts":
            value = np.asarray(dataset[trajectory_file.readable_frames(file) - 1])
        else:
            value = np.asarray(dataset[()])
    if reduction is not None:
        return float(REDUCTIONS[reduction](value))
    if value.size != 1:
        raise CaseError(
            f"--column: {path!r} is an array of shape {value.shape}; reduce it with "
            f":{', :'.join(REDUCTIONS)} (for example {path}:mean)"
        )
    return float(value.reshape(()))


def load_hook(spec: str) -> Callable:
    """`FILE.py:FUNCTION`: a function called with a run folder (Path) that returns a dict of
    named scalars to add as columns."""
    file, _, function = spec.rpartition(":")
    if not file or not function:
        raise CaseError(f"--hook {spec!r}: expected FILE.py:FUNCTION, e.g. hooks.py:collect")
    module_spec = importlib.util.spec_from_file_location("edem_sweep_hook", file)
    if module_spec is None or not Path(file).is_file():
        raise CaseError(f"--hook {spec!r}: {file!r} is not a Python file")
    module = importlib.util.module_from_spec(module_spec)
    module_spec.loader.exec_module(module)
    if not callable(getattr(module, function, None)):
        raise CaseError(f"--hook {spec!r}: {file!r} has no function {function!r}")
    return getattr(module, function)


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    if isinstance(value, list | dict | bool):
        return toml_value(value)
    return str(value)


def columns(swept_keys: list[str]) -> list[str]:
    """sweep.csv's header as `edem sweep` writes it (sweep-collect adds before error)."""
    return ["run", "status", "exit_code", *swept_keys, "wall_s", *SCALARS, "error"]


def rows(sweep: Sweep, records: list[RunRecord]) -> list[list]:
    """One row per run, in sweep order, in the order of columns()."""
    table = []
    for point, record in zip(sweep.points, records, strict=True):
        cells = [record.run, record.status, record.exit_code]
        cells += [point.values.get(key) for key in sweep.swept_keys]
        cells.append(round(record.wall_s, 3) if record.status != "pending" else None)
        cells += [record.scalars.get(name) for name in SCALARS]
        cells.append(record.error)
        table.append(cells)
    return table


def write_summary(out: Path, sweep: Sweep, records: list[RunRecord]) -> Path:
    """Write the sweep's table from its run records (write_table)."""
    table = [[_cell(value) for value in row] for row in rows(sweep, records)]
    return write_table(out, columns(sweep.swept_keys), table)


def write_table(out: Path, header: list[str], table: list[list[str]]) -> Path:
    """Write DIR/sweep.csv (whole, atomically) and, if pyarrow is installed, the same table
    as DIR/sweep.parquet (a column of numbers typed as integers or floats, empty cells null)."""
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(table)
    path = out / "sweep.csv"
    write_atomically(path, lambda temporary: temporary.write_text(text.getvalue(), "utf-8"))
    if importlib.util.find_spec("pyarrow") is not None:
        _write_parquet(out / "sweep.parquet", header, table)
    return path


def _typed(cells: list[str]) -> list:
    """A column's cells as ints, else floats, else the text (empty cells None)."""
    for kind in (int, float):
        try:
            return [kind(cell) if cell != "" else None for cell in cells]
        except ValueError:
            continue
    return [cell if cell != "" else None for cell in cells]


def _write_parquet(path: Path, header: list[str], table: list[list[str]]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    columns = {name: pa.array(_typed([row[j] for row in table])) for j, name in enumerate(header)}
    write_atomically(path, lambda temporary: pq.write_table(pa.table(columns), temporary))


def read_summary(out: Path) -> tuple[list[str], list[list[str]]]:
    """sweep.csv's header and rows (CaseError when there is none)."""
    try:
        with open(out / "sweep.csv", encoding="utf-8", newline="") as handle:
            lines = list(csv.reader(handle))
    except OSError:
        raise CaseError(f"{str(out)!r} has no sweep.csv: not a sweep folder") from None
    return lines[0], lines[1:]
