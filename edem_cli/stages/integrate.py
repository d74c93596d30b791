"""Integrate stage: velocity Verlet with the NO_SQUISH-style rotation of kernels.integrate."""

from __future__ import annotations

from edem_cli.build import Simulation
from edem_cli.kernels import integrate as kernels
from edem_cli.state import ParticleState


def _kick(state: ParticleState, sim: Simulation, h: float) -> None:
    force = state.force_contact + state.force_electric
    torque = state.torque_contact + state.torque_electric
    kernels.kick(h, state.velocity, state.omega_body, state.quaternion, force, torque,
                 state.mass, state.inertia, sim.gravity)


def open_step(state: ParticleState, sim: Simulation) -> None:
    """First half of a step: half-kick with the forces at step n, then drift over dt."""
    _kick(state, sim, 0.5 * sim.dt)
    kernels.drift(sim.dt, state.position, state.quaternion, state.velocity, state.omega_body,
                  state.inertia)


def close_step(state: ParticleState, sim: Simulation) -> None:
    """Second half of a step: half-kick with the forces at step n + 1; the clock advances."""
    _kick(state, sim, 0.5 * sim.dt)
    state.step += 1
