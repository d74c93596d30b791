"""The eight particle-impact tests of Chung & Ooi (Granular Matter 13, 2011) as edem runs them
(docs/physics.md section 7.4): their materials, sizes, speeds and the measured quantities.

Each test function returns a list of points: dicts of the parameters and of what was
measured and predicted, with "graded" (bool) and "error" (the graded relative error) set
where the benchmark grades the point. The rigid plane is the sphere's own material 1000
times stiffer (dem_impacts.Material.rigid); every reference uses the pair's actual E*, G*.
"""

from __future__ import annotations

import math

import numpy as np

from edem_cli.validation.dem_impacts import Body, Material, case, collide
from edem_cli.validation.dem_theory import Hertz, coulomb_tangential_impulse, microslip_impact

GLASS = Material("glass", 2800.0, 4.8e10, 0.20)
LIMESTONE = Material("limestone", 2500.0, 2.0e10, 0.25)
ALUMINIUM_ALLOY_T2 = Material("aluminium_alloy", 2699.0, 7.0e10, 0.30)
MAGNESIUM_ALLOY = Material("magnesium_alloy", 1800.0, 4.0e10, 0.35)
ALUMINIUM_OXIDE = Material("aluminium_oxide", 4000.0, 3.8e11, 0.23)
CAST_IRON = Material("cast_iron", 7000.0, 1.0e11, 0.25)
ALUMINIUM_ALLOY = Material("aluminium_alloy", 2700.0, 7.0e10, 0.33)
STEEL = Material("steel", 7850.0, 2.08e11, 0.30)
POLYETHYLENE = Material("polyethylene", 1400.0, 1.0e9, 0.40)
NYLON = Material("nylon", 1000.0, 2.5e9, 0.40)
COPPER = Material("copper", 8900.0, 1.2e11, 0.35)

SLIDING_MARGIN = 1.1
"""Oblique points are graded against Coulomb theory when the incident slip is at least this
factor above the rigid-body threshold of sliding throughout (below it, tangential
compliance matters and rigid-body theory does not apply)."""


def normal_impact(test: int, quick: bool) -> list[dict]:
    """Tests 1 and 2: elastic head-on impacts. Test 1, two equal spheres (R = 10 mm, 10 m/s
    each, glass and limestone); test 2, a sphere on a rigid plane (R = 0.1 m, 0.2 m/s,
    aluminium and magnesium alloys). Measured against Hertz theory: largest overlap, largest
    force, contact duration, restitution (1), and the whole force history F(t)."""
    points = []
    materials = (GLASS, LIMESTONE) if test == 1 else (ALUMINIUM_ALLOY_T2, MAGNESIUM_ALLOY)
    for material in materials:
        if test == 1:
            bodies = [Body(0.01, (0.0, 0.0, -10.0)), Body(0.01, (0.0, 0.0, 10.0))]
            data, speed = case(material, bodies, 1.0, 0.0), 20.0
        else:
            data = case(material, [Body(0.1, (0.0, 0.0, -0.2))], 1.0, 0.0, wall=material.rigid())
            speed = 0.2
        hit = collide(data)
        theory = Hertz(hit.m_star, hit.r_star, hit.e_star, speed)
        start = hit.first_touch()
        reference_force = theory.force_history(np.maximum(hit.times - start, 0.0))
        rebound = (hit.v1[0, 2] - (hit.v1[1, 2] if test == 1 else 0.0)) / speed
        measured = {
            "largest_overlap_m": (float(hit.overlap.max()), theory.largest_overlap),
            "largest_force_N": (float(hit.normal_force.max()), theory.largest_force),
            "contact_duration_s": (hit.contact_duration(), theory.duration),
            "restitution": (rebound, 1.0),
        }
        for quantity, (computed, reference) in measured.items():
            points.append(_graded(test, material, quantity, computed, reference))
        deviation = np.abs(hit.normal_force - reference_force).max() / theory.largest_force
        points.append({
            "test": test, "material": material.name, "quantity": "force_history",
            "computed": float(deviation), "reference": 0.0, "error": float(deviation),
            "graded": True, "dt_over_contact": hit.dt / theory.duration,
            "hertz_stiffness": 4.0 / 3.0 * hit.e_star * math.sqrt(hit.r_star),
            "series": {"t_s": hit.times - start, "force_N": hit.normal_force,
                       "overlap_m": hit.overlap, "reference_force_N": reference_force},
        })  # fmt: skip
    return points


