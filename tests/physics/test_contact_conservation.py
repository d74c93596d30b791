"""Conservation laws, statics and frame invariance of the contact stage."""

import math

import numpy as np
import pytest
from contact_helpers import make_case, make_stepper

from edem_cli.build import random_rotations
from edem_cli.kernels.overlap import contact_function
from edem_cli.kernels.quaternion import multiply, rotation_matrix


def _cluster(
    seed: int,
    count: int,
    overlap: bool = False,
    friction: float = 0.5,
    restitution: float = 0.5,
    model: str = "spring",
):
    """Ellipsoids of aspect ratio up to 3 in a small box, moving towards its centre."""
    rng = np.random.default_rng(seed)
    particles, positions = [], []
    quats = random_rotations(rng, count)
    half = 1.6e-3 * count ** (1 / 3) * (1.0 if overlap else 1.6)
    while len(particles) < count:
        x = rng.uniform(-half, half, 3)
        if any(np.linalg.norm(x - y) < (1.6e-3 if overlap else 3.1e-3) for y in positions):
            continue
        positions.append(x)
        k = len(particles)
        a = rng.uniform(0.5e-3, 1.5e-3)
        particles.append(
            {
                "semi_axes": [a, rng.uniform(0.4e-3, 0.6e-3), 0.5e-3],
                "position": x.tolist(),
                "orientation": quats[k].tolist(),
                "velocity": (-x / half * 3.0 + rng.normal(0, 0.1, 3)).tolist(),
                "angular_velocity": rng.normal(0, 200, 3).tolist(),
            }
        )
    data = make_case(
        particles,
        restitution=restitution,
        friction=friction,
        friction_model=model,
        allow_initial_overlap=overlap,
    )
    return make_stepper(data)


def _momenta(stepper):
    s = stepper.state
    p = (s.mass[:, None] * s.velocity).sum(axis=0)
    spin = s.angular_velocity_inertial() * 0.0
    for n in range(s.count):
        r = rotation_matrix(s.quaternion[n])
        spin[n] = r.T @ (s.inertia[n] * s.omega_body[n])
    l_total = (np.cross(s.position, s.mass[:, None] * s.velocity) + spin).sum(axis=0)
    return p, l_total


@pytest.mark.parametrize("model", ["spring", "sliding"])
def test_many_particle_frictional_run_conserves_momenta(model):
    stepper = _cluster(3, 24, model=model)
    p0, l0 = _momenta(stepper)
    s = stepper.state
    p_scale = float((s.mass * np.linalg.norm(s.velocity, axis=1)).sum())
    touched = 0
    for _ in range(3000):
        stepper.step()
        touched = max(touched, int((np.abs(s.force_contact).sum(axis=1) > 0).sum()))
    p1, l1 = _momenta(stepper)
    dl = np.linalg.norm(l1 - l0) / np.linalg.norm(l0)
    print(
        f"\n{model}: |dP|/sum m|v| = {np.linalg.norm(p1 - p0) / p_scale:.2e}, "
        f"|dL|/|L| = {dl:.2e}, up to {touched} particles in contact at once"
    )
    assert touched >= 6
    assert np.linalg.norm(p1 - p0) / p_scale < 1e-13
    assert dl < 1e-9


def test_kinetic_energy_never_increases_without_external_forces():
    """Dissipative collisions, no walls or fields: the kinetic energy sampled whenever no
    contact is active never rises beyond the free-rotation splitting's bounded O((h Omega)^2)
    energy error (about 1e-11 here), and kinetic + elastic energy rises at most by the
    integrator's O((dt/t_c)^2) error in between."""
    stepper = _cluster(4, 20, friction=0.3, restitution=0.6)
    start = stepper.energies()
    kinetic = [start["kinetic_translational"] + start["kinetic_rotational"]]
    previous, worst, collided = kinetic[0], 0.0, False
    for _ in range(4000):
        stepper.step()
        e = stepper.energies()
        now = e["kinetic_translational"] + e["kinetic_rotational"]
        if e["elastic"] == 0.0:
            kinetic.append(now)
        else:
            collided = True
        mechanical = now + e["elastic"]
        worst = max(worst, (mechanical - previous) / kinetic[0])
        previous = mechanical
    rises = np.diff(kinetic) / kinetic[0]
    print(
        f"\nenergy: start {kinetic[0]:.4e} J, final kinetic {kinetic[-1]:.4e} J, "
        f"{len(kinetic)} contact-free samples, largest rise of kinetic {rises.max():.2e}, "
        f"of kinetic + elastic per step {worst:.2e}"
    )
    assert collided and kinetic[-1] < 0.9 * kinetic[0]
    assert rises.max() < 1e-9
    assert worst < 5e-3


