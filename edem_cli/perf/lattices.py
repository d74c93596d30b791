"""Benchmark systems: particle lattices and a compressed random gas, as case dictionaries."""

from __future__ import annotations

import numpy as np

MATERIAL = {"name": "bench", "density": 2500.0, "youngs_modulus": 1e7, "poisson_ratio": 0.25}
DT = 1e-6


def _case(name, particles, box, steps=1):
    return {
        "name": name,
        "time": {"dt": DT, "steps": steps, "output_every": 1000000},
        "contact": {"restitution": 0.9, "friction": 0.3, "allow_initial_overlap": True},
        "material": [MATERIAL],
        "particle": particles,
        "domain": {"min": [0.0, 0.0, 0.0], "max": list(box), "periodic": [True, True, True]},
    }


def lattice_case(cells_per_side: int, semi_axes, spacing, seed: int = 1) -> dict:
    """Particles on a periodic lattice `spacing` (3,) m apart, all aligned, with small random
    velocities (1 cm/s) so that contacts change."""
    rng = np.random.default_rng(seed)
    n = cells_per_side
    grid = np.stack(np.meshgrid(*(np.arange(n),) * 3, indexing="ij"), -1).reshape(-1, 3)
    spacing = np.asarray(spacing, float)
    positions = (grid + 0.5) * spacing
    velocities = rng.normal(0.0, 0.01, positions.shape)
    particles = [
        {
            "material": "bench",
            "semi_axes": list(semi_axes),
            "position": p.tolist(),
            "velocity": v.tolist(),
        }
        for p, v in zip(positions, velocities)
    ]
    return _case(f"lattice{n}", particles, n * spacing)