def _graded(
    test: int, material: Material, quantity: str, computed: float, reference: float
) -> dict:
    return {
        "test": test, "material": material.name, "quantity": quantity,
        "computed": float(computed), "reference": float(reference),
        "error": abs(computed / reference - 1.0), "graded": True,
    }  # fmt: skip


def restitution_sweep(quick: bool) -> list[dict]:
    """Test 3: a sphere (R = 2.5 mm) on a rigid plane at 3.9 m/s, aluminium oxide and cast
    iron, the configured restitution from the smallest allowed value to 1; the realised
    restitution v_n'/v_n against the configured one."""
    values = (0.05, 0.5, 1.0) if quick else (0.05, 0.2, 0.4, 0.6, 0.8, 1.0)
    points = []
    for material in (ALUMINIUM_OXIDE, CAST_IRON):
        for e in values:
            hit = collide(case(material, [Body(0.0025, (0.0, 0.0, -3.9))], e, 0.0,
                               wall=material.rigid()))  # fmt: skip
            point = _graded(3, material, "restitution", hit.v1[0, 2] / 3.9, e)
            point["configured"] = e
            points.append(point)
    return points


def _wall_oblique(material, radius, normal_speed, tangential_speed, spin, e, mu):
    """One sphere-on-plane impact: (collision, Coulomb's velocity, spin omega_y and
    contact-point velocity after, the same measured, incident slip / sliding threshold)."""
    body = Body(radius, (tangential_speed, 0.0, -normal_speed), (0.0, spin, 0.0))
    hit = collide(case(material, [body], e, mu, wall=material.rigid()))
    mass = hit.mass[0]
    compliance = 3.5 / mass  # 1/m + R^2/I of a solid sphere
    slip = tangential_speed - radius * spin
    impulse, _ = coulomb_tangential_impulse(mass * (1.0 + e) * normal_speed, abs(slip), mu,
                                                  compliance)  # fmt: skip
    impulse *= math.copysign(1.0, slip)
    predicted = _coulomb_after(hit, tangential_speed, spin, slip, impulse, compliance)
    measured = {
        "v_t": hit.v1[0, 0],
        "omega": hit.w1[0, 1],
        "slip": hit.v1[0, 0] - radius * hit.w1[0, 1],
    }
    threshold = mu * mass * (1.0 + e) * normal_speed * compliance
    return hit, predicted, measured, abs(slip) / threshold


def _coulomb_after(hit, v_t, omega, slip, impulse, compliance) -> dict:
    """Sphere 0's tangential velocity, spin omega_y and the contact-point slip after a
    tangential impulse J_t (N s, opposing the slip): v_t - J_t/m, omega + R J_t/I,
    slip - K J_t (K of coulomb_tangential_impulse)."""
    return {
        "v_t": v_t - impulse / hit.mass[0],
        "omega": omega + hit.radius[0] * impulse / hit.inertia[0],
        "slip": slip - compliance * impulse,
    }


def _oblique_point(
    test, material, parameter, value, before, predicted, measured, margin, hit, normal_speed
):
    """A point graded on the changes of v_t, omega and slip against Coulomb theory when the
    incident slip is SLIDING_MARGIN above the sliding threshold. error: the largest
    |change / Coulomb change - 1| less the lever allowance for omega and slip: edem applies
    the tangential force midway into the overlap (lever R - delta/2), Coulomb theory at R, so
    those may differ by up to delta_max / (2 R) (Hertz theory's largest overlap)."""
    graded = margin >= SLIDING_MARGIN
    allowance = Hertz(hit.m_star, hit.r_star, hit.e_star, normal_speed).largest_overlap / (
        2.0 * hit.radius[0]
    )
    errors = {
        k: abs((measured[k] - before[k]) / (predicted[k] - before[k]) - 1.0)
        for k in ("v_t", "omega", "slip")
    } if graded else {}  # fmt: skip
    point = {
        "test": test, "material": material.name, parameter: value,
        "slip_over_threshold": float(margin), "graded": bool(graded),
        "error": max(errors["v_t"], errors["omega"] - allowance, errors["slip"] - allowance)
        if graded else None,
        "lever_allowance": allowance,
    }  # fmt: skip
    for k in ("v_t", "omega", "slip"):
        point[f"{k}_before"] = float(before[k])
        point[f"{k}_computed"] = float(measured[k])
        point[f"{k}_coulomb"] = float(predicted[k])
        if graded:
            point[f"{k}_change_error"] = errors[k]
    return point


