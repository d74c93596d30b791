"""Read a case file, apply `--set` overrides, validate, and explain every failure by key path.

All failures raise CaseError with a message that names the key path (for example
`particle[3].semi_axes[1]`), the offending value and what is allowed.
"""

from __future__ import annotations

import copy
import difflib
import json
import re
import tomllib
import typing
from pathlib import Path
from typing import Any

import tomli_w
from pydantic import BaseModel, ValidationError

from edem_cli.config.models import RUN_NAME_PATTERN, Case
from edem_cli.errors import CaseError

MAX_REPORTED_ERRORS = 6
MAX_NESTING = 20
"""Deepest nesting of tables and arrays a case may have (a real case needs 4)."""
MAX_SHOWN_VALUE = 120
"""Characters of an offending value an error message shows (longer ones are cut)."""
ALTERNATIVE_KEYS = {
    "steps": "duration",
    "duration": "steps",
    "orientation": "euler",
    "euler": "orientation",
}
"""Keys that exclude each other within one table: an override of one drops the other, so
`--set time.steps=500` works on a case that gives time.duration."""


def _nesting(value: Any, depth: int = 0) -> int:
    """How deep tables and arrays nest in `value` (stops counting past MAX_NESTING)."""
    if depth > MAX_NESTING or not isinstance(value, dict | list):
        return depth
    items = value.values() if isinstance(value, dict) else value
    return max((_nesting(item, depth + 1) for item in items), default=depth + 1)


def parse_toml(text: str, source: str) -> dict:
    """Parse TOML text; a syntax error becomes a CaseError with its line and column, and so
    do nesting deeper than MAX_NESTING and integers beyond Python's digit limit."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(
            f"{source}: TOML syntax error: {exc}. Fix the file at that line and "
            "column (see https://toml.io for the syntax)."
        ) from None
    except RecursionError:
        data = None
    except ValueError as exc:  # an integer of thousands of digits
        raise CaseError(
            f"{source}: a number cannot be read ({str(exc)[:MAX_SHOWN_VALUE]})"
        ) from None
    if data is None or _nesting(data) > MAX_NESTING:
        raise CaseError(
            f"{source}: tables and arrays nest more than {MAX_NESTING} deep; a case needs "
            "at most 4 (for example particle[0].semi_axes)"
        )
    return data


def read_case_data(path: Path, kind: str = "case file") -> dict:
    """Raw TOML data of a case file (or of another TOML input, named `kind` in messages)."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CaseError(f"{kind} {str(path)!r} does not exist") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
        raise CaseError(f"{kind} {str(path)!r} cannot be read: {exc}") from None
    return parse_toml(text, str(path))


def parse_override_value(text: str) -> Any:
    """An override value parsed as TOML (`3`, `1e-15`, `[0, 0, 1]`, `true`, `"x"`); anything
    that is not valid TOML is taken as a bare string (`auto`, `my_run`)."""
    try:
        tomllib.loads(f"value = {text}")
    except tomllib.TOMLDecodeError:
        return text
    except (RecursionError, ValueError):
        pass  # valid syntax that parse_toml refuses with its own message
    return parse_toml(f"value = {text}", "--set")["value"]


def apply_overrides(data: dict, overrides: list[str]) -> dict:
    """Return a copy of `data` with each `KEY=VALUE` applied; KEY is dotted, list entries are
    addressed by index (`particle.0.charge`, `time.steps`, `wall.1.normal`). Setting one of
    a pair of ALTERNATIVE_KEYS removes the other from the same table."""
    data = copy.deepcopy(data)
    for item in overrides:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise CaseError(
                f"--set {item!r}: expected KEY=VALUE with a dotted KEY, for example "
                "--set time.steps=500 or --set particle.0.charge=1e-15"
            )
        parts = key.split(".")
        node: Any = data
        for depth, part in enumerate(parts):
            last = depth == len(parts) - 1
            where = ".".join(parts[:depth]) or "the case"
            if isinstance(node, list):
                if not part.isdigit() or int(part) >= len(node):
                    raise CaseError(
                        f"--set {key}: {where} is a list of {len(node)} entries; "
                        f"use an index from 0 to {len(node) - 1}, not {part!r}"
                    )
                index = int(part)
                if last:
                    node[index] = parse_override_value(raw)
                else:
                    node = node[index]
            elif isinstance(node, dict):
                if last:
                    node[part] = parse_override_value(raw)
                    node.pop(ALTERNATIVE_KEYS.get(part, ""), None)
                elif part not in node and parts[depth + 1].isdigit():
                    raise CaseError(
                        f"--set {key}: the case has no {part!r} entries to index; "
                        f"add a [[{part}]] table to the case file first"
                    )
                else:
                    node = node.setdefault(part, {})
            else:
                raise CaseError(
                    f"--set {key}: {where} is a value, not a table or list, so it "
                    f"has no key {part!r}"
                )
    return data


def _format_path(loc: tuple) -> str:
    text = ""
    for item in loc:
        text += f"[{item}]" if isinstance(item, int) else (f".{item}" if text else str(item))
    return text or "(top level)"


