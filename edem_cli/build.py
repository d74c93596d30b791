"""Case -> initial particle state and the fixed parameters of a simulation."""

from __future__ import annotations

import numpy as np

from edem_cli import derived
from edem_cli.config.models import Case, Constant, LogNormal, Normal, Uniform
from edem_cli.contact_laws import FRICTION_LAWS, NORMAL_LAWS
from edem_cli.errors import CaseError
from edem_cli.kernels.cells import sphere_pairs
from edem_cli.kernels.hertz import HERTZ
from edem_cli.kernels.overlap import overlapping_pairs
from edem_cli.kernels.periodic import minimum_image
from edem_cli.kernels.placement import place_spheres
from edem_cli.kernels.quaternion import from_euler, rotation_matrices
from edem_cli.kernels.walls import wall_penetration
from edem_cli.restitution import damping_ratio
from edem_cli.simulation import Simulation
from edem_cli.state import ParticleState

MAX_LISTED_OVERLAPS = 5


def _sample(spec, rng: np.random.Generator, count: int) -> np.ndarray:
    """`count` draws of a distribution from config.models."""
    if isinstance(spec, Constant):
        return np.full(count, float(spec.value))
    if isinstance(spec, Uniform):
        return rng.uniform(spec.min, spec.max, count)
    if isinstance(spec, Normal):
        return rng.normal(spec.mean, spec.std, count)
    if isinstance(spec, LogNormal):
        return spec.median * np.exp(spec.sigma * rng.standard_normal(count))
    raise TypeError(f"unknown distribution {spec!r}")


def random_rotations(rng: np.random.Generator, count: int) -> np.ndarray:
    """`count` rotations uniform on SO(3) (Shoemake 1992), as (count, 4) (x, y, z, w)."""
    u1, u2, u3 = rng.random((3, count))
    a, b = np.sqrt(1.0 - u1), np.sqrt(u1)
    return np.column_stack(
        (
            a * np.sin(2 * np.pi * u2),
            a * np.cos(2 * np.pi * u2),
            b * np.sin(2 * np.pi * u3),
            b * np.cos(2 * np.pi * u3),
        )
    )


def unit_vector(values) -> np.ndarray:
    """values / |values|, scaled first by the largest component so that no square overflows."""
    v = np.asarray(values, dtype=float)
    v = v / np.abs(v).max()
    return v / np.linalg.norm(v)


def _explicit_particles(case: Case, material_index: dict[str, int]) -> dict[str, np.ndarray]:
    particles = case.particle
    quaternion = np.zeros((len(particles), 4))
    quaternion[:, 3] = 1.0
    for row, p in enumerate(particles):
        if p.orientation is not None:
            quaternion[row] = unit_vector(p.orientation)
        elif p.euler is not None:
            quaternion[row] = from_euler(*p.euler)
    return {
        "semi_axes": np.array([p.semi_axes for p in particles], dtype=float).reshape(-1, 3),
        "position": np.array([p.position for p in particles], dtype=float).reshape(-1, 3),
        "velocity": np.array([p.velocity for p in particles], dtype=float).reshape(-1, 3),
        "angular_velocity": np.array([p.angular_velocity for p in particles], dtype=float).reshape(
            -1, 3
        ),
        "quaternion": quaternion,
        "charge": np.array([p.charge for p in particles], dtype=float),
        "material": np.array([material_index[p.material] for p in particles], dtype=np.int64),
        "driven": np.array([p.fixed or p.driven for p in particles], dtype=bool),
    }


