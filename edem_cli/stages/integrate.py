"""Integrate stage: velocity Verlet with the NO_SQUISH-style rotation of kernels.integrate."""

from __future__ import annotations

import numpy as np

from edem_cli.build import Simulation
from edem_cli.kernels import integrate as kernels
from edem_cli.stages import PARALLEL_FROM
from edem_cli.state import ParticleState



def _kick(state: ParticleState, sim: Simulation, h: float, force: np.ndarray,
          torque: np.ndarray) -> None:
    kick = kernels.kick_parallel if state.count >= PARALLEL_FROM else kernels.kick
    kick(h, state.velocity, state.omega_body, state.quaternion, force, torque, state.mass,
         state.inertia, sim.gravity)


def open_step(state: ParticleState, sim: Simulation, force: np.ndarray,
              torque: np.ndarray) -> None:
    """First half of a step: half-kick with the total force and torque at step n, then drift
    over dt."""
    _kick(state, sim, 0.5 * sim.dt, force, torque)
    drift = kernels.drift_parallel if state.count >= PARALLEL_FROM else kernels.drift
    drift(sim.dt, state.position, state.quaternion, state.velocity, state.omega_body,
          state.inertia)


def close_step(state: ParticleState, sim: Simulation, force: np.ndarray,
               torque: np.ndarray) -> None:
    """Second half of a step: half-kick with the totals at step n + 1; the clock advances."""
    _kick(state, sim, 0.5 * sim.dt, force, torque)
    state.step += 1
