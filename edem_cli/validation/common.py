"""What every benchmark returns, and the file helpers they share (CSV, figures).

A benchmark's `run(out, quick)` writes its CSVs and PNG figures into `out` and returns a
Result; report.py turns the results into report.json and the terminal table.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Result:
    """One benchmark's outcome.

    name "a1" | "a2" | "b"; passed: every graded row within its bound; tolerance: the headline
    bound; max_rel_error: the largest headline error (see each module for its definition);
    rows: the graded rows of report.json; details: everything else worth keeping (parameters,
    ungraded series, timings); files: paths written, relative to the output folder;
    headline: one line for the terminal table."""

    name: str
    title: str
    passed: bool
    tolerance: float
    max_rel_error: float
    rows: list[dict]
    headline: str
    details: dict = field(default_factory=dict)
    files: list[str] = field(default_factory=list)
    seconds: float = 0.0

    def as_json(self) -> dict:
        """The report.json entry: the contract keys first, then the extras."""
        return {
            "name": self.name,
            "passed": bool(self.passed),
            "tolerance": _number(float(self.tolerance)),
            "max_rel_error": _number(float(self.max_rel_error)),
            "rows": [{k: _number(v) for k, v in row.items()} for row in self.rows],
            "title": self.title,
            "headline": self.headline,
            "seconds": round(self.seconds, 3),
            "files": list(self.files),
            "details": _plain(self.details),
        }


def _number(value):
    """JSON-safe scalar: numpy numbers as Python numbers, NaN and infinity as None."""
    if hasattr(value, "item"):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _plain(value):
    """Nested dicts, lists and numpy arrays as JSON-safe Python values."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    return _number(value)


def write_csv(path: Path, header: Sequence[str], rows: Iterable[Sequence]) -> str:
    """Write a CSV (floats with 10 significant digits, None as empty); return its name."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        for row in rows:
            writer.writerow(
                [
                    "" if v is None else (f"{v:.10g}" if isinstance(v, float) else v)
                    for v in (_number(x) for x in row)
                ]
            )
    return path.name


def new_figure(panels: int, width: float = 5.2, height: float = 4.0):
    """A headless (Agg) matplotlib figure with `panels` side-by-side axes."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, panels, figsize=(width * panels, height), squeeze=False)
    return fig, list(axes[0])


def save_figure(fig, path: Path) -> str:
    """Save a figure as PNG (150 dpi), close it, return its name."""
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)
    return path.name


def panel_label(ax, text: str) -> None:
    """'(a)', '(b)' as the panel's left-aligned title."""
    ax.set_title(text, loc="left", fontsize=11)


def electrostatics_defaults():
    """The [electrostatics] defaults of a case file: the settings `edem run` solves with."""
    from edem_cli.config.models import Electrostatics

    return Electrostatics()
