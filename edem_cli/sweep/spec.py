"""The sweep file of `edem sweep` and the runs it expands to (README, "Parameter sweeps").

    case = "charged_spheroids.toml"   # base case, relative to the sweep file
    name = "q{particle.0.charge}"     # run-name template (default: <sweep stem>-<index>)
    [set]                             # fixed overrides, as --set
    "time.steps" = 500
    [grid]                            # cartesian product (the last key varies fastest)
    "particle.0.charge" = [1e-11, 2e-11]
    [zip]                             # lists of one length, varied together
    [[point]]                         # explicit points, each a table of dotted keys
    [dask]                            # scheduler = "tcp://host:8786"
    [batch]                           # options = ["--time=01:00:00"] for --emit

The points are the grid's product crossed with the zip's rows, then the explicit points.
Each run is `edem run CASE --out DIR/<name> --set key=value ...`, the value written back as
TOML, so a point means exactly what the same --set options mean to `edem run`.
"""

from __future__ import annotations

import itertools
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from edem_cli.config.load import load_case, read_case_data
from edem_cli.config.models import RUN_NAME_PATTERN
from edem_cli.errors import CaseError

TABLES = ("set", "grid", "zip", "point", "dask", "batch")
KEYS = ("case", "name", *TABLES)
MAX_RUNS = 100_000
"""Most runs one sweep file may expand to (a grid's product grows fast)."""
TEMPLATE_FIELD = re.compile(r"\{([^{}]*)\}")


@dataclass(frozen=True)
class SweepPoint:
    """One run of a sweep: its index, folder name and the overrides of the base case."""

    index: int
    name: str
    values: dict[str, Any]
    """The swept keys' values (the summary's columns)."""
    overrides: tuple[str, ...]
    """`key=value` for `edem run --set`: the fixed [set] keys, then the swept ones."""


@dataclass
class Sweep:
    """A loaded sweep file: the base case, the points and the execution settings."""

    path: Path
    case: Path
    points: list[SweepPoint]
    swept_keys: list[str]
    scheduler: str | None = None
    batch_options: list[str] = field(default_factory=list)

    @property
    def stem(self) -> str:
        return self.path.stem


def toml_value(value: Any) -> str:
    """A TOML value on one line, as `--set` parses it back (load.parse_override_value)."""
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(item) for item in value) + "]"
    if isinstance(value, dict):
        items = (f"{json.dumps(str(k))} = {toml_value(v)}" for k, v in value.items())
        return "{" + ", ".join(items) + "}"
    return tomli_w.dumps({"v": value})[len("v = ") :].rstrip("\n")


def _name_part(value: Any) -> str:
    """A value as it appears in a run name: 2e-11, 0.3, 1e20, a_b for a list."""
    if isinstance(value, list):
        return "_".join(_name_part(item) for item in value)
    if isinstance(value, bool):
        return str(value).lower()
    text = repr(value) if isinstance(value, float) else str(value)
    return re.sub(r"[^A-Za-z0-9._-]", "_", text.replace("+", ""))


def _run_name(template: str | None, stem: str, index: int, width: int, values: dict) -> str:
    if template is None:
        return f"{stem}-{index:0{width}d}"

    def part(match: re.Match) -> str:
        key = match[1]
        if key == "index":
            return f"{index:0{width}d}"
        if key not in values:
            raise CaseError(
                f"sweep name {template!r}: {{{key}}} is not a key of the sweep; use one of "
                f"{', '.join(['index', *values])}"
            )
        return _name_part(values[key])

    name = TEMPLATE_FIELD.sub(part, template)
    if not RUN_NAME_PATTERN.fullmatch(name):
        raise CaseError(
            f"sweep name {template!r} gives the run name {name!r}, which is not a plain folder "
            "name (letters, digits, '.', '_', '-', starting with a letter or digit, at most "
            "200 characters)"
        )
    return name


def _table(data: dict, key: str, source: str) -> dict:
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise CaseError(
            f"{source}: [{key}] must be a table of dotted case keys, for example "
            f'[{key}] "time.steps" = 500'
        )
    return value


def _lists(table: dict, key: str, source: str) -> dict[str, list]:
    for name, values in table.items():
        if not isinstance(values, list) or not values:
            raise CaseError(
                f"{source}: {key}.{name!r} must be a non-empty list of values, for example "
                f'"{name}" = [1, 2]; got {toml_value(values)[:80]}'
            )
    return table


