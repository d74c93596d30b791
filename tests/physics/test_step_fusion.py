"""The fused particle pass: advance(k) is k steps bit for bit, and threads change no bits."""

import numpy as np

from edem_cli.bench.lattices import lattice_case
from edem_cli.build import build
from edem_cli.config import validate_case
from edem_cli.kernels import contact_pairs
from edem_cli.kernels import step as step_kernels
from edem_cli.stages import PARALLEL_FROM
from edem_cli.stepper import Stepper

CELLS = 13
assert CELLS**3 > PARALLEL_FROM  # the parallel kernels run


def _lattice_with_walls():
    """13^3 = 2197 aligned ellipsoids (1.0, 0.5, 0.5) mm on the benchmark's overlapping
    lattice with random velocities, periodic in x and y, between a floor and a ceiling that
    touch the outer layers, under gravity: pairs, walls, friction and rotation all act."""
    data = lattice_case(CELLS, (1e-3, 5e-4, 5e-4), (1.96e-3, 0.98e-3, 0.98e-3))
    top = CELLS * 0.98e-3
    data["domain"]["periodic"] = [True, True, False]
    data["field"] = {"gravity": [0.0, 0.0, -9.81]}
    data["wall"] = [{"point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0],
                     "material": "bench"},
                    {"point": [0.0, 0.0, top], "normal": [0.0, 0.0, -1.0],
                     "material": "bench"}]
    state, sim = build(validate_case(data, "test"))
    stepper = Stepper(state, sim)
    stepper.evaluate_forces()
    return stepper


def _dynamic_arrays(stepper):
    state, contacts = stepper.state, stepper.contacts
    return {"position": state.position, "velocity": state.velocity,
            "quaternion": state.quaternion, "omega_body": state.omega_body,
            "force_contact": state.force_contact, "torque_contact": state.torque_contact,
            "history": contacts.history, "tau1": contacts.tau1,
            "wall_history": contacts.wall_history}


def test_advance_is_bitwise_equal_to_single_steps():
    fused, single = _lattice_with_walls(), _lattice_with_walls()
    fused.advance(40)
    for _ in range(40):
        single.step()
    assert fused.state.step == single.state.step == 40
    assert fused.contacts.rebuilds == single.contacts.rebuilds
    assert (fused.contact.status == 1).sum() > 0  # contacts took place
    assert np.abs(fused.contacts.wall_history).max() > 0.0  # and wall contacts
    for name, value in _dynamic_arrays(fused).items():
        np.testing.assert_array_equal(value, _dynamic_arrays(single)[name], err_msg=name)
    assert fused.elastic_energy == single.elastic_energy


def test_serial_and_parallel_kernels_give_the_same_bits():
    stepper = _lattice_with_walls()
    stepper.advance(20)
    state, contacts, contact, particles = (stepper.state, stepper.contacts, stepper.contact,
                                           stepper.particles)
    sim = stepper.sim

    def pairs(kernel):
        # The pair slots start from the stage's (slots of pairs already apart are kept).
        out = [contact.second_force.copy(), contact.second_torque.copy(), contact.overlap.copy(),
               contact.status.copy(), np.empty_like(contact.first_force),
               np.empty_like(contact.first_torque), np.empty_like(contact.chunk)]
        tau1, tau2, history = contacts.tau1.copy(), contacts.tau2.copy(), contacts.history.copy()
        kernel(contacts.pairs, contacts.start_i, contacts.slot_j, state.position,
               particles.rotation,
               state.velocity, particles.omega_inertial, state.semi_axes,
               contact.inverse_semi_axes, contact.bounding, contact.is_sphere,
               contact.inverse_smallest, state.mass, state.material, sim.e_star, sim.g_star,
               contact.tangential_damping, contact.box, sim.periodic, sim.damping, sim.friction,
               sim.dt, sim.friction_model, tau1, tau2, history, *out)
        return out + [tau1, tau2, history]

    for a, b in zip(pairs(contact_pairs.pair_forces_serial),
                    pairs(contact_pairs.pair_forces_parallel)):
        np.testing.assert_array_equal(a, b)

    def one_pass(kernel):
        copies = {name: getattr(state, name).copy() for name in
                  ("position", "quaternion", "velocity", "omega_body", "force_contact",
                   "torque_contact")}
        wall_history = contacts.wall_history.copy()
        totals = particles.total_force.copy(), particles.total_torque.copy()
        frames = particles.rotation.copy(), particles.omega_inertial.copy()
        results = np.zeros_like(particles.results)
        kernel(True, True, True, sim.dt, contact.first_force, contact.first_torque,
               contacts.start_j, contact.second_force, contact.second_torque,
               sim.wall_point, sim.wall_normal, sim.wall_material, sim.e_star, sim.g_star,
               contact.tangential_damping, sim.damping, sim.friction, sim.friction_model,
               wall_history, copies["position"], copies["quaternion"], copies["velocity"],
               copies["omega_body"], state.semi_axes, contact.smallest, state.mass,
               state.inertia, particles.inverse_mass, particles.inverse_inertia,
               state.material, sim.gravity, state.force_electric, state.torque_electric,
               copies["force_contact"], copies["torque_contact"], *totals, *frames,
               contacts.reference, contacts.reference_quaternion, contact.rotation_reach,
               contact.box, sim.periodic, results)
        return list(copies.values()) + [wall_history, *totals, *frames, results]

    for a, b in zip(one_pass(step_kernels.particle_pass_serial),
                    one_pass(step_kernels.particle_pass_parallel)):
        np.testing.assert_array_equal(a, b)
