"""Electrostatics stage: forces and torques from free and induced surface charges (edem_cli.bem).

The stage owns state.force_electric and state.torque_electric and returns the electrostatic
energy (J). It solves at step 0 and then when the adaptive rule finds the bodies have moved
enough to change a force by the force tolerance (bem/resolve.py), or every `update_every`
steps when that is set; in between the forces, torques and energy of the last solve are held.
It counts solves, GMRES iterations, patches and solve time for the run log (`frame_report`).
When `[contact] stiffness_scale` = chi < 1, every electrostatic force, torque and energy is
multiplied by chi^(2/5) (draft eq. B6, docs/physics.md section 7), at all separations: that
keeps the dimensionless electrostatic force of a contact unchanged, while far from contact the
long-range force is weaker by the same factor than with the original charges (the approach from
afar takes longer).
"""

from __future__ import annotations

import numpy as np

from edem_cli.bem.resolve import ResolveRule
from edem_cli.constants import VACUUM_PERMITTIVITY
from edem_cli.errors import SimulationDiverged
from edem_cli.mesh.cache import mesh_cache_dir
from edem_cli.simulation import Simulation
from edem_cli.state import ParticleState
from edem_cli.stop import never

FORCE_FLOOR = 1e-6
"""The adaptive rule's force floor, as a fraction of natural_force."""


def natural_force(charge: np.ndarray, radius: np.ndarray, eps: float, field: float) -> float:
    """The system's natural electric force scale (N): the largest of |q| E, q^2/(4 pi eps R^2)
    and eps E^2 R^2 over the bodies (charges q C, bounding radii R m, field E V/m)."""
    if charge.size == 0:
        return 0.0
    return float(
        max(
            np.max(np.abs(charge) * field),
            np.max(charge**2 / (4.0 * np.pi * eps * radius**2)),
            np.max(eps * field**2 * radius**2),
        )
    )


