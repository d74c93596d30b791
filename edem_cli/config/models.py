"""Pydantic models of the case file (docs/architecture.md, section 6).

Every model is strict (unknown keys are errors), frozen and in SI units. Physical ranges are
enforced here so that nothing downstream has to re-check them: lengths, densities and moduli
are positive, 0 <= nu < 0.5, relative permittivities are >= 1, every number is finite.
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    field_validator,
    model_validator,
)

from edem_cli.bem.registry import BACKENDS
from edem_cli.contact_laws import FRICTION_LAWS, NORMAL_LAWS
from edem_cli.io.writers import WRITERS
from edem_cli.restitution import SMALLEST as SMALLEST_RESTITUTION

RUN_NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,199}")
"""A plain folder name (matched in full): letters, digits, '.', '_', '-', at most 200."""

PositiveFloat = Annotated[float, Field(gt=0)]
NonNegativeFloat = Annotated[float, Field(ge=0)]
Vector3 = tuple[float, float, float]
PositiveVector3 = tuple[PositiveFloat, PositiveFloat, PositiveFloat]
RelativePermittivity = Annotated[float, Field(ge=1)]


class Strict(BaseModel):
    """Base: unknown keys rejected, immutable, no NaN or infinity anywhere."""

    model_config = ConfigDict(
        extra="forbid", frozen=True, allow_inf_nan=False, use_attribute_docstrings=True
    )


class Medium(Strict):
    permittivity: RelativePermittivity = 1.0


class FieldSection(Strict):
    external: Vector3 = (0.0, 0.0, 0.0)
    """Uniform external electric field, V/m."""
    gravity: Vector3 = (0.0, 0.0, 0.0)
    """Gravitational acceleration, m/s^2."""


class Time(Strict):
    dt: PositiveFloat | Literal["auto"] = "auto"
    """Time step in s, or "auto" for a fraction of the Rayleigh time (see derived.py)."""
    steps: Annotated[int, Field(ge=0)] | None = None
    duration: NonNegativeFloat | None = None
    """Simulated time in s; converted to ceil(duration/dt) steps. Give steps or duration."""
    output_every: Annotated[int, Field(ge=1)] = 100
    checkpoint_every: Annotated[int, Field(ge=1)] = 10000

    @model_validator(mode="after")
    def _one_length(self) -> Time:
        if (self.steps is None) == (self.duration is None):
            raise ValueError(
                "give exactly one of time.steps (a whole number >= 0) or "
                "time.duration (seconds >= 0)"
            )
        return self


def _restitution_in_range(e: float) -> float:
    if not SMALLEST_RESTITUTION <= e <= 1.0:
        raise ValueError(
            f"a restitution must be between {SMALLEST_RESTITUTION} and 1; got {e}. A damped "
            "Hertz contact that never pulls reaches e = 0 only with infinite damping, and "
            f"below {SMALLEST_RESTITUTION} the damping, not the stiffness, would set the "
            "time step"
        )
    return e


def _registered(registry):
    """A str field whose value must be a name of `registry` (edem_cli.registry); the JSON
    schema lists the names allowed when it is made."""

    def allowed_names(schema: dict) -> None:
        schema["enum"] = list(registry.allowed())

    return Annotated[str, AfterValidator(registry.check), Field(json_schema_extra=allowed_names)]


Restitution = Annotated[
    float,
    AfterValidator(_restitution_in_range),
    Field(json_schema_extra={"minimum": SMALLEST_RESTITUTION, "maximum": 1.0}),
]
"""A coefficient of restitution that the no-tension Hertz law can realise (restitution.py)."""


class Contact(Strict):
    restitution: Restitution = 0.9
    """Head-on coefficient of restitution of every pair not in an [[interaction]]."""
    friction: NonNegativeFloat = 0.3
    """Coulomb friction coefficient of every pair not in an [[interaction]]."""
    normal_model: _registered(NORMAL_LAWS) = "hertz"
    """A name of contact_laws.NORMAL_LAWS."""
    friction_model: _registered(FRICTION_LAWS) = "spring"
    """A name of contact_laws.FRICTION_LAWS."""
    stiffness_scale: Annotated[float, Field(gt=0, le=1)] = 1.0
    """chi of the draft's Appendix B: contact modulus E_R = chi E."""
    allow_initial_overlap: bool = False
    impact_velocity: PositiveFloat | None = None
    """Largest expected impact speed (m/s) for dt = "auto"; estimated from the initial
    velocities and the free fall across the system when not given."""


