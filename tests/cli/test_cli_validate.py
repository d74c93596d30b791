"""`edem validate`: the quick run end to end (exit code, report.json schema, figures and CSVs),
benchmark selection and the default folder, bad input (exit 2), and exit 1 on a failure.

The two real runs (`validate --quick a2 b dem --out out` and `validate --quick b` into the
default folder) run once, concurrently, in a module-scoped fixture. A.1, the costliest, is
left out here: tests/validation/test_validation_a1.py runs it, and the command line adds
nothing specific to one benchmark."""

from __future__ import annotations

import csv
import json
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest
from cli_helpers import assert_bad_input, assert_ok, describe, run_edem

CLI_BENCHMARKS = ("a2", "b", "dem")
"""What the command-line run validates (every benchmark but A.1; see the module docstring)."""
VALIDATE_TIMEOUT = 600
"""A cold start compiles the numba kernels and meshes the shapes first."""
PNG = b"\x89PNG\r\n\x1a\n"
ROW_KEYS = {
    "a1": {"d_over_R", "patches", "computed", "reference", "rel_error"},
    "a2": {"a", "patches", "computed", "reference", "rel_error"},
    "b": {"case", "chi", "max_overlap_deviation", "max_velocity_deviation", "steps_ratio"},
    "dem": {"test", "material", "graded", "error"},
}
FIGURES = {
    "a1": ["a1_energy"],
    "a2": ["a2_torque"],
    "b": ["b_fig3_unmodified", "b_fig4_modified"],
    "dem": [f"dem_test{n}" for n in range(1, 9)],
}


@dataclass
class Runs:
    root: Path
    quick: object
    """CompletedProcess of `edem validate --quick a2 b dem --out out` (cwd root)."""
    only_b: object
    """CompletedProcess of `edem validate --quick b` (cwd root/default)."""


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> Runs:
    root = tmp_path_factory.mktemp("validate")
    (root / "default").mkdir()
    with ThreadPoolExecutor(max_workers=2) as pool:
        quick = pool.submit(
            run_edem,
            root,
            "validate",
            "--quick",
            *CLI_BENCHMARKS,
            "--out",
            "out",
            timeout=VALIDATE_TIMEOUT,
        )
        only_b = pool.submit(
            run_edem, root / "default", "validate", "--quick", "b", timeout=VALIDATE_TIMEOUT
        )
        return Runs(root, quick.result(), only_b.result())


def _report(folder: Path) -> dict:
    return json.loads((folder / "report.json").read_text(encoding="utf-8"))


def test_quick_validate_passes_and_prints_a_table(runs):
    assert_ok(runs.quick)
    out = runs.quick.stdout
    assert "benchmark" in out and "max error" in out, describe(runs.quick)
    for name in CLI_BENCHMARKS:
        assert any(line.split()[:2] == [name, "pass"] for line in out.splitlines()), out


def test_report_schema(runs):
    from edem_cli import __version__

    report = _report(runs.root / "out")
    assert report["edem_version"] == __version__
    assert report["quick"] is True and report["passed"] is True
    assert [b["name"] for b in report["benchmarks"]] == list(CLI_BENCHMARKS)
    for bench in report["benchmarks"]:
        assert bench["passed"] is True
        assert isinstance(bench["tolerance"], float) and bench["tolerance"] > 0
        assert isinstance(bench["max_rel_error"], float)
        assert 0 <= bench["max_rel_error"] <= bench["tolerance"]
        assert bench["rows"], bench["name"]
        for row in bench["rows"]:
            assert ROW_KEYS[bench["name"]] <= set(row), row
    b_cases = {row["case"] for row in report["benchmarks"][1]["rows"]}
    assert b_cases == {"reduced_unmodified", "reduced_modified"}
    dem_tests = {row["test"] for row in report["benchmarks"][2]["rows"]}
    assert dem_tests == set(range(1, 9))


def test_figures_and_csvs_exist(runs):
    out = runs.root / "out"
    report = _report(out)
    for bench in report["benchmarks"]:
        for stem in FIGURES[bench["name"]]:
            assert (out / f"{stem}.png").read_bytes()[:8] == PNG, stem
            with open(out / f"{stem}.csv", newline="", encoding="utf-8") as handle:
                rows = list(csv.reader(handle))
            assert len(rows) > 2 and all(rows[0]), stem
            assert f"{stem}.png" in bench["files"] and f"{stem}.csv" in bench["files"]
        for name in bench["files"]:
            assert (out / name).is_file(), name
    assert (out / "a2_table1.csv").is_file()


def test_names_select_benchmarks_and_default_folder_is_runs_validate(runs):
    assert_ok(runs.only_b)
    report = _report(runs.root / "default" / "runs" / "validate")
    assert [b["name"] for b in report["benchmarks"]] == ["b"]


def test_unknown_name_is_bad_input(tmp_path):
    result = run_edem(tmp_path, "validate", "a1", "a3", "--out", "out")
    assert_bad_input(result, "'a3'", "a1, a2, b, dem")
    assert not (tmp_path / "out").exists()


def test_out_that_is_a_file_is_bad_input(tmp_path):
    (tmp_path / "taken").write_text("x")
    assert_bad_input(run_edem(tmp_path, "validate", "b", "--out", "taken"), "taken")


def test_a_failing_benchmark_exits_1(tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from edem_cli import cli
    from edem_cli.validation import report
    from edem_cli.validation.common import Result

    def fake(name, out, quick):
        return Result(name, name, name != "a2", 0.01, 0.5 if name == "a2" else 0.001, [], "fake")

    monkeypatch.setattr(report, "run_one", fake)
    result = CliRunner().invoke(cli.app, ["validate", "--out", str(tmp_path / "o")])
    assert result.exit_code == 1, result.output
    assert "FAIL" in result.output
    assert _report(tmp_path / "o")["passed"] is False