def incident_angle_sweep(quick: bool) -> list[dict]:
    """Test 4: a sphere (R = 2.5 mm) hits a rigid plane at 3.9 m/s and incident angles 5 to
    85 degrees from the normal, aluminium oxide and aluminium alloy, e = 0.98, mu = 0.092.
    Tangential restitution e_t = v_t'/v_t, rebound spin omega', rebound angle of the
    contact patch atan(v_ct'/v_n'); Coulomb theory and the microslip theory (elastic, its
    tangential impulse ratio applied to the damped normal impulse) as references."""
    angles = (10.0, 40.0, 70.0) if quick else tuple(range(5, 90, 5))
    e, mu, radius, speed = 0.98, 0.092, 0.0025, 3.9
    points = []
    for material in (ALUMINIUM_OXIDE, ALUMINIUM_ALLOY):
        for angle in angles:
            vn, vt = speed * math.cos(math.radians(angle)), speed * math.sin(math.radians(angle))
            hit, predicted, measured, margin = _wall_oblique(material, radius, vn, vt, 0.0, e, mu)
            before = {"v_t": vt, "omega": 0.0, "slip": vt}
            point = _oblique_point(4, material, "angle_deg", float(angle), before, predicted,
                                   measured, margin, hit, vn)  # fmt: skip
            theory = microslip_impact(mu, hit.g_star / hit.e_star, vt / (mu * vn))
            impulse = theory.impulse_ratio * mu * hit.mass[0] * (1.0 + e) * vn
            point["e_t_computed"] = measured["v_t"] / vt
            point["e_t_coulomb"] = predicted["v_t"] / vt
            point["e_t_microslip"] = 1.0 - impulse / (hit.mass[0] * vt)
            point["omega_microslip"] = radius * impulse / hit.inertia[0]
            rebound_vn = hit.v1[0, 2]
            point["rebound_angle_deg_computed"] = math.degrees(
                math.atan2(measured["slip"], rebound_vn)
            )
            point["rebound_angle_deg_coulomb"] = math.degrees(math.atan2(predicted["slip"], e * vn))
            point["rebound_angle_deg_microslip"] = math.degrees(
                math.atan2(vt - 3.5 * impulse / hit.mass[0], e * vn)
            )
            points.append(point)  # fmt: skip
    return points


def tangential_speed_sweep(quick: bool) -> list[dict]:
    """Test 5: a sphere (R = 10 um) hits a rigid plane at v_n = 5 m/s with tangential speeds
    v_t = Psi1 mu v_n, steel and polyethylene, e = 1, mu = 0.3. Normalised recoil
    Psi2 = v_ct'/(mu v_n) and spin R omega'/(mu v_n) against Psi1, with Coulomb theory
    (sliding: Psi2 = Psi1 - 7, R omega'/(mu v_n) = 5) and the microslip theory."""
    incidences = (1.0, 4.0, 10.0) if quick else (0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0,
                                                   10.0, 12.0, 14.0)  # fmt: skip
    e, mu, radius, vn = 1.0, 0.3, 1e-5, 5.0
    points = []
    for material in (STEEL, POLYETHYLENE):
        for psi in incidences:
            vt = psi * mu * vn
            hit, predicted, measured, margin = _wall_oblique(material, radius, vn, vt, 0.0, e, mu)
            before = {"v_t": vt, "omega": 0.0, "slip": vt}
            point = _oblique_point(5, material, "incidence", psi, before, predicted, measured,
                                   margin, hit, vn)  # fmt: skip
            theory = microslip_impact(mu, hit.g_star / hit.e_star, psi)
            scale = mu * vn
            point["recoil_computed"] = measured["slip"] / scale
            point["recoil_coulomb"] = predicted["slip"] / scale
            point["recoil_microslip"] = theory.slip_ratio * psi
            point["spin_computed"] = radius * measured["omega"] / scale
            point["spin_coulomb"] = radius * predicted["omega"] / scale
            point["spin_microslip"] = 2.5 * theory.impulse_ratio * (1.0 + e)
            points.append(point)
    return points


def spin_sweep(test: int, quick: bool) -> list[dict]:
    """Tests 6 and 8: a sphere (R = 0.1 m) with spin omega and no tangential velocity hits,
    at v_n = 0.2 m/s, a rigid plane (test 6) or a fixed sphere of radius 0.5 m (test 8),
    aluminium alloy and nylon, e = 0.5, mu = 0.4. Rebound tangential velocity and spin
    against Coulomb theory (the contact point slips at R omega)."""
    spins = (1.0, 8.0, 20.0) if quick else (0.175, 0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 9.0,
                                             12.0, 16.0, 21.0)  # fmt: skip
    e, mu, radius, vn = 0.5, 0.4, 0.1, 0.2
    points = []
    for material in (ALUMINIUM_ALLOY, NYLON):
        for omega in spins:
            if test == 6:
                hit, predicted, measured, margin = _wall_oblique(
                    material, radius, vn, 0.0, -omega, e, mu
                )
            else:
                hit, predicted, measured, margin = _fixed_sphere_oblique(material, vn, omega, e, mu)
            before = {"v_t": 0.0, "omega": -omega, "slip": radius * omega}
            points.append(_oblique_point(test, material, "omega_rad_s", omega, before, predicted,
                                         measured, margin, hit, vn))  # fmt: skip
    return points


