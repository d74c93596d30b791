"""The per-contact records of frames/contacts (stages/contact_records.py): Hertz's closed form
for pressed spheres, ellipsoid tips and a sphere on a wall; the Coulomb limit and its
direction while a sphere slides; and, in a crowd of ellipsoids between walls, the records
summed per body give the stepper's own contact forces and torques (so the points are where
the forces act)."""

from __future__ import annotations

import numpy as np
import pytest
from contact_helpers import GLASS, make_case
from contact_helpers import make_stepper as make_plain_stepper

from edem_cli.stages.contact_records import contact_records

E_STAR_SAME = GLASS["youngs_modulus"] / (2.0 * (1.0 - GLASS["poisson_ratio"] ** 2))
"""E* of two bodies of glass (or a glass body on a glass wall), Pa."""
FLOOR = {"point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}


def make_stepper(data: dict):
    """The stepper of a case with [output] contacts (the particle pass then keeps each wall's
    force, which the records read)."""
    return make_plain_stepper(dict(data, output={"contacts": True}))


def _hertz(r_star: float, delta: float) -> float:
    return 4.0 / 3.0 * E_STAR_SAME * np.sqrt(r_star) * delta**1.5


def test_pressed_spheres_record_hertz_force_point_and_normal():
    r1, r2, delta = 1e-3, 0.6e-3, 2e-6
    gap = r1 + r2 - delta
    e = np.array([0.6, 0.0, 0.8])
    x2 = 1e-3 * np.array([0.1, 0.2, 0.3])
    stepper = make_stepper(
        make_case(
            [
                {"semi_axes": [r1] * 3, "position": list(x2 - gap * e)},
                {"semi_axes": [r2] * 3, "position": list(x2)},
            ],
            allow_initial_overlap=True,
        )
    )
    records = contact_records(stepper)
    assert records.count == 1
    np.testing.assert_array_equal(records.particles, [[0, 1]])
    np.testing.assert_array_equal(records.wall, [-1])
    np.testing.assert_allclose(records.normal[0], e, atol=1e-12)
    assert records.overlap[0] == pytest.approx(delta, rel=1e-6)
    assert records.force_normal[0] == pytest.approx(_hertz(r1 * r2 / (r1 + r2), delta), rel=1e-6)
    np.testing.assert_allclose(records.point[0], x2 - gap * e + (r1 - delta / 2) * e, atol=1e-15)
    np.testing.assert_allclose(records.force_tangential[0], 0.0, atol=1e-18)
    assert not records.sliding[0]


def test_ellipsoid_tips_record_hertz_force_with_their_curvature():
    """Two ellipsoids (a, b, c) end to end along x: at a tip the principal radii of
    curvature are b^2/a and c^2/a, so R* = 1 / (H_1 + H_2) with H = (a/b^2 + a/c^2)/2."""
    a, b, c, delta = 1e-3, 0.5e-3, 0.4e-3, 1e-6
    separation = 2.0 * a - delta
    stepper = make_stepper(
        make_case(
            [
                {"semi_axes": [a, b, c], "position": [0.0, 0.0, 0.0]},
                {"semi_axes": [a, b, c], "position": [separation, 0.0, 0.0]},
            ],
            allow_initial_overlap=True,
        )
    )
    records = contact_records(stepper)
    mean_curvature = 0.5 * (a / b**2 + a / c**2)
    assert records.count == 1
    assert records.force_normal[0] == pytest.approx(
        _hertz(1.0 / (2.0 * mean_curvature), delta), rel=1e-5
    )
    np.testing.assert_allclose(records.normal[0], [1.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(records.point[0], [separation / 2.0, 0.0, 0.0], atol=1e-12)
    assert records.overlap[0] == pytest.approx(delta, rel=1e-6)


def test_sphere_resting_on_a_wall_records_its_weight():
    """At the static Hertz overlap (4/3) E* sqrt(R) delta^1.5 = m g the wall carries m g."""
    radius, g = 1e-3, 9.81
    mass = GLASS["density"] * 4.0 / 3.0 * np.pi * radius**3
    delta = (3.0 * mass * g / (4.0 * E_STAR_SAME * np.sqrt(radius))) ** (2.0 / 3.0)
    stepper = make_stepper(
        make_case(
            [{"semi_axes": [radius] * 3, "position": [1e-4, -2e-4, radius - delta]}],
            walls=[FLOOR],
            gravity=(0.0, 0.0, -g),
            allow_initial_overlap=True,
        )
    )
    records = contact_records(stepper)
    assert records.count == 1
    np.testing.assert_array_equal(records.particles, [[0, -1]])
    np.testing.assert_array_equal(records.wall, [0])
    assert records.force_normal[0] == pytest.approx(mass * g, rel=1e-9)
    np.testing.assert_allclose(records.normal[0], [0.0, 0.0, -1.0])
    np.testing.assert_allclose(records.point[0], [1e-4, -2e-4, -delta / 2.0], atol=1e-15)
    assert records.overlap[0] == pytest.approx(delta, rel=1e-9)


@pytest.mark.parametrize("model", ["spring", "sliding"])
def test_a_sliding_sphere_records_the_coulomb_limit_against_the_slip(model):
    """A sphere put down on a floor moving at 0.2 m/s without spin slides (F_t = mu F_n,
    against the slip) until friction has made it roll (v = R omega): then it sticks."""
    radius, g, mu = 1e-3, 9.81, 0.3
    mass = GLASS["density"] * 4.0 / 3.0 * np.pi * radius**3
    delta = (3.0 * mass * g / (4.0 * E_STAR_SAME * np.sqrt(radius))) ** (2.0 / 3.0)
    data = make_case(
        [{"semi_axes": [radius] * 3, "position": [0.0, 0.0, radius - delta],
          "velocity": [0.2, 0.0, 0.0]}],
        walls=[FLOOR], gravity=(0.0, 0.0, -g), allow_initial_overlap=True, friction=mu,
        restitution=0.3, friction_model=model,
    )  # fmt: skip
    stepper = make_stepper(data)
    stepper.advance(50)
    records = contact_records(stepper)
    assert records.sliding.tolist() == [True]
    ft = records.force_tangential[0]
    assert np.linalg.norm(ft) == pytest.approx(mu * records.force_normal[0], rel=1e-9)
    slip = stepper.state.velocity[0, 0] + radius * stepper.state.angular_velocity_inertial()[0, 1]
    assert slip > 0.0 and ft[0] < 0.0 and abs(ft[1]) < 1e-12 * abs(ft[0])
    # Sliding decelerates at mu g and spins up at (5/2) mu g / R: rolling after 2 v0 / (7 mu g).
    stepper.advance(int(3.0 * 0.2 / (7.0 * mu * g) / stepper.sim.dt))
    records = contact_records(stepper)
    assert records.sliding.tolist() == [False]
    assert np.linalg.norm(records.force_tangential[0]) < 0.1 * mu * records.force_normal[0]


def test_records_sum_to_the_contact_forces_and_torques_of_every_body():
    """Twelve tri-axial ellipsoids (and two spheres) in a box of five walls, thrown at each
    other and at the walls: at every checked step, summing -F_n n + F_t (and its opposite on
    j) and (x_C - x) x F per body gives frames' force_contact and torque_contact."""
    rng = np.random.default_rng(3)
    particles = []
    for k in range(14):
        cell = np.array([k % 3, (k // 3) % 3, k // 9], dtype=float)
        axes = [1e-3, 1e-3, 1e-3] if k < 2 else list(1e-3 * rng.uniform(0.5, 1.0, 3))
        particles.append(
            {"semi_axes": axes, "position": list(1.9e-3 * cell + 1e-3),
             "velocity": list(rng.normal(0.0, 0.3, 3)),
             "angular_velocity": list(rng.normal(0.0, 100.0, 3)),
             "euler": list(rng.uniform(0.0, np.pi, 3))}
        )  # fmt: skip
    walls = [FLOOR] + [
        {"point": point, "normal": normal}
        for point, normal in (
            ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]),
            ([5.8e-3, 0.0, 0.0], [-1.0, 0.0, 0.0]),
            ([0.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
            ([0.0, 5.8e-3, 0.0], [0.0, -1.0, 0.0]),
        )
    ]
    stepper = make_stepper(
        make_case(particles, walls=walls, gravity=(0.0, 0.0, -9.81), friction=0.4,
                  restitution=0.5, allow_initial_overlap=True)
    )  # fmt: skip
    seen_pairs = seen_walls = seen_sliding = seen_ellipsoid_pairs = 0
    for _ in range(12):
        stepper.advance(150)
        records = contact_records(stepper)
        state = stepper.state
        force = -records.force_normal[:, None] * records.normal + records.force_tangential
        total, torque = np.zeros_like(state.position), np.zeros_like(state.position)
        i, j = records.particles[:, 0], records.particles[:, 1]
        np.add.at(total, i, force)
        np.add.at(torque, i, np.cross(records.point - state.position[i], force))
        pair = j >= 0
        np.add.at(total, j[pair], -force[pair])
        np.add.at(torque, j[pair], np.cross(records.point[pair] - state.position[j[pair]],
                                            -force[pair]))  # fmt: skip
        np.testing.assert_allclose(total, state.force_contact, rtol=0, atol=1e-12 * np.abs(
            state.force_contact).max())  # fmt: skip
        np.testing.assert_allclose(torque, state.torque_contact, rtol=0, atol=1e-12 * np.abs(
            state.torque_contact).max())  # fmt: skip
        np.testing.assert_allclose(np.linalg.norm(records.normal, axis=1), 1.0, atol=1e-12)
        assert (records.force_normal >= 0.0).all()
        assert np.abs((records.force_tangential * records.normal).sum(axis=1)).max() <= 1e-12 * (
            records.force_normal.max()
        )
        assert (records.wall[pair] == -1).all() and (records.wall[~pair] >= 0).all()
        assert pair.sum() == stepper.contact.touching_pairs()
        seen_pairs += pair.sum()
        seen_ellipsoid_pairs += (pair & (i >= 2)).sum()  # particles 0 and 1 are the spheres
        seen_walls += (~pair).sum()
        seen_sliding += records.sliding.sum()
    assert seen_pairs >= 10 and seen_walls >= 10 and seen_sliding >= 3
    assert seen_ellipsoid_pairs >= 5
