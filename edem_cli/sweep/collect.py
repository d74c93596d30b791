"""`edem sweep-collect DIR`: add user-chosen quantities of every finished run to sweep.csv,
by a dotted HDF5 path into its trajectory (`--column NAME=PATH[:REDUCTION]`) or a Python
hook (`--hook FILE.py:FUNCTION`, called with the run folder, returning named scalars)."""

from __future__ import annotations

import math
from pathlib import Path

from edem_cli.errors import CaseError
from edem_cli.sweep.summary import (
    REDUCTIONS,
    collected_value,
    load_hook,
    read_summary,
    write_table,
)


def parse_column(spec: str) -> tuple[str, str, str | None]:
    """NAME=PATH[:REDUCTION] as (name, path, reduction)."""
    name, sep, rest = spec.partition("=")
    path, _, reduction = rest.partition(":")
    if not sep or not name.strip() or not path.strip():
        raise CaseError(
            f"--column {spec!r}: expected NAME=PATH[:REDUCTION], for example "
            "mean_speed=frames.velocity:norm_max or e_el=frames.energy.electrostatic"
        )
    if reduction and reduction not in REDUCTIONS:
        raise CaseError(
            f"--column {spec!r}: unknown reduction {reduction!r}; the allowed values are "
            f"{', '.join(REDUCTIONS)}"
        )
    return name.strip(), path.strip(), reduction or None


def swept_keys(header: list[str]) -> list[str]:
    """The swept keys of a sweep.csv header: the columns between exit_code and wall_s."""
    return header[header.index("exit_code") + 1 : header.index("wall_s")]


def add_columns(out: Path, columns: list[str], hooks: list[str]) -> tuple[Path, list[str]]:
    """Compute the columns for every done run and write sweep.csv with them (before the
    error column; a column already there is replaced). Returns the path and new names."""
    header, table = read_summary(out)
    specs = [parse_column(spec) for spec in columns]
    functions = [load_hook(spec) for spec in hooks]
    run, status = header.index("run"), header.index("status")
    added: dict[str, dict[int, float]] = {}
    for i, row in enumerate(table):
        if row[status] != "done":
            continue
        folder = out / row[run]
        for name, path, reduction in specs:
            added.setdefault(name, {})[i] = collected_value(folder, path, reduction)
        for function in functions:
            try:
                values = dict(function(folder))
            except Exception as exc:
                raise CaseError(f"--hook failed on run {row[run]!r}: {exc!r}") from None
            for name, value in values.items():
                added.setdefault(str(name), {})[i] = float(value)
    error = header.index("error")
    keep = [j for j, name in enumerate(header) if name not in added and j != error]
    new_header = [header[j] for j in keep] + list(added) + ["error"]
    cells = []
    for i, row in enumerate(table):
        added_cells = []
        for name in added:
            value = added[name].get(i, math.nan)
            added_cells.append("" if math.isnan(value) else repr(value))
        cells.append([*(row[j] for j in keep), *added_cells, row[error]])
    path = write_table(out, new_header, cells)
    return path, list(added)
