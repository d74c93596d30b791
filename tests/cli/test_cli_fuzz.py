"""Fuzzing `edem check` with mutated example cases: whatever the mutation (a value replaced
by a number of any size, NaN, a string, a list, a table; a key removed or added), checking
the case either succeeds or is bad input (CaseError, exit 2) with a short message, never
another exception. Hypothesis drives the mutations in-process (the code path of `edem
check` after argument parsing); a few of them also go through the real command line."""

from __future__ import annotations

import copy
import math
import tomllib
from pathlib import Path

import tomli_w
from cli_helpers import run_many, write
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from edem_cli.errors import CaseError
from edem_cli.report import check_report

EXAMPLES = sorted((Path(__file__).parents[2] / "configs").glob("*.toml"))
FUZZ_LIMITS = {"particles": 3000, "patches": 20_000}
"""Sizes a mutation may reach: the limits' own check is tested elsewhere; here they keep
each example cheap (a mutated count of 10^6 is within the default limit and would place a
million particles)."""
TIME_STEPS = 10


def _example(path: Path) -> dict:
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    data["limits"] = dict(FUZZ_LIMITS)
    data["time"] = {k: v for k, v in data["time"].items() if k != "duration"}
    data["time"]["steps"] = TIME_STEPS
    return data


BASES = {path.stem: _example(path) for path in EXAMPLES}


def _paths(node, prefix=()) -> list[tuple]:
    """Every key path of a parsed case (tables, arrays, leaves), limits excluded."""
    found = []
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for key, value in items:
        if prefix == () and key == "limits":
            continue
        path = (*prefix, key)
        found.append(path)
        if isinstance(value, dict | list):
            found += _paths(value, path)
    return found


numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 5e-324, 1e-300, 1e300, 1.797e308, -1.0, 1e-3, 0.5]),
    st.integers(min_value=-(10**40), max_value=10**40),
    st.sampled_from([0, 1, -1, 2**63, 10**6]),
)
leaves = st.one_of(
    numbers,
    st.booleans(),
    st.text(max_size=12),
    st.lists(numbers, max_size=5),
    st.dictionaries(st.text(max_size=6), numbers, max_size=2),
)


@st.composite
def mutated_cases(draw) -> dict:
    name = draw(st.sampled_from(sorted(BASES)))
    data = copy.deepcopy(BASES[name])
    for _ in range(draw(st.integers(min_value=1, max_value=3))):
        paths = _paths(data)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = data
        for key in path[:-1]:
            parent = parent[key]
        action = draw(st.sampled_from(["replace", "replace", "delete", "add"]))
        if action == "replace":
            parent[path[-1]] = draw(leaves)
        elif action == "delete":
            del parent[path[-1]]
        elif isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=8))] = draw(leaves)
        else:
            parent.append(draw(leaves))
    return data


def _text(data: dict) -> str:
    return tomli_w.dumps(data)


SLOW_IS_FINE = [HealthCheck.too_slow, HealthCheck.function_scoped_fixture]


@settings(max_examples=400, deadline=None, database=None, suppress_health_check=SLOW_IS_FINE)
@given(data=mutated_cases())
def test_check_of_a_mutated_case_succeeds_or_is_bad_input(tmp_path, data):
    path = write(tmp_path / "case.toml", _text(data))
    try:
        check_report(path, [])
    except CaseError as exc:
        assert len(str(exc)) < 2000, str(exc)[:3000]


def test_mutated_cases_through_the_command_line(tmp_path):
    """A fixed handful of mutations through `edem check`: exit 0 or 2, never a traceback."""
    base = BASES["pour"]
    mutations = [
        ("material", 0, "youngs_modulus", 1.797e308),
        ("population", 0, "radius", math.inf),
        ("time", "dt", 5e-324),
        ("wall", 0, "normal", [0.0, 0.0, 1e-300]),
        ("population", 0, "count", 10**30),
        ("field", "gravity", "down"),
    ]
    calls = []
    for k, (*path, value) in enumerate(mutations):
        data = copy.deepcopy(base)
        node = data
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
        write(tmp_path / str(k) / "case.toml", _text(data))
        calls.append((tmp_path / str(k), ["check", "case.toml"]))
    for result in run_many(calls):
        assert result.returncode in (0, 2), result.stderr[-2000:]
        assert "Traceback" not in result.stderr, result.stderr[-2000:]