def _fixed_sphere_oblique(material, vn, omega, e, mu):
    radius, big = 0.1, 0.5
    bodies = [Body(radius, (0.0, 0.0, -vn), (0.0, -omega, 0.0)), Body(big, (0.0,) * 3, fixed=True)]
    hit = collide(case(material, bodies, e, mu))
    mass = hit.mass[0]
    compliance = 3.5 / mass
    slip = radius * omega
    impulse, _ = coulomb_tangential_impulse(mass * (1.0 + e) * vn, slip, mu, compliance)
    predicted = _coulomb_after(hit, 0.0, -omega, slip, impulse, compliance)
    measured = {"v_t": hit.v1[0, 0], "omega": hit.w1[0, 1],
                "slip": hit.v1[0, 0] - radius * hit.w1[0, 1]}  # fmt: skip
    margin = slip / (mu * mass * (1.0 + e) * vn * compliance)
    if np.abs(hit.v1[1]).max() > 0.0 or np.abs(hit.w1[1]).max() > 0.0:
        raise RuntimeError("the fixed sphere moved")
    return hit, predicted, measured, margin


def sphere_pair_spin_sweep(quick: bool) -> list[dict]:
    """Test 7: two equal spheres (R = 0.1 m) approach at 0.2 m/s each with spins of equal
    size, aluminium alloy and copper, e = 0.5, mu = 0.4. Counter-rotating ("rolling": the
    contact points move together, so nothing tangential may happen: spins kept, no
    tangential velocity) and co-rotating (the contact points slip at 2 R omega: Coulomb
    theory for two free bodies)."""
    spins = (1.0, 20.0) if quick else (0.175, 0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 7.0, 9.0, 12.0,
                                        16.0, 21.0)  # fmt: skip
    e, mu, radius, v = 0.5, 0.4, 0.1, 0.2
    points = []
    for material in (ALUMINIUM_ALLOY, COPPER):
        for sense in ("counter", "co"):
            for omega in spins:
                lower = omega if sense == "counter" else -omega
                bodies = [Body(radius, (0.0, 0.0, -v), (0.0, -omega, 0.0)),
                          Body(radius, (0.0, 0.0, v), (0.0, lower, 0.0))]  # fmt: skip
                hit = collide(case(material, bodies, e, mu))
                mass = hit.mass[0]
                compliance = 2.0 * 3.5 / mass
                slip = radius * omega * (0.0 if sense == "counter" else 2.0)
                impulse, _ = coulomb_tangential_impulse(
                    0.5 * mass * (1.0 + e) * 2.0 * v, slip, mu, compliance
                )
                predicted = _coulomb_after(hit, 0.0, -omega, slip, impulse, compliance)
                relative = hit.v1[0] - hit.v1[1]
                spin_sum = hit.w1[0, 1] + hit.w1[1, 1]
                measured = {"v_t": hit.v1[0, 0], "omega": hit.w1[0, 1],
                            "slip": relative[0] - radius * spin_sum}  # fmt: skip
                before = {"v_t": 0.0, "omega": -omega, "slip": slip}
                if sense == "counter":
                    scale = mu * (1.0 + e) * v
                    error = max(abs(measured["v_t"]), abs(hit.v1[1, 0]),
                                radius * abs(measured["omega"] + omega),
                                radius * abs(hit.w1[1, 1] - lower)) / scale  # fmt: skip
                    point = {"test": 7, "material": material.name, "sense": sense,
                             "omega_rad_s": omega, "graded": True, "error": error}  # fmt: skip
                    for k in ("v_t", "omega", "slip"):
                        point[f"{k}_before"] = before[k]
                        point[f"{k}_computed"] = float(measured[k])
                        point[f"{k}_coulomb"] = float(predicted[k])
                else:
                    margin = slip / (mu * 0.5 * mass * (1.0 + e) * 2.0 * v * compliance)
                    point = _oblique_point(7, material, "omega_rad_s", omega, before, predicted,
                                           measured, margin, hit, 2.0 * v)  # fmt: skip
                    point["sense"] = sense
                points.append(point)
    return points
