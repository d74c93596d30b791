"""The thermo lines of a run's log.txt: written at every trajectory frame (runner.py), read
back by `edem plot` (plot.py).

    step 4000: t = 0.00325 s, kinetic 1.39e-07 J, 152 contacts, largest overlap 0.81% of the
    smaller semi-axis, 7878 steps/s; electrostatics: 3 solves, 41 GMRES iterations, 2868
    patches, 1.92 s solving, ...

(one line; the electrostatics part only when there were solves since the last frame). The
largest overlap is the deepest particle-particle overlap over the pair's smaller smallest
semi-axis; the pace and the solves count since the previous line.
"""

from __future__ import annotations

import re
import time as clock

import numpy as np

LINE = re.compile(
    r"step (?P<step>\d+): t = (?P<time>\S+) s, kinetic (?P<kinetic>\S+) J, "
    r"(?P<contacts>\d+) contacts, largest overlap (?P<overlap>\S+)% of the smaller "
    r"semi-axis, (?P<pace>\S+) steps/s"
    r"(?:; electrostatics: (?P<solves>\d+) solves, (?P<iterations>\d+) GMRES iterations, "
    r"\d+ patches, (?P<seconds>\S+) s solving)?"
)
COLUMNS = ("step", "time", "kinetic", "contacts", "overlap", "pace", "solves", "iterations",
           "seconds")  # fmt: skip
"""What parse() returns: step, time (s), kinetic energy (J), touching pairs, largest overlap
(fraction), steps/s, solves, GMRES iterations and seconds solving since the previous line."""


class ThermoLine:
    """Makes the thermo line of the current state of a Stepper; counts the pace from the
    previous call (or the run's first step)."""

    def __init__(self, step: int):
        self.since = (step, clock.perf_counter())

    def __call__(self, stepper) -> str:
        state, contact = stepper.state, stepper.contact
        energies = stepper.energies()
        kinetic = energies["kinetic_translational"] + energies["kinetic_rotational"]
        now = clock.perf_counter()
        steps, seconds = state.step - self.since[0], now - self.since[1]
        self.since = (state.step, now)
        pace = f"{steps / seconds:.4g}" if steps and seconds > 0 else "-"
        line = (
            f"step {state.step}: t = {state.step * stepper.sim.dt:.6g} s, kinetic "
            f"{kinetic:.6g} J, {contact.touching_pairs()} contacts, largest overlap "
            f"{100 * contact.largest_overlap_fraction:.3g}% of the smaller semi-axis, "
            f"{pace} steps/s"
        )
        report = stepper.electrostatics.frame_report()
        return line if report is None else f"{line}; {report}"


def _number(text: str | None) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return np.nan


def parse(text: str) -> dict[str, np.ndarray]:
    """The thermo lines of a log as COLUMNS arrays, one entry per step in step order; a step
    logged twice (a run killed after it and resumed from an earlier checkpoint) keeps its
    last line. Absent values (no solves, no pace) are NaN."""
    rows: dict[int, dict[str, float]] = {}
    for line in text.splitlines():
        match = LINE.search(line)
        if match is None:
            continue
        row = {name: _number(match[name]) for name in COLUMNS}
        row["overlap"] /= 100.0
        if match["solves"] is None:
            row["solves"] = row["iterations"] = row["seconds"] = 0.0
        rows[int(match["step"])] = row
    steps = sorted(rows)
    return {name: np.array([rows[s][name] for s in steps], dtype=float) for name in COLUMNS}
