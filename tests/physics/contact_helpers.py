"""Small builders for contact tests: a case dict -> (state, sim, stepper)."""

from __future__ import annotations

import copy

from edem_cli.build import build
from edem_cli.config import validate_case
from edem_cli.stepper import Stepper

GLASS = {"name": "glass", "density": 2500.0, "youngs_modulus": 1e7, "poisson_ratio": 0.25}


def make_case(
    particles: list[dict],
    *,
    dt: float | str = "auto",
    steps: int = 1,
    restitution: float = 0.9,
    friction: float = 0.3,
    materials=None,
    walls=(),
    gravity=(0.0, 0.0, 0.0),
    friction_model: str = "spring",
    domain=None,
    allow_initial_overlap: bool = False,
    stiffness_scale: float = 1.0,
) -> dict:
    data = {
        "name": "test",
        "time": {"dt": dt, "steps": steps, "output_every": 1},
        "field": {"gravity": list(gravity)},
        "contact": {
            "restitution": restitution,
            "friction": friction,
            "friction_model": friction_model,
            "allow_initial_overlap": allow_initial_overlap,
            "stiffness_scale": stiffness_scale,
        },
        "material": copy.deepcopy(materials or [GLASS]),
        "particle": [dict({"material": "glass"}, **p) for p in particles],
        "wall": [dict({"material": "glass"}, **w) for w in walls],
    }
    if domain is not None:
        data["domain"] = domain
    return data


def make_stepper(data: dict) -> Stepper:
    state, sim = build(validate_case(data, "test"))
    stepper = Stepper(state, sim)
    stepper.evaluate_forces()
    return stepper