class Electrostatics(Strict):
    enabled: bool = False
    patches_per_unit_sphere: Annotated[int, Field(ge=20)] = 956
    """Mesh resolution: triangle count on a sphere; other shapes scale with surface area."""
    tolerance: Annotated[float, Field(gt=0, lt=1)] = 1e-4
    """GMRES relative residual ||b - A sigma|| / ||b||: 1e-4 moves the forces by a few parts in
    a million of the largest (docs/physics.md section 5.9)."""
    backend: _registered(BACKENDS) = "auto"
    """A name of bem/registry.py's BACKENDS (Coulomb sums), or "auto"."""
    update_every: Annotated[int, Field(ge=1)] | None = None
    """Solve every this many steps, holding forces, torques and energy in between; unset (the
    default), the adaptive rule decides (bem/resolve.py)."""
    force_tolerance: Annotated[float, Field(gt=0, lt=1)] = 0.005
    """Adaptive re-solve: the largest change of any body's held electric force between
    solves, relative to the largest electric force of the system (bem/resolve.py)."""
    local_refinement: bool = True
    """Refine the patches near other bodies and point charges, graded by the distance
    (accuracy at close range; bem/layout.py)."""
    contact_gap: Annotated[float, Field(ge=0, le=0.1)] = 1e-3
    """Smallest gap at which the solve sees two bodies, as a fraction of the smaller smallest
    semi-axis: closer pairs, touching and overlapping ones included, are seen that far apart
    (bem/contact_gap.py)."""
    write_surface_charge: bool = False
    """Write the meshes and every coarse patch's total charge density to the trajectory."""


class Output(Strict):
    writers: list[_registered(WRITERS)] = []
    """Writers to run besides the trajectory and the checkpoint, which always run: names of
    io/writers.py's WRITERS (each on its own cadence; thermo at time.output_every)."""
    contacts: bool = False
    """Write every contact of every frame into the trajectory (frames/contacts: pair or wall,
    point, normal, overlap, normal and tangential force, sliding)."""


class Material(Strict):
    name: Annotated[str, Field(min_length=1)]
    density: PositiveFloat
    """kg/m^3."""
    youngs_modulus: PositiveFloat
    """Pa."""
    poisson_ratio: Annotated[float, Field(ge=0, lt=0.5)]
    permittivity: RelativePermittivity = 1.0


def _normalised_quaternion(q: tuple[float, float, float, float]) -> tuple[float, ...]:
    """Accept any quaternion that can be normalised; the builder normalises it."""
    norm = math.hypot(*q)
    if not 1e-12 < norm < math.inf:
        raise ValueError("a quaternion [x, y, z, w] must have non-zero length to be normalised")
    return q


class Particle(Strict):
    material: str
    semi_axes: PositiveVector3
    """(a, b, c) in m, along the particle-frame x, y, z axes."""
    position: Vector3
    velocity: Vector3 = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] | None = None
    """Quaternion [x, y, z, w] (scalar last), passive inertial-to-particle rotation."""
    euler: Vector3 | None = None
    """z-x-z Euler angles [phi, theta, psi] in rad (draft eq. 2.5)."""
    angular_velocity: Vector3 = (0.0, 0.0, 0.0)
    """Inertial frame, rad/s."""
    charge: float = 0.0
    """C."""
    fixed: bool = False
    """Never moves, whatever the forces: infinite mass and inertia in its contacts."""
    driven: bool = False
    """Keeps its velocity and angular_velocity for the whole run, whatever the forces
    (infinite mass and inertia in its contacts)."""

    @field_validator("orientation")
    @classmethod
    def _normalisable(cls, q: tuple[float, float, float, float] | None):
        return None if q is None else _normalised_quaternion(q)

    @model_validator(mode="after")
    def _one_orientation(self) -> Particle:
        if self.orientation is not None and self.euler is not None:
            raise ValueError("give orientation (quaternion) or euler (angles), not both")
        if self.fixed and self.driven:
            raise ValueError(
                "give fixed = true (never moves) or driven = true (moves with its velocity and "
                "angular_velocity), not both"
            )
        if self.fixed and any(self.velocity + self.angular_velocity):
            raise ValueError(
                "a fixed particle has no velocity or angular_velocity; for a prescribed motion "
                "set driven = true instead"
            )
        return self


