"""Single impacts of the DEM benchmarks, run by edem's own case validation, builder and
stepper (the code of `edem run`), with what the benchmarks measure.

Geometry of every impact: sphere 0 approaches along -z, either the wall z = 0 (normal +z)
or sphere 1 below it; the tangential direction is x and spins are about y. The tangential
velocity of sphere 0's contact point is then v_x - R omega_y (omega_y for the wall or a
fixed partner), so a positive "slip" means the contact point moves along +x.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from edem_cli.build import build
from edem_cli.config.load import validate_case
from edem_cli.stepper import Stepper

MAX_STEPS = 2_000_000


@dataclass(frozen=True)
class Material:
    name: str
    density: float  # kg/m^3
    youngs_modulus: float  # Pa
    poisson_ratio: float

    def as_case(self) -> dict:
        return {
            "name": self.name,
            "density": self.density,
            "youngs_modulus": self.youngs_modulus,
            "poisson_ratio": self.poisson_ratio,
        }

    def rigid(self) -> Material:
        """The same material 1000 times stiffer: the rigid plane of the benchmarks."""
        return Material(f"{self.name}_rigid", self.density, 1e3 * self.youngs_modulus,
                        self.poisson_ratio)  # fmt: skip


@dataclass
class Body:
    """One sphere: radius (m), centre height above the contact plane is set by the impact;
    velocity (m/s) and inertial angular velocity (rad/s) before the impact."""

    radius: float
    velocity: tuple[float, float, float]
    angular_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    fixed: bool = False


@dataclass
class Collision:
    """Measured: velocities and angular velocities before (0) and after (1) of each sphere,
    the overlap and normal force of the contact at every step while it lasted (and the
    step before and after), the time step, mass and moment of inertia of each sphere, and
    the radii, and the reduced mass, radius and moduli E*, G* of the contact."""

    v0: np.ndarray
    w0: np.ndarray
    v1: np.ndarray
    w1: np.ndarray
    times: np.ndarray
    overlap: np.ndarray
    normal_force: np.ndarray
    dt: float
    mass: np.ndarray
    inertia: np.ndarray
    radius: np.ndarray
    m_star: float
    r_star: float
    e_star: float
    g_star: float
    extra: dict = field(default_factory=dict)

    def first_touch(self) -> float:
        """Time (s) of the overlap's first zero crossing, linearly interpolated."""
        d, t = self.overlap, self.times
        k = int(np.flatnonzero(d > 0.0)[0])
        return float(t[k - 1] + (t[k] - t[k - 1]) * (-d[k - 1]) / (d[k] - d[k - 1]))

    def contact_duration(self) -> float:
        """Time (s) from the first touch to the overlap's last zero crossing (interpolated)."""
        d, t = self.overlap, self.times
        k = int(np.flatnonzero(d > 0.0)[-1])
        end = t[k] + (t[k + 1] - t[k]) * d[k] / (d[k] - d[k + 1])
        return float(end) - self.first_touch()


def case(
    sphere: Material,
    bodies: list[Body],
    restitution: float,
    friction: float,
    wall: Material | None = None,
    gap: float = 1e-3,
) -> dict:
    """The case file data of one impact. Sphere 0 starts a gap (in its radii) above the
    wall (wall given) or above sphere 1 (centred at the origin); dt "auto"."""
    first = bodies[0]
    particles = []
    if wall is None:
        below = bodies[1]
        height = below.radius + first.radius * (1.0 + gap)
        particles.append(_particle(first, sphere, height))
        particles.append(_particle(below, sphere, 0.0))
    else:
        particles.append(_particle(first, sphere, first.radius * (1.0 + gap)))
    materials = [sphere.as_case()] + ([wall.as_case()] if wall is not None else [])
    data = {
        "name": "validate_dem",
        "time": {"dt": "auto", "steps": 1, "output_every": 1},
        "field": {"gravity": [0.0, 0.0, 0.0]},
        "contact": {"restitution": restitution, "friction": friction},
        "material": materials,
        "particle": particles,
    }
    if wall is not None:
        data["wall"] = [{"point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0],
                         "material": wall.name}]  # fmt: skip
    return data


def _particle(body: Body, material: Material, height: float) -> dict:
    entry = {
        "material": material.name,
        "semi_axes": [body.radius] * 3,
        "position": [0.0, 0.0, height],
    }
    if body.fixed:
        entry["fixed"] = True
    else:
        entry["velocity"] = list(body.velocity)
        entry["angular_velocity"] = list(body.angular_velocity)
    return entry


def collide(data: dict) -> Collision:
    """Run one impact from its case data until the contact has ended."""
    state, sim = build(validate_case(data, "validate dem"))
    stepper = Stepper(state, sim)
    stepper.evaluate_forces()
    on_wall = state.count == 1
    radius = state.semi_axes[:, 0]
    v0, w0 = state.velocity.copy(), state.angular_velocity_inertial().copy()
    overlaps, forces, touched = [], [], False

    def record() -> float:
        if on_wall:
            overlap = radius[0] - state.position[0, 2]
            normal = np.array([0.0, 0.0, 1.0])
        else:
            offset = state.position[0] - state.position[1]
            distance = float(np.sqrt(offset @ offset))
            overlap = radius[0] + radius[1] - distance
            normal = offset / distance
        overlaps.append(overlap)
        forces.append(float(state.force_contact[0] @ normal))
        return overlap

    if record() > 0.0:
        raise ValueError("the impact starts in contact; give a positive gap")
    for _ in range(MAX_STEPS):
        stepper.step()
        if record() > 0.0:
            touched = True
        elif touched:
            break
    else:
        raise RuntimeError("the impact did not end")
    inside = np.flatnonzero(np.asarray(overlaps) > 0.0)
    keep = slice(inside[0] - 1, inside[-1] + 2)
    mass = state.mass.copy()
    partner = 1 if not on_wall else None
    m_star = mass[0] if partner is None or sim.driven[1] else 1.0 / (1.0 / mass[0] + 1.0 / mass[1])
    r_star = radius[0] if partner is None else radius[0] * radius[1] / (radius[0] + radius[1])
    mi = state.material[0]
    mj = sim.wall_material[0] if on_wall else state.material[1]
    steps = np.arange(len(overlaps))
    return Collision(
        v0, w0, state.velocity.copy(), state.angular_velocity_inertial().copy(),
        steps[keep] * sim.dt, np.asarray(overlaps)[keep], np.asarray(forces)[keep], sim.dt,
        mass, 0.4 * mass * radius**2, radius.copy(), float(m_star), float(r_star),
        float(sim.e_star[mi, mj]), float(sim.g_star[mi, mj]),
    )  # fmt: skip