def _data_path(data: Any, loc: tuple, error_type: str) -> tuple[tuple, Any]:
    """Keep only the loc items that address the user's data (drop pydantic's union tags);
    return the path and the value found there (None when missing)."""
    path: list = []
    node = data
    for position, item in enumerate(loc):
        if (isinstance(node, dict) and item in node) or (
            isinstance(node, list) and isinstance(item, int) and item < len(node)
        ):
            node = node[item]
            path.append(item)
        elif position == len(loc) - 1 and error_type == "missing":
            path.append(item)
            node = None
    return tuple(path), node


def _unwrap_models(annotation: Any) -> list[type[BaseModel]]:
    """Every pydantic model class reachable through Optional, Union, list and Annotated."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    found: list[type[BaseModel]] = []
    for arg in typing.get_args(annotation):
        found.extend(_unwrap_models(arg))
    return found


def _allowed_keys(parent_path: tuple) -> list[str]:
    """Field names of the model(s) at `parent_path` in the Case schema."""
    models: list[type[BaseModel]] = [Case]
    for item in parent_path:
        if isinstance(item, int):
            continue
        models = [
            sub
            for model in models
            if item in model.model_fields
            for sub in _unwrap_models(model.model_fields[item].annotation)
        ]
    return sorted({name for model in models for name in model.model_fields})


def _describe(error: dict, data: dict) -> tuple[str, str]:
    path, value = _data_path(data, error["loc"], error["type"])
    key = _format_path(path)
    message = error["msg"].removeprefix("Value error, ")
    if error["type"] == "extra_forbidden":
        allowed = _allowed_keys(path[:-1])
        close = difflib.get_close_matches(str(path[-1]), allowed, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else "."
        return key, f"{key}: unknown key{hint} Allowed keys here: {', '.join(allowed)}."
    if error["type"] == "missing":
        return key, f"{key}: required key is missing"
    if path == () or isinstance(value, dict):
        return key, f"{key}: {message}"
    return key, f"{key} = {_abbreviated(value)}: {message}"


def _abbreviated(value: Any) -> str:
    """repr(value), cut to MAX_SHOWN_VALUE characters (a list of a million numbers is
    named, not echoed)."""
    text = repr(value)
    if len(text) <= MAX_SHOWN_VALUE:
        return text
    size = f" ({len(value)} entries)" if isinstance(value, list | dict) else ""
    return text[: MAX_SHOWN_VALUE - 20] + f" ...{size}"


def format_validation_error(exc: ValidationError, data: dict, source: str) -> str:
    """One paragraph per invalid key, union alternatives merged into one line."""
    lines: dict[str, list[str]] = {}
    for error in exc.errors():
        key, line = _describe(error, data)
        lines.setdefault(key, [])
        if line not in lines[key]:
            lines[key].append(line)
    merged = []
    for alternatives in lines.values():
        first = alternatives[0]
        rest = [alt.split(": ", 1)[-1] for alt in alternatives[1:]]
        merged.append(first + "".join(f"; or {r}" for r in rest))
    shown = merged[:MAX_REPORTED_ERRORS]
    more = len(merged) - len(shown)
    tail = f"\n  ... and {more} more" if more > 0 else ""
    return f"{source}: invalid case:\n  " + "\n  ".join(shown) + tail


def _json_value(value: Any) -> Any:
    """JSON form of what json cannot encode itself: numpy scalars as numbers, anything else
    (TOML dates and times) as text, which the models then reject by type."""
    return value.item() if hasattr(value, "item") else str(value)


def validate_case(data: dict, source: str) -> Case:
    """Validate raw case data against the Case model, strictly: a number must be a number
    (not "2500"), a whole number an integer (not true or 3.0). Validation goes through JSON,
    where strict mode still takes arrays for the fixed-length vectors."""
    try:
        return Case.model_validate_json(json.dumps(data, default=_json_value), strict=True)
    except ValidationError as exc:
        raise CaseError(format_validation_error(exc, data, source)) from None


def load_case(path: Path, overrides: list[str] | None = None) -> tuple[Case, dict]:
    """Case model and raw data (overrides applied) of a case file. A missing `name` defaults
    to the file's stem."""
    data = apply_overrides(read_case_data(path), overrides or [])
    if "name" not in data:
        if not RUN_NAME_PATTERN.fullmatch(path.stem):
            raise CaseError(
                f"{path}: the case has no name, and its file name {path.stem!r} is "
                'not a plain folder name to use instead; add name = "..." '
                "(letters, digits, '.', '_', '-') to the case file"
            )
        data["name"] = path.stem
    return validate_case(data, str(path)), data


SCALAR_ARRAY = re.compile(r"\[\n((?:[ ]+[^\[\]\n]+,\n)+)[ ]*\]")
"""An array of scalars as tomli_w writes it, one element per line."""


def _one_line_arrays(text: str) -> str:
    """TOML with every array of scalars (a vector, a list of names) on one line."""
    return SCALAR_ARRAY.sub(
        lambda m: "[" + ", ".join(e.strip().rstrip(",") for e in m[1].splitlines()) + "]", text
    )


def case_to_toml(case: Case) -> str:
    """The resolved case (defaults filled in) as TOML, vectors on one line; it loads back to
    an equal Case."""
    return _one_line_arrays(tomli_w.dumps(case.model_dump(mode="json", exclude_none=True)))
