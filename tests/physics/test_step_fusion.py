"""The fused particle pass: advance(k) is k steps bit for bit, and threads change no bits."""

import numpy as np

from edem_cli.build import build
from edem_cli.config import validate_case
from edem_cli.kernels import contact_pairs
from edem_cli.kernels import step as step_kernels
from edem_cli.perf.lattices import lattice_case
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
    data["wall"] = [
        {"point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0], "material": "bench"},
        {"point": [0.0, 0.0, top], "normal": [0.0, 0.0, -1.0], "material": "bench"},
    ]
    state, sim = build(validate_case(data, "test"))
    stepper = Stepper(state, sim)
    stepper.evaluate_forces()
    return stepper


def _dynamic_arrays(stepper):
    state, contacts = stepper.state, stepper.contacts
    return {
        "position": state.position,
        "velocity": state.velocity,
        "quaternion": state.quaternion,
        "omega_body": state.omega_body,
        "force_contact": state.force_contact,
        "torque_contact": state.torque_contact,
        "history": contacts.history,
        "tau1": contacts.tau1,
        "wall_history": contacts.wall_history,
    }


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


def _pair_outputs(stepper, kernel, rotation):
    """Everything the pair kernel writes, from the stage's slots (slots of pairs already apart
    are kept), with the given rotation rows (or None)."""
    state, contacts, contact, particles = (
        stepper.state,
        stepper.contacts,
        stepper.contact,
        stepper.particles,
    )
    out = [
        contact.second_force.copy(),
        contact.second_torque.copy(),
        contact.overlap.copy(),
        contact.status.copy(),
        np.empty_like(contact.first_force),
        np.empty_like(contact.first_torque),
        np.empty_like(contact.chunk),
    ]
    tau1, tau2, history = contacts.tau1.copy(), contacts.tau2.copy(), contacts.history.copy()
    arguments = contact.arguments(state, contacts, particles.rotation, particles.omega_inertial)
    names = ("second_force", "second_torque", "overlap", "status")
    names += ("first_force", "first_torque", "chunk")
    kernel(
        *arguments._replace(
            rotation=rotation,
            tau1=tau1,
            tau2=tau2,
            history=history,
            **dict(zip(names, out)),
        )
    )
    return [*out, tau1, tau2, history]


def _pass_outputs(stepper, kernel, wall_point):
    """Everything a fused particle pass writes, from copies of the state, with the given wall
    points (or None)."""
    state, contacts, particles = stepper.state, stepper.contacts, stepper.particles
    copies = {
        name: getattr(state, name).copy()
        for name in (
            "position",
            "quaternion",
            "velocity",
            "omega_body",
            "force_contact",
            "torque_contact",
        )
    }
    wall_history = contacts.wall_history.copy()
    totals = particles.total_force.copy(), particles.total_torque.copy()
    frames = particles.rotation.copy(), particles.omega_inertial.copy()
    results = np.zeros_like(particles.results)
    arguments = particles.arguments(state, contacts)._replace(
        wall_point=wall_point,
        wall_history=wall_history,
        wall_load=particles.wall_load.copy(),
        total_force=totals[0],
        total_torque=totals[1],
        rotation=frames[0],
        omega_inertial=frames[1],
        results=results,
        **copies,
    )
    kernel(True, True, True, *arguments)
    return [*list(copies.values()), wall_history, *totals, *frames, results]


def _assert_same_bits(a, b):
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


def test_serial_and_parallel_kernels_give_the_same_bits():
    stepper = _lattice_with_walls()
    stepper.advance(20)
    rotation, walls = stepper.particles.rotation, stepper.sim.wall_point
    _assert_same_bits(
        _pair_outputs(stepper, contact_pairs.pair_forces_serial, rotation),
        _pair_outputs(stepper, contact_pairs.pair_forces_parallel, rotation),
    )
    _assert_same_bits(
        _pass_outputs(stepper, step_kernels.particle_pass_serial, walls),
        _pass_outputs(stepper, step_kernels.particle_pass_parallel, walls),
    )


def test_kernels_compiled_without_ellipsoids_or_walls_give_the_same_bits():
    """Spheres without walls: the stages pass None for the rotation rows and the wall points,
    and numba compiles the kernels without those paths. Serial and parallel, the pruned
    kernels give the same bits; they agree with the full kernels to rounding (the compiled
    code differs, and with it where LLVM fuses a multiply and an add)."""
    data = lattice_case(CELLS, (5e-4, 5e-4, 5e-4), (0.98e-3, 0.98e-3, 0.98e-3))
    state, sim = build(validate_case(data, "test"))
    stepper = Stepper(state, sim)
    stepper.evaluate_forces()
    stepper.advance(20)
    assert stepper.contact.spheres_only and len(sim.wall_point) == 0
    assert (stepper.contact.status == 1).sum() > 0 and np.abs(state.omega_body).max() > 0
    pruned = _pair_outputs(stepper, contact_pairs.pair_forces_serial, None)
    _assert_same_bits(pruned, _pair_outputs(stepper, contact_pairs.pair_forces_parallel, None))
    full = _pair_outputs(stepper, contact_pairs.pair_forces_serial, stepper.particles.rotation)
    for x, y in zip(full, pruned, strict=True):
        np.testing.assert_allclose(x, y, rtol=1e-13, atol=1e-13 * np.abs(x).max(initial=0.0))
    pruned = _pass_outputs(stepper, step_kernels.particle_pass_serial, None)
    _assert_same_bits(pruned, _pass_outputs(stepper, step_kernels.particle_pass_parallel, None))
    full = _pass_outputs(stepper, step_kernels.particle_pass_serial, sim.wall_point)
    for x, y in zip(full, pruned, strict=True):
        np.testing.assert_allclose(x, y, rtol=1e-13, atol=1e-13 * np.abs(x).max(initial=0.0))