class ElectrostaticStage:
    def __init__(
        self,
        state: ParticleState,
        sim: Simulation,
        held: dict[str, np.ndarray] | None = None,
        check=never,
    ):
        config = sim.case.electrostatics
        self.update_every = config.update_every
        self.scale = sim.electric_force_scale
        self.write_surface_charge = config.write_surface_charge
        self.solver = None
        self.rule: ResolveRule | None = None
        self.energy = 0.0
        self.solved_step = -1
        self._zeroed = False
        self.counts = FrameCounts()
        if config.enabled:
            from edem_cli.bem.induced_charge import InducedCharge

            self.solver = InducedCharge(
                state.semi_axes,
                state.charge,
                state.permittivity,
                sim.case.medium.permittivity,
                sim.external_field,
                config.patches_per_unit_sphere,
                config.tolerance,
                config.backend,
                config.local_refinement,
                mesh_cache_dir(),
                config.contact_gap,
                check,
            )
        if self.solver is not None and self.update_every is None:
            bodies = self.solver.bodies
            taking_part = np.concatenate((bodies.meshed, bodies.point))
            self.rule = ResolveRule(
                config.force_tolerance,
                taking_part,
                state.semi_axes,
                config.contact_gap,
                FORCE_FLOOR
                * self.scale
                * natural_force(
                    state.charge[taking_part],
                    state.semi_axes[taking_part].max(axis=1),
                    VACUUM_PERMITTIVITY * sim.case.medium.permittivity,
                    float(np.linalg.norm(sim.external_field)),
                ),
            )
        if held and self.solver is not None:
            self.restore(held)

    def restore(self, held: dict[str, np.ndarray]) -> None:
        """Take back the state of `arrays()` (a checkpoint's, or a rewind's)."""
        self.solver.restore(held)
        if self.rule is not None:
            self.rule.restore(held)
        self.energy = float(held["energy"][0])
        self.solved_step = int(held["solved_step"][0])

    def apply(self, state: ParticleState, step: int) -> float:
        """Set electric forces (N) and torques (N m) for the current positions, those of step
        `step`; return the energy. Solves when due (module docstring)."""
        if self.solver is None or not self.solver.active:
            if not self._zeroed:
                state.force_electric[:] = 0.0
                state.torque_electric[:] = 0.0
                self._zeroed = True
            return 0.0
        if self.solved_step == step or not self._due(state, step):
            return self.energy
        solution = self.solver.solve(state.position, state.quaternion)
        self.counts.add(solution)
        if not solution.report.converged:
            raise SimulationDiverged(
                f"the induced-charge solve did not converge at step {step} (relative "
                f"residual {solution.report.residual:.2e} after {solution.report.iterations} "
                "GMRES iterations); bodies may overlap too deeply. The last checkpoint is "
                "kept.",
                detail="induced-charge solve did not converge",
            )
        if self.rule is not None:
            change = self.rule.solved(
                state.position,
                state.quaternion,
                (state.force_electric, state.torque_electric),
                (solution.force * self.scale, solution.torque * self.scale),
            )
            self.counts.note_change(change)
        np.multiply(solution.force, self.scale, out=state.force_electric)
        np.multiply(solution.torque, self.scale, out=state.torque_electric)
        self.energy = solution.energy * self.scale
        self.solved_step = step
        return self.energy

    def _due(self, state: ParticleState, step: int) -> bool:
        if self.solved_step < 0:
            return True
        if self.rule is None:
            return step % self.update_every == 0
        return self.rule.due(state.position, state.quaternion)

    def frame_report(self) -> str | None:
        """One line for the run log on the solves since the last report (None if there
        were none), and restart the counts."""
        if self.solver is None or not self.solver.active:
            return None
        line = self.counts.line(self.rule)
        self.counts = FrameCounts()
        return line

    def surface(self) -> dict[str, np.ndarray] | None:
        """The static surface datasets of the trajectory (io/trajectory.py), or None unless
        write_surface_charge is set."""
        if (
            self.solver is None
            or not self.write_surface_charge
            or self.solver.bodies.coarse_count == 0
        ):
            return None
        bodies = self.solver.bodies
        out = {
            "particle": bodies.meshed,
            "mesh": bodies.shape,
            "scale": bodies.scale,
            "patch_start": bodies.coarse_start,
        }
        for k, mesh in enumerate(bodies.meshes):
            out[f"mesh_{k}/vertices"] = np.asarray(mesh.vertices)
            out[f"mesh_{k}/triangles"] = np.asarray(mesh.triangles)
        return out

    def surface_charge(self) -> np.ndarray | None:
        """(C,) total charge density (C/m^2) of every coarse patch at the last solve."""
        if (
            self.solver is None
            or not self.write_surface_charge
            or self.solver.bodies.coarse_count == 0
        ):
            return None
        return self.solver.coarse_free_density() + self.solver.neutral_bound_density

    def arrays(self) -> dict[str, np.ndarray]:
        """What a checkpoint keeps: the warm start, the held energy and the step it was
        solved at (the held forces are in the state)."""
        if self.solver is None:
            return {}
        return {
            **self.solver.warm_state(),
            **(self.rule.arrays() if self.rule is not None else {}),
            "energy": np.array([self.energy]),
            "solved_step": np.array([self.solved_step]),
        }


class FrameCounts:
    """Solves, GMRES iterations, the largest patch count, solve time and the largest held-force
    change (bem/resolve.py) since the last log line."""

    def __init__(self):
        self.solves = self.iterations = self.patches = 0
        self.seconds = 0.0
        self.change = np.nan

    def add(self, solution) -> None:
        self.solves += 1
        self.iterations += solution.report.iterations
        self.patches = max(self.patches, solution.patches.count)
        self.seconds += solution.seconds

    def note_change(self, change: float) -> None:
        if np.isfinite(change):
            self.change = change if np.isnan(self.change) else max(self.change, change)

    def line(self, rule: ResolveRule | None) -> str:
        text = (
            f"electrostatics: {self.solves} solves, {self.iterations} GMRES iterations, "
            f"{self.patches} patches, {self.seconds:.3g} s solving"
        )
        if rule is not None:
            change = "-" if np.isnan(self.change) else f"{self.change:.2e}"
            text += f", held-force change {change}, motion limit {rule.limit:.3g}"
        return text