def _population(
    case: Case,
    index: int,
    material_index: dict[str, int],
    fixed_position: np.ndarray,
    fixed_radius: np.ndarray,
) -> dict[str, np.ndarray]:
    pop = case.population[index]
    key = f"population[{index}]"
    rng = np.random.default_rng(pop.seed)
    radius = _sample(pop.radius, rng, pop.count)
    aspect = _sample(pop.aspect_ratio, rng, pop.count)
    flatness = _sample(pop.flatness, rng, pop.count)
    charge = _sample(pop.charge, rng, pop.count)
    for name, values, lowest, strict in (
        ("radius", radius, 0.0, True),
        ("aspect_ratio", aspect, 1.0, False),
        ("flatness", flatness, 1.0, False),
    ):
        bad = values <= lowest if strict else values < lowest
        if bad.any():
            relation = ">" if strict else ">="
            raise CaseError(
                f"{key}.{name}: the distribution drew {int(bad.sum())} value(s) "
                f"such as {values[bad][0]:.6g}; every draw must be {relation} "
                f"{lowest:g}. Narrow the distribution."
            )
    b = radius * (flatness / aspect) ** (1.0 / 3.0)
    semi_axes = np.column_stack((aspect * b, b, b / flatness))
    if pop.orientation == "random":
        quaternion = random_rotations(rng, pop.count)
    else:
        quaternion = np.tile([0.0, 0.0, 0.0, 1.0], (pop.count, 1))
    bounding = semi_axes.max(axis=1)
    lo, hi = np.asarray(pop.region.min, float), np.asarray(pop.region.max, float)
    placement_seed = int(rng.integers(0, 2**31 - 1))
    position, placed = place_spheres(
        bounding, lo, hi, fixed_position, fixed_radius, pop.max_attempts, placement_seed
    )
    if placed < pop.count:
        raise CaseError(
            f"{key}: placed only {placed} of {pop.count} particles without overlap inside "
            f"{key}.region (min {list(pop.region.min)}, max {list(pop.region.max)}); particle "
            f"{placed} (bounding radius {bounding[placed]:.4g} m) found no free spot in "
            f"{pop.max_attempts} tries. Enlarge the region, lower count or radius, or raise "
            f"{key}.max_attempts."
        )
    return {
        "semi_axes": semi_axes,
        "position": position,
        "velocity": np.tile(np.asarray(pop.velocity, float), (pop.count, 1)),
        "angular_velocity": np.zeros((pop.count, 3)),
        "quaternion": quaternion,
        "charge": charge,
        "material": np.full(pop.count, material_index[pop.material]),
        "driven": np.zeros(pop.count, dtype=bool),
    }