def _combinations(data: dict, source: str) -> list[dict[str, Any]]:
    """The swept values of every point, in order."""
    grid = _lists(_table(data, "grid", source), "grid", source)
    zipped = _lists(_table(data, "zip", source), "zip", source)
    lengths = {name: len(values) for name, values in zipped.items()}
    if len(set(lengths.values())) > 1:
        raise CaseError(
            f"{source}: the [zip] lists must have one length; they have "
            + ", ".join(f"{name} {n}" for name, n in lengths.items())
        )
    both = sorted(set(grid) & set(zipped))
    if both:
        raise CaseError(f"{source}: {', '.join(both)} is in both [grid] and [zip]; keep one")
    explicit = data.get("point", [])
    if not isinstance(explicit, list) or not all(isinstance(p, dict) for p in explicit):
        raise CaseError(f"{source}: points are [[point]] tables of dotted case keys")
    count = len(explicit)
    if grid or zipped:
        count += math.prod(len(v) for v in grid.values()) * (max(lengths.values(), default=1))
    if count == 0:
        raise CaseError(
            f"{source}: the sweep has no runs; give [grid] or [zip] lists, or [[point]] tables"
        )
    if count > MAX_RUNS:
        raise CaseError(f"{source}: the sweep expands to {count} runs; at most {MAX_RUNS}")
    rows: list[dict[str, Any]] = []
    if grid or zipped:
        zip_rows = [dict(zip(zipped, row, strict=True)) for row in zip(*zipped.values())] or [{}]
        for combination in itertools.product(*grid.values()):
            for zip_row in zip_rows:
                rows.append({**dict(zip(grid, combination, strict=True)), **zip_row})
    rows.extend(dict(p) for p in explicit)
    return rows


def load_sweep(path: Path) -> Sweep:
    """Read and expand a sweep file (CaseError naming the key for anything wrong); the runs'
    cases are not validated here (validate_points)."""
    source = str(path)
    data = read_case_data(path, "sweep file")
    unknown = [key for key in data if key not in KEYS]
    if unknown:
        raise CaseError(
            f"{source}: unknown key {unknown[0]!r}; a sweep file has the keys {', '.join(KEYS)}"
        )
    if not isinstance(data.get("case"), str):
        raise CaseError(
            f'{source}: case = "<base case file>" is required (a path relative to the sweep file)'
        )
    case = (path.parent / data["case"]).resolve()
    if not case.is_file():
        raise CaseError(
            f"{source}: the base case {data['case']!r} ({case}) does not exist; case is a path "
            "relative to the sweep file"
        )
    template = data.get("name")
    if template is not None and not isinstance(template, str):
        raise CaseError(f'{source}: name is a run-name template, for example name = "q{{...}}"')
    fixed = _table(data, "set", source)
    rows = _combinations(data, source)
    swept = list(dict.fromkeys(key for row in rows for key in row))
    width = max(3, len(str(len(rows) - 1)))
    points = []
    for index, row in enumerate(rows):
        values = {**fixed, **row}
        overrides = tuple(f"{key}={toml_value(value)}" for key, value in values.items())
        name = _run_name(template, path.stem, index, width, values)
        points.append(SweepPoint(index, name, row, overrides))
    names = [p.name for p in points]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise CaseError(
            f"{source}: the name template {template!r} gives several runs the name "
            f"{repeated[0]!r}; put every swept key (or {{index}}) in it"
        )
    dask = _table(data, "dask", source)
    batch = _table(data, "batch", source)
    options = batch.get("options", [])
    if not isinstance(options, list) or not all(isinstance(o, str) for o in options):
        raise CaseError(f'{source}: batch.options is a list of strings, e.g. ["--time=1:00:00"]')
    scheduler = dask.get("scheduler")
    if scheduler is not None and not isinstance(scheduler, str):
        raise CaseError(f'{source}: dask.scheduler is an address, e.g. "tcp://host:8786"')
    return Sweep(path.resolve(), case, points, swept, scheduler, options)


def validate_points(sweep: Sweep) -> list[str]:
    """Every point's case loaded and validated as `edem run` would; the problems, one line
    each, naming the run and the key path (empty when all are good)."""
    problems = []
    for point in sweep.points:
        try:
            load_case(sweep.case, list(point.overrides))
        except CaseError as exc:
            problems.append(f"run {point.index} ({point.name}): {exc}")
    return problems