def test_ellipsoid_resting_on_a_wall_settles_at_the_static_hertz_overlap():
    a, b, c = 1.5e-3, 1.0e-3, 0.5e-3
    g = 9.81
    data = make_case(
        [{"semi_axes": [a, b, c], "position": [0.0, 0.0, c], "velocity": [0.0, 0.0, 0.0]}],
        restitution=0.3,
        gravity=(0.0, 0.0, -g),
        walls=[{"point": [0, 0, 0], "normal": [0, 0, 1]}],
    )
    stepper = make_stepper(data)
    s = stepper.state
    for _ in range(20000):
        stepper.step()
    mass = s.mass[0]
    e_star = 1.0 / (2 * (1 - 0.25**2) / 1e7)
    mean_curvature = c * (a**2 + b**2) / (2 * a**2 * b**2)  # at (0, 0, -c)
    expected = (3 * mass * g / (4 * e_star * math.sqrt(1 / mean_curvature))) ** (2 / 3)
    overlap = c - s.position[0, 2]
    print(f"\nstatic overlap {overlap:.6e} m vs Hertz {expected:.6e} m")
    assert overlap == pytest.approx(expected, rel=1e-3)
    assert abs(s.velocity[0, 2]) < 1e-6
    assert s.force_contact[0, 2] == pytest.approx(mass * g, rel=1e-3)


def _overlapping_chain(rng, count):
    """Ellipsoids along x, each overlapping the next (Perram-Wertheim F = 0.9)."""
    quats = random_rotations(rng, count)
    semi = np.column_stack(
        (
            rng.uniform(0.6e-3, 1.5e-3, count),
            rng.uniform(0.4e-3, 0.6e-3, count),
            np.full(count, 0.5e-3),
        )
    )
    position = np.zeros((count, 3))
    for k in range(1, count):
        d = np.array([1.0, rng.normal(0, 0.2), rng.normal(0, 0.2)]) * 3e-3
        d *= np.sqrt(0.9 / contact_function(semi[k - 1], quats[k - 1], semi[k], quats[k], d))
        position[k] = position[k - 1] + d
    return [
        {
            "semi_axes": semi[k].tolist(),
            "position": position[k].tolist(),
            "orientation": quats[k].tolist(),
            "velocity": rng.normal(0, 0.3, 3).tolist(),
            "angular_velocity": rng.normal(0, 100, 3).tolist(),
        }
        for k in range(count)
    ]


def test_rotating_the_system_rotates_every_force_and_torque():
    rng = np.random.default_rng(6)
    particles = _overlapping_chain(rng, 12)
    options = {"restitution": 0.5, "friction": 0.5, "allow_initial_overlap": True}
    s = make_stepper(make_case(particles, **options)).state
    assert (np.abs(s.force_contact).sum(axis=1) > 0).sum() == 12
    p = rng.normal(size=4)
    p /= np.linalg.norm(p)
    rot = rotation_matrix(p).T  # active rotation Q; R(q') = R(q) Q^T = R(p * q)
    rotated = [
        dict(
            item,
            position=(rot @ item["position"]).tolist(),
            orientation=multiply(p, np.array(item["orientation"])).tolist(),
            velocity=(rot @ item["velocity"]).tolist(),
            angular_velocity=(rot @ item["angular_velocity"]).tolist(),
        )
        for item in particles
    ]
    turned = make_stepper(make_case(rotated, **options)).state
    scale = np.abs(s.force_contact).max()
    torque_scale = np.abs(s.torque_contact).max()
    assert np.abs(turned.force_contact - s.force_contact @ rot.T).max() < 1e-9 * scale
    assert np.abs(turned.torque_contact - s.torque_contact @ rot.T).max() < 1e-9 * torque_scale
