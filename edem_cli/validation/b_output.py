"""Files of benchmark B besides its figures: the curves of Figs. 3 and 4 as CSV, and the case
files of the runs, so that each can be repeated with `edem run` (see b.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from edem_cli.validation.common import write_csv


def write_tables(out: Path, grid: np.ndarray, curves: dict, chis) -> list[str]:
    """b_fig3_unmodified.csv and b_fig4_modified.csv: t_hat and, per curve, delta_hat and
    v_hat on the common grid (the data of each figure)."""
    names = []
    for number, kind, extra in ((3, "unmodified", "uncharged"), (4, "modified", "B4 ODE")):
        columns = ["original", extra] + [f"reduced_{kind} chi={chi:g}" for chi in chis]
        header = ["t_hat"]
        for name in columns:
            tag = name.replace(" ", "_").replace("=", "")
            header += [f"delta_hat_{tag}", f"v_hat_{tag}"]
        data = [grid]
        for name in columns:
            data += [curves[name]["delta_hat"], curves[name]["v_hat"]]
        names.append(
            write_csv(out / f"b_fig{number}_{kind}.csv", header, np.column_stack(data).tolist())
        )
    return names


def write_cases(out: Path, chis, case_data) -> list[str]:
    """b_original.toml and, per chi, b_chi<chi>_modified.toml and b_chi<chi>_unmodified.toml,
    from b.py's case_data(chi, charge_scale=..., name=...). The unmodified file reproduces the
    run with charges times chi^(-1/5): edem's chi^(2/5) scaling then gives back the original
    Coulomb force exactly (F ~ q1 q2)."""
    from edem_cli.config.load import case_to_toml, validate_case

    def text(data: dict, note: str) -> str:
        body = case_to_toml(validate_case(data, "benchmark b"))
        return "".join(f"# {line}\n" for line in note.splitlines()) + body

    files = {
        "b_original.toml": text(
            case_data(1.0, name="validate_b_original"),
            "Benchmark B (edem validate b): original stiffness. "
            "Repeat with: edem run b_original.toml",
        )
    }
    for chi in chis:
        stem = f"b_chi{chi:g}"
        files[f"{stem}_modified.toml"] = text(
            case_data(chi, name=f"validate_{stem}_modified"),
            f"Benchmark B: reduced stiffness chi = {chi:g}; edem scales the "
            "electrostatic force by chi^(2/5) (draft eq. B6).",
        )
        files[f"{stem}_unmodified.toml"] = text(
            case_data(chi, charge_scale=chi**-0.2, name=f"validate_{stem}_unmodified"),
            f"Benchmark B: reduced stiffness chi = {chi:g}, electrostatic force NOT corrected.\n"
            "edem validate builds the modified case and sets Simulation.electric_force_scale "
            "= 1;\nthis file gets the same force from charges times chi^(-1/5) (F ~ q1 q2).",
        )
    for name, body in files.items():
        (out / name).write_text(body, encoding="utf-8")
    return list(files)
