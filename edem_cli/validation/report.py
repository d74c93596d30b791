"""Run the benchmarks, write report.json, format the terminal table (`edem validate`).

report.json: {"edem_version", "quick", "passed", "seconds", "created", "benchmarks": [entry]}
with entry = Result.as_json(): "name", "passed", "tolerance", "max_rel_error", "rows" (the
contract keys, the README, "Validation") and "title", "headline", "seconds", "files",
"details". A benchmark that raises is reported as failed with its error (and the traceback in
<name>_error.txt) and the others still run.
"""

from __future__ import annotations

import importlib
import json
import os
import time
import traceback
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from pathlib import Path

from edem_cli import __version__
from edem_cli.validation import NAMES
from edem_cli.validation.common import Result


def run_one(name: str, out: Path, quick: bool) -> Result:
    """Run benchmark `name` (a module of this package) into `out`; never raises for a
    failure inside the benchmark."""
    module = importlib.import_module(f"edem_cli.validation.{name}")
    start = time.perf_counter()
    try:
        return module.run(out, quick=quick)
    except Exception as exc:  # reported, not raised: the other benchmarks still run
        trace = traceback.format_exc()
        (out / f"{name}_error.txt").write_text(trace, encoding="utf-8")
        return Result(
            name,
            name,
            False,
            float(getattr(module, "TOLERANCE", float("nan"))),
            float("nan"),
            [],
            f"error: {type(exc).__name__}: {exc}",
            {"error": trace},
            [f"{name}_error.txt"],
            time.perf_counter() - start,
        )


def run_all(
    names: Sequence[str], out: Path, quick: bool, done: Callable[[Result], None] | None = None
) -> list[Result]:
    """Run the named benchmarks (in NAMES order), calling done(result) after each."""
    out.mkdir(parents=True, exist_ok=True)
    results = []
    for name in [n for n in NAMES if n in names]:
        result = run_one(name, out, quick)
        results.append(result)
        if done is not None:
            done(result)
    return results


def write_report(out: Path, results: list[Result], quick: bool, seconds: float) -> Path:
    """report.json in `out`, written atomically (temporary file, then os.replace)."""
    report = {
        "edem_version": __version__,
        "quick": quick,
        "passed": all(r.passed for r in results),
        "seconds": round(seconds, 3),
        "created": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "benchmarks": [r.as_json() for r in results],
    }
    path = out / "report.json"
    temporary = out / ".report.json.tmp"
    temporary.write_text(json.dumps(report, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    os.replace(temporary, path)
    return path


def _percent(value: float) -> str:
    return "-" if value != value else f"{100 * value:.3g}%"


def table(results: list[Result]) -> str:
    """The terminal summary: one line per benchmark, then its headline indented."""
    lines = [f"{'benchmark':<10}{'result':<8}{'max error':>10}{'tolerance':>11}{'time':>9}"]
    for r in results:
        lines.append(
            f"{r.name:<10}{'pass' if r.passed else 'FAIL':<8}"
            f"{_percent(r.max_rel_error):>10}{_percent(r.tolerance):>11}"
            f"{r.seconds:>8.1f}s"
        )
        lines.append(f"    {r.title}: {r.headline}")
    return "\n".join(lines)
