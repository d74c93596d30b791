"""Every registered contact law (contact_laws.NORMAL_LAWS x FRICTION_LAWS) against the laws of
mechanics that any law must keep, in oblique and head-on sphere impacts run by the stepper:
linear and angular momentum conserved, the tangential force within Coulomb's cone, energy
never created, no tangential force without friction, and the configured restitution of a
head-on impact. A law registered later is run by these tests without further work."""

from __future__ import annotations

import numpy as np
import pytest
from contact_helpers import make_case, make_stepper

from edem_cli.contact_laws import FRICTION_LAWS, NORMAL_LAWS

RADIUS = 1e-3
LAWS = [(n, f) for n in NORMAL_LAWS.names() for f in FRICTION_LAWS.names()]


def _impact(normal_model, friction_model, *, friction, restitution, offset, spin=0.0):
    """Two equal spheres approaching along x at 0.5 m/s each, the second displaced by
    `offset` radii along y (oblique impact), the first spinning about z."""
    x = 1.02 * RADIUS
    data = make_case(
        [
            {
                "semi_axes": [RADIUS] * 3,
                "position": [-x, 0.0, 0.0],
                "velocity": [0.5, 0.0, 0.0],
                "angular_velocity": [0.0, 0.0, spin],
            },
            {
                "semi_axes": [RADIUS] * 3,
                "position": [x, offset * RADIUS, 0.0],
                "velocity": [-0.5, 0.0, 0.0],
            },
        ],
        friction=friction,
        restitution=restitution,
        friction_model=friction_model,
        dt=2e-7,
    )
    data["contact"]["normal_model"] = normal_model
    return make_stepper(data)


def _angular_momentum(stepper):
    state = stepper.state
    orbital = np.cross(state.position, state.mass[:, None] * state.velocity).sum(axis=0)
    # spheres: I omega is the same in either frame
    return orbital + (state.inertia * state.angular_velocity_inertial()).sum(axis=0)


def _run_through_contact(stepper, steps=3000):
    """Step until the spheres have met and parted; per step: the contact force on sphere 0,
    the centre-line unit vector, kinetic + elastic energy."""
    forces, normals, energies = [], [], []
    for _ in range(steps):
        stepper.step()
        state = stepper.state
        d = state.position[1] - state.position[0]
        forces.append(state.force_contact[0].copy())
        normals.append(d / np.linalg.norm(d))
        e = stepper.energies()
        energies.append(e["kinetic_translational"] + e["kinetic_rotational"] + e["elastic"])
    return np.array(forces), np.array(normals), np.array(energies)


@pytest.mark.parametrize(("normal_model", "friction_model"), LAWS)
def test_oblique_impact_keeps_momentum_coulomb_and_energy(normal_model, friction_model):
    stepper = _impact(
        normal_model, friction_model, friction=0.3, restitution=0.7, offset=0.8, spin=300.0
    )
    state = stepper.state
    momentum0 = (state.mass[:, None] * state.velocity).sum(axis=0)
    angular0 = _angular_momentum(stepper)
    start = stepper.energies()
    energy0 = start["kinetic_translational"] + start["kinetic_rotational"]
    forces, normals, energies = _run_through_contact(stepper)
    touching = np.abs(forces).sum(axis=1) > 0
    assert touching.any() and not touching[-1], "the spheres met and parted"
    momentum = (state.mass[:, None] * state.velocity).sum(axis=0)
    scale = state.mass[0] * 0.5
    assert np.abs(momentum - momentum0).max() < 1e-12 * scale
    angular = _angular_momentum(stepper)
    assert np.abs(angular - angular0).max() < 1e-10 * scale * RADIUS
    # Coulomb: |F_t| <= mu |F_n| at every step of the contact
    f_n = np.einsum("ij,ij->i", forces, normals)
    f_t = np.linalg.norm(forces - f_n[:, None] * normals, axis=1)
    assert np.all(f_t <= 0.3 * np.abs(f_n) * (1 + 1e-9) + 1e-15 * np.abs(forces).max())
    assert f_t.max() > 0.0, "an oblique, spinning impact with friction has a tangential force"
    # energy is never created, and friction with e < 1 dissipates some
    assert energies.max() <= energy0 * (1 + 1e-4)
    assert energies[-1] < energy0


@pytest.mark.parametrize(("normal_model", "friction_model"), LAWS)
def test_without_friction_there_is_no_tangential_force(normal_model, friction_model):
    stepper = _impact(
        normal_model, friction_model, friction=0.0, restitution=0.9, offset=0.6, spin=300.0
    )
    state = stepper.state
    spin0 = state.angular_velocity_inertial().copy()
    velocity_y0 = state.velocity[:, 1].copy()
    forces, normals, _ = _run_through_contact(stepper)
    f_n = np.einsum("ij,ij->i", forces, normals)
    f_t = np.linalg.norm(forces - f_n[:, None] * normals, axis=1)
    assert f_t.max() <= 1e-12 * np.abs(forces).max()
    np.testing.assert_allclose(state.angular_velocity_inertial(), spin0, rtol=0, atol=1e-9)
    # the impulse is along the centre line only: the y-momentum of each sphere changes, but
    # the tangential velocity of the contact point does not (checked through the spin above)
    assert np.abs(state.velocity[:, 1] - velocity_y0).max() > 0.0


@pytest.mark.parametrize("normal_model", NORMAL_LAWS.names())
@pytest.mark.parametrize("restitution", [0.5, 0.9])
def test_head_on_restitution_is_the_configured_one(normal_model, restitution):
    stepper = _impact(
        normal_model, FRICTION_LAWS.names()[0], friction=0.3, restitution=restitution, offset=0.0
    )
    _run_through_contact(stepper)
    state = stepper.state
    realised = (state.velocity[1, 0] - state.velocity[0, 0]) / 1.0
    assert realised == pytest.approx(restitution, rel=5e-3)