class Constant(Strict):
    distribution: Literal["constant"]
    value: float


class Uniform(Strict):
    distribution: Literal["uniform"]
    min: float
    max: float

    @model_validator(mode="after")
    def _ordered(self) -> Uniform:
        if not self.min <= self.max:
            raise ValueError(f"min ({self.min}) must not exceed max ({self.max})")
        return self


class Normal(Strict):
    distribution: Literal["normal"]
    mean: float
    std: NonNegativeFloat


class LogNormal(Strict):
    distribution: Literal["lognormal"]
    median: PositiveFloat
    sigma: NonNegativeFloat
    """Standard deviation of ln(x)."""


def _number_as_constant(value):
    """A bare number in a distribution slot means a constant distribution."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return {"distribution": "constant", "value": value}
    return value


Distribution = Annotated[
    Constant | Uniform | Normal | LogNormal, Field(discriminator="distribution")
]
ScalarOrDistribution = Annotated[
    Distribution,
    BeforeValidator(_number_as_constant, json_schema_input_type=float | Distribution),
]


class Region(Strict):
    """An axis-aligned box, m."""

    min: Vector3
    max: Vector3

    @model_validator(mode="after")
    def _ordered(self) -> Region:
        if not all(lo < hi for lo, hi in zip(self.min, self.max)):
            raise ValueError(
                f"every component of min {list(self.min)} must be below max {list(self.max)}"
            )
        return self


class Population(Strict):
    """N generated particles: bounding spheres placed without overlap inside `region`.

    Shape: semi-axes a = s b, b, c = b / f with s = aspect_ratio >= 1, f = flatness >= 1 and
    a b c = r^3, r = radius (the volume-equivalent radius, m).
    """

    count: Annotated[int, Field(ge=1)]
    material: str
    region: Region
    seed: Annotated[int, Field(ge=0)] = 0
    radius: ScalarOrDistribution
    aspect_ratio: ScalarOrDistribution = Constant(distribution="constant", value=1.0)
    flatness: ScalarOrDistribution = Constant(distribution="constant", value=1.0)
    orientation: Literal["random", "aligned"] = "random"
    charge: ScalarOrDistribution = Constant(distribution="constant", value=0.0)
    """C per particle."""
    velocity: Vector3 = (0.0, 0.0, 0.0)
    max_attempts: Annotated[int, Field(ge=1, le=100_000)] = 1000
    """Candidate positions tried per particle before giving up (at most 100,000: the
    placement's work is count times this in the worst case)."""


class Interaction(Strict):
    """Contact parameters of one pair of materials (a material with itself included), for
    particle-particle and particle-wall contacts; unset ones come from [contact]."""

    materials: tuple[str, str]
    restitution: Restitution | None = None
    friction: NonNegativeFloat | None = None


class Wall(Strict):
    """Infinite plane; particles live on the side the normal points to."""

    point: Vector3
    normal: Vector3
    material: str

    @field_validator("normal")
    @classmethod
    def _nonzero(cls, n: Vector3) -> Vector3:
        if not 1e-12 < math.hypot(*n) < math.inf:
            raise ValueError("the wall normal must be a non-zero vector of finite length")
        return n


BYTES_PER_PARTICLE = 2500
"""Memory of one particle in a run, for the limit message (an estimate: the state's 35
numbers, a contact list of about six candidate pairs of some 145 bytes each, the stages'
per-particle arrays and cells, and the temporaries of a list rebuild)."""
SECONDS_PER_PARTICLE_STEP = 3e-7
"""Stepping time of one particle for one step, for the limit message: configs/pour.toml
(1,000 ellipsoids) stepped 492,863 steps in 125 s on two cores, 0.25 us per particle-step."""
BYTES_PER_PATCH = 3000
"""Memory of one coarse surface patch in the induced-charge solve, for the limit message (an
estimate: layout, near-field corrections and GMRES vectors)."""


class Limits(Strict):
    """Bounds on a run's size, checked before any work: a case beyond them is refused with an
    estimate of its cost. Raise them deliberately to run larger systems."""

    particles: Annotated[int, Field(ge=1)] = 2_000_000
    """Particles of [[particle]] and [[population]] together."""
    patches: Annotated[int, Field(ge=1)] = 1_000_000
    """Coarse surface patches of all meshed bodies, before local refinement."""


class Domain(Region):
    """The simulation box; periodic axes wrap positions and contacts (minimum image)."""

    periodic: tuple[bool, bool, bool] = (False, False, False)


class Case(Strict):
    name: str
    medium: Medium = Medium()
    field: FieldSection = FieldSection()
    time: Time
    contact: Contact = Contact()
    electrostatics: Electrostatics = Electrostatics()
    output: Output = Output()
    material: list[Material] = Field(min_length=1)
    particle: list[Particle] = []
    population: list[Population] = []
    wall: list[Wall] = []
    interaction: list[Interaction] = []
    domain: Domain | None = None
    limits: Limits = Limits()

    @field_validator("name")
    @classmethod
    def _plain_folder_name(cls, name: str) -> str:
        if not RUN_NAME_PATTERN.fullmatch(name):
            raise ValueError(
                "the run name must be a plain folder name: letters, digits, '.', "
                "'_' and '-', starting with a letter or digit, at most 200 "
                "characters"
            )
        return name

    @model_validator(mode="after")
    def _cross_references(self) -> Case:
        names = [m.name for m in self.material]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ValueError(f"material names must be unique; repeated: {duplicates}")
        known = set(names)
        for section in ("particle", "population", "wall"):
            for index, item in enumerate(getattr(self, section)):
                if item.material not in known:
                    raise ValueError(
                        f"{section}[{index}].material = {item.material!r} is not a "
                        f"defined material; defined: {sorted(known)}"
                    )
        seen: dict[frozenset, int] = {}
        for index, item in enumerate(self.interaction):
            for name in item.materials:
                if name not in known:
                    raise ValueError(
                        f"interaction[{index}].materials names {name!r}, which is not a "
                        f"defined material; defined: {sorted(known)}"
                    )
            pair = frozenset(item.materials)
            if pair in seen:
                raise ValueError(
                    f"interaction[{index}] and interaction[{seen[pair]}] both set the pair "
                    f"{sorted(pair)}: give each pair of materials once"
                )
            seen[pair] = index
        if not self.particle and not self.population:
            raise ValueError("the case has no particles: add [[particle]] or [[population]]")
        count = len(self.particle) + sum(p.count for p in self.population)
        if count > self.limits.particles:
            raise ValueError(
                f"the case has {count:,} particles, more than limits.particles = "
                f"{self.limits.particles:,}: it would take about "
                f"{count * BYTES_PER_PARTICLE / 1e9:.3g} GB of memory and "
                f"{count * SECONDS_PER_PARTICLE_STEP * 1000:.3g} s per 1,000 steps on two "
                "cores. Lower population.count, or raise limits.particles to run it"
            )
        if self.domain is not None and any(self.domain.periodic) and self.electrostatics.enabled:
            raise ValueError(
                "electrostatics in a periodic domain is not supported yet: set "
                "electrostatics.enabled = false or domain.periodic = "
                "[false, false, false]"
            )
        return self
