"""The figure of a sweep: one summary column of sweep.csv against one swept key, a line per
value of the other swept keys, for the runs that are done (`--plot`)."""

from __future__ import annotations

import math
from pathlib import Path

from edem_cli.errors import CaseError
from edem_cli.io.atomic import write_atomically
from edem_cli.sweep.summary import read_summary


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def _follows(rows: list[list[str]], x: int, key: int) -> bool:
    """Whether column `key` is a function of column `x` over the rows."""
    seen: dict[str, str] = {}
    return all(seen.setdefault(row[x], row[key]) == row[key] for row in rows)


def plot_sweep(out: Path, column: str, against: str | None, swept: list[str]) -> Path:
    """Write DIR/sweep_<column>.png: `column` against `against` (default the first swept
    key), one line per combination of the other swept keys."""
    header, table = read_summary(out)
    against = against or (swept[0] if swept else None)
    for name, role in ((column, "--plot"), (against, "--plot-against")):
        if name not in header:
            raise CaseError(
                f"{role} {name!r}: sweep.csv has no such column; its columns are "
                f"{', '.join(header)}"
            )
    x, y = header.index(against), header.index(column)
    status = header.index("status")
    done = [row for row in table if row[status] == "done"]
    # Keys that vary with the x key (zipped with it) do not split the lines.
    others = [
        header.index(key)
        for key in swept
        if key != against and key in header and not _follows(done, x, header.index(key))
    ]
    lines: dict[tuple, list[tuple[float, float]]] = {}
    for row in done:
        if not math.isnan(_number(row[x]) + _number(row[y])):
            lines.setdefault(tuple(row[j] for j in others), []).append(
                (_number(row[x]), _number(row[y]))
            )
    if not lines:
        raise CaseError(f"{str(out)!r}: no run of the sweep is done yet; nothing to plot")
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot

    figure, axes = pyplot.subplots(figsize=(6, 4))
    for label, points in sorted(lines.items()):
        points.sort()
        text = ", ".join(f"{header[j]} = {v}" for j, v in zip(others, label, strict=True))
        axes.plot(*zip(*points, strict=True), "o-", label=text or None)
    xs = [x for points in lines.values() for x, _ in points]
    ys = [y for points in lines.values() for _, y in points]
    from matplotlib.ticker import NullFormatter

    for values, scale, axis in (
        (xs, axes.set_xscale, axes.xaxis),
        (ys, axes.set_yscale, axes.yaxis),
    ):
        if min(values) > 0 and max(values) >= 5 * min(values):  # a wide span: log axis
            scale("log")
            axis.set_minor_formatter(NullFormatter())
    axes.set_xlabel(against)
    axes.set_ylabel(column)
    axes.grid(alpha=0.3)
    if any(label for label in lines):
        axes.legend(fontsize=8)
    figure.tight_layout()
    path = out / f"sweep_{column}.png"
    write_atomically(path, lambda temporary: figure.savefig(temporary, dpi=110, format="png"))
    pyplot.close(figure)
    return path
