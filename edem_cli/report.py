"""The text report of `edem check`: a case resolved, and its derived quantities."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from edem_cli.build import build
from edem_cli.config.load import case_to_toml, load_case
from edem_cli.io.trajectory import ENERGY_NAMES, VECTOR_FIELDS


def _range(values: np.ndarray, unit: str) -> str:
    lo, hi = float(values.min()), float(values.max())
    text = f"{lo:.4g} {unit}" if lo == hi else f"{lo:.4g} .. {hi:.4g} {unit}"
    return text.rstrip()


def _bytes(count: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if count < 1024 or unit == "TiB":
            return f"{count:.1f} {unit}"
        count /= 1024


def _patch_count(case, state) -> int:
    """Coarse patches of all meshed bodies (before local refinement)."""
    from edem_cli.bem.layout import coarse_patch_count

    return coarse_patch_count(
        state.semi_axes,
        state.charge,
        state.permittivity,
        case.medium.permittivity,
        case.electrostatics.patches_per_unit_sphere,
    )


def _electrostatics_line(case, state) -> str:
    """Who takes part in the induced-charge solve, the coarse patch count and the backend."""
    config = case.electrostatics
    if not config.enabled:
        return "off"
    from edem_cli.bem.layout import participants
    from edem_cli.bem.registry import resolved_backend

    patches = _patch_count(case, state)
    meshed, point = participants(
        state.semi_axes, state.charge, state.permittivity, case.medium.permittivity
    )
    backend = resolved_backend(config.backend, patches + point.size)
    return (
        f"{meshed.size} meshed bodies ({patches} patches before local refinement), "
        f"{point.size} point charges; backend {backend}, "
        + (
            f"solve every {config.update_every} steps"
            if config.update_every is not None
            else f"adaptive re-solve (force tolerance {config.force_tolerance:g})"
        )
    )


def _restitutions(case) -> np.ndarray:
    """Every restitution the case sets ([contact] and [[interaction]])."""
    given = [i.restitution for i in case.interaction if i.restitution is not None]
    return np.array([case.contact.restitution, *given])


def check_report(case_path: Path, overrides: list[str]) -> str:
    """The resolved case (TOML) followed by derived quantities."""
    case, _ = load_case(case_path, overrides)
    state, sim = build(case)
    n = state.count
    frames = (
        1 + sim.steps // case.time.output_every + (1 if sim.steps % case.time.output_every else 0)
    )
    per_frame = n * (3 * len(VECTOR_FIELDS) + 4 + 9) * 8 + 16 + 8 * len(ENERGY_NAMES)
    if case.electrostatics.enabled and case.electrostatics.write_surface_charge:
        per_frame += 8 * _patch_count(case, state)
    state_bytes = sum(a.nbytes for a in state.arrays().values())
    counts = np.bincount(state.material, minlength=len(case.material))
    dt_source = "auto" if case.time.dt == "auto" else "given"
    lines = [
        "# resolved case",
        case_to_toml(case).rstrip(),
        "",
        "# derived quantities",
        f"particles            {n} ("
        + ", ".join(f"{m.name}: {c}" for m, c in zip(case.material, counts))
        + ")",
        f"mass                 {_range(state.mass, 'kg')} (total {state.mass.sum():.4g} kg)",
        f"principal inertia    {_range(state.inertia, 'kg m^2')}",
        f"semi-axes            {_range(state.semi_axes, 'm')}",
        f"charge               {_range(state.charge, 'C')} (total {state.charge.sum():.4g} C)",
        f"fixed or driven      {int(sim.driven.sum())}",
        f"contact damping      alpha {_range(sim.damping, '')} for restitution "
        f"{_range(_restitutions(case), '')} (no tensile force; docs/physics.md 4.2)",
        f"safe time step       {sim.safe_dt:.4g} s (the smaller of 1/20 of the Rayleigh time "
        "and 1/50 of the Hertz contact time at the expected impact speed, less for damped "
        "contacts)",
        f"time step            {sim.dt:.4g} s ({dt_source})"
        + ("  WARNING: above the safe time step" if sim.dt > sim.safe_dt else ""),
        f"steps                {sim.steps} (simulated time {sim.steps * sim.dt:.4g} s)",
        f"frames               {frames} (every {case.time.output_every} steps, plus step 0 "
        "and the last)",
        f"trajectory size      about {_bytes(frames * per_frame)}",
        f"state memory         about {_bytes(state_bytes)}",
        f"electrostatics       {_electrostatics_line(case, state)}",
        f"walls                {len(case.wall)}",
        "domain               "
        + (
            "none"
            if case.domain is None
            else f"{list(case.domain.min)} .. {list(case.domain.max)}, periodic "
            f"{list(case.domain.periodic)}"
        ),
    ]
    return "\n".join(lines)
