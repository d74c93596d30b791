"""The particle state: one struct of float64 arrays (docs/architecture.md, rule 2)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from edem_cli.kernels.quaternion import rotation_matrices, to_inertial


@dataclass
class ParticleState:
    """Everything that describes N particles at one step. SI units; inertial frame unless
    noted. Dynamic arrays change every step; static ones are fixed by the case.

    Dynamic:
        position (N, 3) m: centroid.
        quaternion (N, 4): (x, y, z, w), scalar last, |q| = 1; R(q) is the passive
            inertial-to-particle rotation, x_p = R (x_in - x_c) (docs/physics.md section 1).
        velocity (N, 3) m/s.
        omega_body (N, 3) rad/s: angular velocity in the PARTICLE frame (Omega of draft
            eq. 2.6); the inertial one is R^T Omega (`angular_velocity_inertial`).
        force_contact, force_electric (N, 3) N: forces at the current positions.
        torque_contact, torque_electric (N, 3) N m: torques about the centroid.
    Static:
        semi_axes (N, 3) m: (a, b, c) along the particle-frame axes.
        mass (N,) kg; inertia (N, 3) kg m^2: principal moments, particle frame.
        charge (N,) C: free charge.
        permittivity (N,): relative permittivity of the particle's material.
        material (N,) int64: index into the case's [[material]] list.
    Clock:
        step: steps taken since step 0.
    """

    position: np.ndarray
    quaternion: np.ndarray
    velocity: np.ndarray
    omega_body: np.ndarray
    force_contact: np.ndarray
    force_electric: np.ndarray
    torque_contact: np.ndarray
    torque_electric: np.ndarray
    semi_axes: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    charge: np.ndarray
    permittivity: np.ndarray
    material: np.ndarray
    step: int = 0

    @property
    def count(self) -> int:
        return self.position.shape[0]

    def arrays(self) -> dict[str, np.ndarray]:
        """Every array field by name (the checkpoint's content)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "step"}

    def rotation_matrices(self) -> np.ndarray:
        """(N, 3, 3) passive rotations R(q)."""
        return rotation_matrices(self.quaternion)

    def angular_velocity_inertial(self) -> np.ndarray:
        """omega_in = R^T Omega (N, 3) rad/s."""
        return to_inertial(self.quaternion, self.omega_body)

    def kinetic_energy_translational(self) -> float:
        """sum m |v|^2 / 2 (J)."""
        return float(0.5 * np.sum(self.mass * np.sum(self.velocity**2, axis=1)))

    def kinetic_energy_rotational(self) -> float:
        """sum_k I_k Omega_k^2 / 2 (J), particle frame."""
        return float(0.5 * np.sum(self.inertia * self.omega_body**2))

    def gravitational_energy(self, gravity: np.ndarray) -> float:
        """-sum m g . x (J), zero at the origin."""
        return float(-np.sum(self.mass * (self.position @ gravity)))

    def is_finite(self) -> np.ndarray:
        """Mask (N,) of particles whose dynamic state is all finite."""
        ok = np.ones(self.count, dtype=bool)
        for name in (
            "position",
            "quaternion",
            "velocity",
            "omega_body",
            "force_contact",
            "force_electric",
            "torque_contact",
            "torque_electric",
        ):
            ok &= np.isfinite(getattr(self, name)).all(axis=1)
        return ok