def _check_domain(
    case: Case, position: np.ndarray, bounding: np.ndarray, labels: list[str]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if case.domain is None:
        return np.zeros(3), np.full(3, np.inf), np.zeros(3, dtype=bool)
    lo = np.asarray(case.domain.min, float)
    length = np.asarray(case.domain.max, float) - lo
    periodic = np.asarray(case.domain.periodic, dtype=bool)
    outside = ((position < lo) | (position > lo + length)).any(axis=1)
    if outside.any():
        first = int(np.argmax(outside))
        raise CaseError(
            f"{labels[first]}.position = {position[first].tolist()} lies outside "
            f"the domain box (min {list(case.domain.min)}, max "
            f"{list(case.domain.max)}); every particle must start inside it."
        )
    reach = 4.0 * bounding.max() if bounding.size else 0.0
    narrow = periodic & (length <= reach)
    if narrow.any():
        axis = "xyz"[int(np.argmax(narrow))]
        raise CaseError(
            f"domain: the periodic box is {length[narrow][0]:.4g} m along {axis}, "
            f"but must exceed twice the largest particle diameter ({reach:.4g} m) "
            "for the minimum-image convention; enlarge domain.min/max."
        )
    return lo, length, periodic


def _label(case: Case) -> list[str]:
    labels = [f"particle[{i}]" for i in range(len(case.particle))]
    for index, pop in enumerate(case.population):
        labels += [f"population[{index}] #{k}" for k in range(pop.count)]
    return labels


def _check_initial_overlaps(state: ParticleState, sim_box: tuple, labels: list[str]) -> None:
    box_min, box_length, periodic = sim_box
    bounding = state.semi_axes.max(axis=1)
    finite_length = np.where(np.isfinite(box_length), box_length, 1.0)
    pairs = sphere_pairs(state.position, bounding, 0.0, box_min, finite_length, periodic)
    if len(pairs) == 0:
        return
    separation = minimum_image(
        state.position[pairs[:, 1]] - state.position[pairs[:, 0]], finite_length, periodic
    )
    hits = pairs[overlapping_pairs(pairs, separation, state.semi_axes, state.quaternion)]
    if len(hits):
        listed = "; ".join(f"{labels[i]} and {labels[j]}" for i, j in hits[:MAX_LISTED_OVERLAPS])
        more = (
            f" (and {len(hits) - MAX_LISTED_OVERLAPS} more pairs)"
            if len(hits) > MAX_LISTED_OVERLAPS
            else ""
        )
        raise CaseError(
            f"initial overlap: {listed}{more} overlap at the start. Move them apart, "
            "or set contact.allow_initial_overlap = true to start from an "
            "overlapping packing."
        )


def _check_walls(state: ParticleState, walls: tuple, labels: list[str]) -> None:
    points, normals, _ = walls
    for w in range(points.shape[0]):
        depth = wall_penetration(
            state.semi_axes, state.quaternion, state.position, points[w], normals[w]
        )
        if (depth > 0).any():
            first = int(np.argmax(depth > 0))
            raise CaseError(
                f"initial overlap: {labels[first]} crosses wall[{w}] by "
                f"{depth[first]:.4g} m ({int((depth > 0).sum())} particle(s) in "
                "all); particles must start on the side the wall normal points "
                "to, or set contact.allow_initial_overlap = true."
            )


def _normal_law_code(name: str) -> int:
    """The kernel code of a normal law. The contact kernels implement one normal law and take
    no code for it yet: a second registered law must first be wired into them
    (docs/architecture.md, 5.1), and until then it is refused here rather than run as Hertz."""
    code = NORMAL_LAWS[name].code()
    if code != HERTZ:
        raise NotImplementedError(
            f"normal law {name!r} is registered, but the contact kernels implement only "
            "'hertz' (docs/architecture.md, section 5.1)"
        )
    return code


def pair_table(case: Case, key: str, convert) -> np.ndarray:
    """(M, M) per pair of materials: convert([contact] key), or of the pair's [[interaction]]
    value where one sets it (symmetric)."""
    count = len(case.material)
    index = {m.name: i for i, m in enumerate(case.material)}
    values = {getattr(case.contact, key)}
    values |= {getattr(i, key) for i in case.interaction if getattr(i, key) is not None}
    converted = {v: convert(v) for v in values}  # each distinct value once (damping_ratio)
    table = np.full((count, count), converted[getattr(case.contact, key)])
    for item in case.interaction:
        value = getattr(item, key)
        if value is not None:
            a, b = (index[name] for name in item.materials)
            table[a, b] = table[b, a] = converted[value]
    return table


def _electrostatics_off_warnings(case: Case, state: ParticleState) -> list[str]:
    """Charges or an external field that act on nothing: with electrostatics disabled,
    neither exerts any force."""
    if case.electrostatics.enabled:
        return []
    given = []
    if np.any(state.charge != 0.0):
        charged = int(np.count_nonzero(state.charge))
        given.append(f"{charged} particle{' carries' if charged == 1 else 's carry'} charge")
    if any(component != 0.0 for component in case.field.external):
        given.append("field.external is set")
    if not given:
        return []
    return [
        f"{' and '.join(given)}, but electrostatics.enabled = false: no electric force acts "
        "(set electrostatics.enabled = true to include them)"
    ]


def build(case: Case) -> tuple[ParticleState, Simulation]:
    """The initial state (step 0, forces zero) and the simulation parameters of a case.
    Raises CaseError for populations that do not fit, particles outside the domain, initial
    overlaps (unless contact.allow_initial_overlap), derived quantities that are not finite
    and positive (mass, inertia, contact modulus, time step), more patches than
    limits.patches, and numbers beyond floating-point range."""
    with np.errstate(all="ignore"):
        try:
            return _build(case)
        except (ArithmeticError, np.linalg.LinAlgError) as exc:
            raise CaseError(
                "the case's numbers are beyond what edem can compute with "
                f"({type(exc).__name__}: {str(exc)[:200]}); give lengths, densities, moduli "
                "and charges of physical size, in SI units (m, kg/m^3, Pa, C)"
            ) from None


def _check_bodies(state: ParticleState, case: Case, labels: list[str]) -> None:
    """Mass and inertia finite and positive for every particle."""
    bad = ~(
        np.isfinite(state.mass)
        & (state.mass > 0.0)
        & np.isfinite(state.inertia).all(axis=1)
        & (state.inertia > 0.0).all(axis=1)
    )
    if bad.any():
        i = int(np.argmax(bad))
        density = case.material[int(state.material[i])].density
        raise CaseError(
            f"{labels[i]}: semi_axes {state.semi_axes[i].tolist()} m and density {density} "
            f"kg/m^3 give a mass of {state.mass[i]:.4g} kg and principal moments "
            f"{state.inertia[i].tolist()} kg m^2, which must be finite and positive: give "
            f"semi-axes of physical size in m ({int(bad.sum())} particle(s) affected)"
        )


def _check_moduli(e_star: np.ndarray, case: Case, used: np.ndarray) -> None:
    """Every contact modulus E* of the materials in use (with themselves) finite and
    positive."""
    for i in used:
        if not (np.isfinite(e_star[i, i]) and e_star[i, i] > 0.0):
            m = case.material[int(i)]
            raise CaseError(
                f"material {m.name!r}: youngs_modulus = {m.youngs_modulus} Pa gives a contact "
                f"modulus E* that is not a finite positive number; give a modulus of physical "
                "size in Pa"
            )


def _check_time_step(dt: float, safe_dt: float, case: Case) -> None:
    if not (np.isfinite(dt) and dt > 0.0):
        source = (
            f"the safe estimate from the particles' sizes, densities and moduli ({safe_dt!r} s)"
            if case.time.dt == "auto"
            else f"time.dt = {case.time.dt!r}"
        )
        raise CaseError(
            f"time.dt: the time step must be a finite positive number of seconds; "
            f"{source} is not. Check that sizes, densities and moduli are of physical size"
        )


def _check_patches(case: Case, state: ParticleState) -> None:
    """Coarse patches within limits.patches (before anything is meshed)."""
    from edem_cli.bem.layout import coarse_patch_count
    from edem_cli.config.models import BYTES_PER_PATCH

    config = case.electrostatics
    patches = coarse_patch_count(
        state.semi_axes, state.charge, state.permittivity, case.medium.permittivity,
        config.patches_per_unit_sphere,
    )  # fmt: skip
    if patches > case.limits.patches:
        raise CaseError(
            f"electrostatics.patches_per_unit_sphere = {config.patches_per_unit_sphere} gives "
            f"{patches:,} surface patches, more than limits.patches = "
            f"{case.limits.patches:,}: meshing and solving them would take about "
            f"{patches * BYTES_PER_PATCH / 1e9:.3g} GB of memory and minutes per solve. Lower "
            "patches_per_unit_sphere, or raise limits.patches to run it"
        )


def _build(case: Case) -> tuple[ParticleState, Simulation]:
    material_index = {m.name: i for i, m in enumerate(case.material)}
    parts = [_explicit_particles(case, material_index)]
    for index in range(len(case.population)):
        fixed_position = np.concatenate([p["position"] for p in parts])
        fixed_radius = np.concatenate([p["semi_axes"].max(axis=1) for p in parts])
        parts.append(_population(case, index, material_index, fixed_position, fixed_radius))
    merged = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    labels = _label(case)
    n = merged["position"].shape[0]

    material = merged["material"].astype(np.int64)
    density = np.array([m.density for m in case.material])[material]
    modulus = np.array([m.youngs_modulus for m in case.material])[material]
    poisson = np.array([m.poisson_ratio for m in case.material])[material]
    permittivity = np.array([m.permittivity for m in case.material])[material]
    mass = derived.ellipsoid_mass(merged["semi_axes"], density)
    quaternion = merged["quaternion"]
    omega_body = np.einsum("nij,nj->ni", rotation_matrices(quaternion), merged["angular_velocity"])
    zeros = np.zeros((n, 3))
    state = ParticleState(
        position=merged["position"].copy(),
        quaternion=quaternion.copy(),
        velocity=merged["velocity"].copy(),
        omega_body=omega_body,
        force_contact=zeros.copy(),
        force_electric=zeros.copy(),
        torque_contact=zeros.copy(),
        torque_electric=zeros.copy(),
        semi_axes=merged["semi_axes"].copy(),
        mass=mass,
        inertia=derived.ellipsoid_inertia(merged["semi_axes"], mass),
        charge=merged["charge"].astype(float),
        permittivity=permittivity,
        material=material,
    )
    _check_bodies(state, case, labels)
    if case.electrostatics.enabled:
        _check_patches(case, state)

    box = _check_domain(case, state.position, state.semi_axes.max(axis=1), labels)
    wall_normal = np.array([unit_vector(w.normal) for w in case.wall]).reshape(-1, 3)
    walls = (
        np.array([w.point for w in case.wall], dtype=float).reshape(-1, 3),
        wall_normal,
        np.array([material_index[w.material] for w in case.wall], dtype=np.int64),
    )
    if not case.contact.allow_initial_overlap:
        _check_initial_overlaps(state, box, labels)
        _check_walls(state, walls, labels)

    chi = case.contact.stiffness_scale
    e_star, g_star = derived.effective_moduli(
        chi * np.array([m.youngs_modulus for m in case.material]),
        np.array([m.poisson_ratio for m in case.material]),
    )
    used = np.unique(material)
    _check_moduli(e_star, case, np.union1d(used, walls[2]))
    damping = pair_table(case, "restitution", damping_ratio)
    impact = case.contact.impact_velocity or derived.impact_speed_estimate(
        state.velocity, state.position, walls[0], np.asarray(case.field.gravity, float)
    )
    safe_dt = derived.safe_time_step(
        state.semi_axes,
        density,
        chi * modulus,
        poisson,
        state.mass,
        e_star[np.ix_(used, used)].max(),
        impact,
        float(damping[np.ix_(used, np.union1d(used, walls[2]))].max()),
    )
    dt = safe_dt if case.time.dt == "auto" else float(case.time.dt)
    _check_time_step(dt, safe_dt, case)
    warnings = []
    if dt > safe_dt:
        warnings.append(
            f"time.dt = {dt:.4g} s is above the safe time step {safe_dt:.4g} s "
            "(Rayleigh and Hertz contact-time bounds); the run may be inaccurate or "
            "diverge"
        )
    warnings += _electrostatics_off_warnings(case, state)
    steps = derived.step_count(case.time.steps, case.time.duration, dt)
    sim = Simulation(
        case=case,
        dt=dt,
        steps=steps,
        safe_dt=safe_dt,
        e_star=e_star,
        g_star=g_star,
        damping=damping,
        friction=pair_table(case, "friction", float),
        normal_model=_normal_law_code(case.contact.normal_model),
        friction_model=FRICTION_LAWS[case.contact.friction_model].code(),
        electric_force_scale=chi**0.4 if chi < 1.0 else 1.0,
        warnings=tuple(warnings),
        gravity=np.asarray(case.field.gravity, float),
        external_field=np.asarray(case.field.external, float),
        wall_point=walls[0],
        wall_normal=walls[1],
        wall_material=walls[2],
        box_min=box[0],
        box_length=box[1],
        periodic=box[2],
        labels=tuple(labels),
        driven=merged["driven"],
    )
    return state, sim
