"""Bad input: exit code 2, one paragraph on stderr naming the key path, no traceback, and no
file written anywhere (no runs/ entry, no --out folder, nothing beside the case file).

The cases are independent, so the module runs them all at once on every core (fixture
`outcomes`) and each parametrised test checks its own outcome.
"""

from __future__ import annotations

from dataclasses import dataclass

import h5py
import numpy as np
import pytest
from cli_helpers import (
    OMIT,
    array_entry,
    assert_bad_input,
    assert_ok,
    assert_unchanged,
    case_text,
    describe,
    material,
    particle,
    replace_once,
    run_edem,
    run_many,
    table,
    tree,
    write,
)


@dataclass
class Bad:
    """One bad input: the case file text (None: no case file), the command line after
    `edem`, and text the error message must contain."""

    text: str | None
    fragments: tuple[str, ...]
    args: tuple[str, ...] = ("run", "case.toml")
    out: bool = False
    """Also pass --out result (which must then not be created)."""

    def command(self) -> list[str]:
        return [*self.args, *(["--out", "result"] if self.out else [])]


def _two_spheres(gap_x: float) -> list[str]:
    return [
        particle(semi_axes=[1e-3, 1e-3, 1e-3], position=[0.0, 0.0, 0.0]),
        particle(semi_axes=[1e-3, 1e-3, 1e-3], position=[gap_x, 0.0, 0.0]),
    ]


def _syntax_error_case() -> tuple[str, int]:
    text = replace_once(case_text(), "density = 2500.0", "density = = 2500.0")
    line = text.splitlines().index("density = = 2500.0") + 1
    return text, line


SYNTAX_TEXT, SYNTAX_LINE = _syntax_error_case()
NAN, INF = float("nan"), float("inf")
WALL_FLOOR = array_entry("wall", point=[0.0, 0.0, 0.0], normal=[0.0, 0.0, 1.0], material="glass")
BOX = table(
    "domain", min=[-0.01, -0.01, -0.01], max=[0.01, 0.01, 0.01], periodic=[True, False, False]
)

NEEDLE = [2e-3, 0.5e-3, 0.5e-3]
QUARTER_TURN = [0.0, 0.0, 0.7071067811865476, 0.7071067811865476]
"""90 degrees about z: the needle's long axis turns from x to y."""

CASES = {
    # unknown keys, with the right "did you mean"
    "unknown-particle-key": Bad(
        case_text(particles=[particle(semi_axes=OMIT, semi_axs=[1e-3, 1e-3, 1e-3])]),
        ("particle[0].semi_axs", "did you mean 'semi_axes'"),
    ),
    # physical ranges
    "negative-semi-axis": Bad(
        case_text(particles=[particle(semi_axes=[1e-3, -1e-3, 1e-3])]),
        ("particle[0].semi_axes[1]",),
        out=True,
    ),
    "zero-density": Bad(case_text(materials=[material(density=0.0)]), ("material[0].density",)),
    "negative-density": Bad(
        case_text(materials=[material(density=-2500.0)]), ("material[0].density",)
    ),
    "zero-youngs-modulus": Bad(
        case_text(materials=[material(youngs_modulus=0.0)]), ("material[0].youngs_modulus",)
    ),
    "poisson-ratio-0.5": Bad(
        case_text(materials=[material(poisson_ratio=0.5)]), ("material[0].poisson_ratio",)
    ),
    "poisson-ratio-negative": Bad(
        case_text(materials=[material(poisson_ratio=-0.1)]), ("material[0].poisson_ratio",)
    ),
    "material-permittivity-below-1": Bad(
        case_text(materials=[material(permittivity=0.5)]), ("material[0].permittivity",)
    ),
    "medium-permittivity-below-1": Bad(
        case_text(extra=table("medium", permittivity=0.9)), ("medium.permittivity",)
    ),
    # non-finite numbers (TOML nan / inf)
    "nan-density": Bad(case_text(materials=[material(density=NAN)]), ("material[0].density",)),
    "inf-position": Bad(
        case_text(particles=[particle(position=[INF, 0.0, 0.0])]), ("particle[0].position[0]",)
    ),
    # several independent mistakes in one file: every one is reported by its key path
    "six-errors-at-once": Bad(
        case_text(
            dt=INF,
            steps=-1,
            output_every=0,
            gravity=[0.0, 0.0, NAN],
            particles=[particle(semi_axes=[0.0, 1e-3, 1e-3], charge=-INF)],
        ),
        (
            "time.dt",
            "time.steps",
            "time.output_every",
            "field.gravity[2]",
            "particle[0].semi_axes[0]",
            "particle[0].charge",
        ),
    ),
    # orientation
    "zero-quaternion": Bad(
        case_text(particles=[particle(orientation=[0.0, 0.0, 0.0, 0.0])]),
        ("particle[0].orientation",),
    ),
    "orientation-and-euler": Bad(
        case_text(particles=[particle(orientation=[0.0, 0.0, 0.0, 1.0], euler=[0.1, 0.2, 0.3])]),
        ("particle[0]", "orientation", "euler"),
    ),
    # required keys, time length
    "missing-density": Bad(
        case_text(materials=[material(density=OMIT)]), ("material[0].density", "missing")
    ),
    "steps-and-duration": Bad(case_text(steps=10, duration=1e-4), ("time.steps", "time.duration")),
    "neither-steps-nor-duration": Bad(case_text(steps=OMIT), ("time.steps", "time.duration")),
    # syntax
    "toml-syntax-error": Bad(SYNTAX_TEXT, (f"line {SYNTAX_LINE}", "column", "case.toml")),
    # references
    "undefined-material": Bad(
        case_text(particles=[particle(material="steel")]), ("particle[0].material", "steel")
    ),
    # geometry at step 0
    "initial-overlap": Bad(
        case_text(particles=_two_spheres(1.98e-3)),
        ("particle[0]", "particle[1]", "overlap"),
        out=True,
    ),
    "overlap-across-periodic-boundary": Bad(
        case_text(
            extra=BOX,
            particles=[
                particle(semi_axes=[1e-3, 1e-3, 1e-3], position=[-9.5e-3, 0.0, 0.0]),
                particle(semi_axes=[1e-3, 1e-3, 1e-3], position=[9.5e-3, 0.0, 0.0]),
            ],
        ),
        ("particle[0]", "particle[1]", "overlap"),
    ),
    "crossed-needles-overlap": Bad(
        case_text(
            particles=[
                particle(semi_axes=NEEDLE, position=[0.0, 0.0, 0.0]),
                particle(semi_axes=NEEDLE, position=[0.0, 1.2e-3, 0.0], orientation=QUARTER_TURN),
            ]
        ),
        ("particle[0]", "particle[1]", "overlap"),
    ),
    "particle-crossing-wall": Bad(
        case_text(particles=[particle(position=[0.0, 0.0, 0.3e-3])], extra=WALL_FLOOR),
        ("particle[0]", "wall[0]"),
    ),
    "particle-outside-domain": Bad(
        case_text(particles=[particle(position=[0.02, 0.0, 0.0])], extra=BOX),
        ("particle[0].position", "domain"),
    ),
    "population-does-not-fit": Bad(
        case_text(
            particles=[],
            extra=array_entry(
                "population",
                count=50,
                material="glass",
                radius=1e-3,
                region={"min": [0.0, 0.0, 0.0], "max": [4e-3, 4e-3, 4e-3]},
            ),
        ),
        ("population[0]",),
    ),
    "electrostatics-with-periodic-domain": Bad(
        case_text(extra=BOX + table("electrostatics", enabled=True)),
        ("electrostatics.enabled", "domain.periodic"),
    ),
    # names of registered parts (registry.py): an unknown one lists the registered names
    "unknown-friction-model": Bad(
        case_text(extra=table("contact", friction_model="coulomb")),
        ("contact.friction_model", "'coulomb'", "'spring'", "'sliding'"),
    ),
    "unknown-normal-model": Bad(
        case_text(extra=table("contact", normal_model="jkr")),
        ("contact.normal_model", "'jkr'", "'hertz'"),
    ),
    "unknown-backend": Bad(
        case_text(extra=table("electrostatics", enabled=True, backend="pppm")),
        ("electrostatics.backend", "'pppm'", "'auto'", "'direct'", "'fmm'", "'proxy'"),
    ),
    "unknown-writer": Bad(
        case_text(extra=table("output", writers=["vtk"])),
        ("output.writers[0]", "'vtk'", "'thermo'"),
    ),
    # run names that are not plain folder names
    "name-parent-path": Bad(case_text(name="../evil"), ("name",)),
    "name-with-slash": Bad(case_text(name="a/b"), ("name",)),
    # the command line
    "missing-case-file": Bad(None, ("nope.toml",), args=("run", "nope.toml")),
    "set-without-equals": Bad(
        case_text(), ("time.steps", "KEY=VALUE"), args=("run", "case.toml", "--set", "time.steps")
    ),
    "set-index-out-of-range": Bad(
        case_text(),
        ("particle.9.charge",),
        args=("run", "case.toml", "--set", "particle.9.charge=1"),
    ),
    "check-unknown-key": Bad(
        case_text(particles=[particle(semi_axes=OMIT, semi_axs=[1e-3, 1e-3, 1e-3])]),
        ("particle[0].semi_axs", "did you mean 'semi_axes'"),
        args=("check", "case.toml"),
    ),
    # --- found by these tests, fixed since ------------------------------------------------
    "name-trailing-newline": Bad(case_text(name="evil\n"), ("name",)),
    "name-too-long": Bad(case_text(name="a" * 300), ("name",)),
    "wrong-toml-types": Bad(
        case_text(steps=True, materials=[material(density="2500")]),
        ("time.steps", "material[0].density"),
    ),
    "wall-normal-overflows": Bad(
        case_text(
            particles=[particle(position=[0.0, 0.0, 0.3e-3])],
            extra=array_entry(
                "wall", point=[0.0, 0.0, 0.0], normal=[0.0, 0.0, 1e300], material="glass"
            ),
        ),
        ("particle[0]", "wall[0]"),
    ),
}


def _param(name: str):
    return pytest.param(name, id=name)


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    """Run every case of CASES concurrently; name -> (result, root folder, files written)."""
    setups = {}
    for name, bad in CASES.items():
        root = tmp_path_factory.mktemp("bad")
        work = root / "work"
        work.mkdir()
        if bad.text is not None:
            write(work / "case.toml", bad.text)
        setups[name] = (root, tree(root))
    results = run_many([(setups[name][0] / "work", bad.command()) for name, bad in CASES.items()])
    return {name: (result, *setups[name]) for name, result in zip(CASES, results)}


@pytest.mark.parametrize("name", [_param(name) for name in CASES])
def test_bad_input_exits_2_with_key_path_and_writes_nothing(outcomes, name):
    bad = CASES[name]
    result, root, before = outcomes[name]
    work = root / "work"
    assert_bad_input(result, *bad.fragments)
    runs = work / "runs"
    assert not runs.exists() or not any(runs.iterdir()), f"run folder created: {tree(runs)}"
    assert not (work / "result").exists(), "--out folder created"
    assert_unchanged(before, tree(root))


def test_toml_syntax_error_names_line_and_column(outcomes):
    """The message points at the exact spot (line of the doubled '=', and its column)."""
    result, _, _ = outcomes["toml-syntax-error"]
    column = "density = = 2500.0".index("= 2500") + 1
    assert f"line {SYNTAX_LINE}, column {column}" in result.stderr, describe(result)


def test_initial_overlap_allowed_by_contact_flag(tmp_path):
    """The pair of case initial-overlap (2 % of the radius, as in a compressed packing) runs
    when [contact] allow_initial_overlap = true."""
    write(
        tmp_path / "case.toml",
        case_text(
            particles=_two_spheres(1.98e-3),
            dt="auto",
            steps=3,
            output_every=1,
            extra=table("contact", allow_initial_overlap=True),
        ),
    )
    assert_ok(run_edem(tmp_path, "run", "case.toml", "--out", "result"))
    assert (tmp_path / "result" / "trajectory.h5").is_file()


def test_needles_side_by_side_do_not_overlap(tmp_path):
    """Bounding spheres overlap but the ellipsoids are 0.2 mm apart: accepted (the same pair
    with one needle turned across the other is case crossed-needles-overlap)."""
    write(
        tmp_path / "case.toml",
        case_text(
            particles=[
                particle(semi_axes=NEEDLE, position=[0.0, 0.0, 0.0]),
                particle(semi_axes=NEEDLE, position=[0.0, 1.2e-3, 0.0]),
            ]
        ),
    )
    assert_ok(run_edem(tmp_path, "check", "case.toml"))


def test_huge_but_normalisable_quaternion(tmp_path):
    """The validator promises to accept any quaternion that can be normalised: either it is
    normalised to a unit quaternion, or it is refused cleanly as bad input."""
    text = case_text(
        steps=2,
        output_every=1,
        particles=[
            particle(orientation=[1e200, 0.0, 0.0, 1e200], angular_velocity=[1.0, 2.0, 3.0])
        ],
    )
    write(tmp_path / "case.toml", text)
    result = run_edem(tmp_path, "run", "case.toml", "--out", "result")
    if result.returncode == 2:
        assert_bad_input(result, "particle[0].orientation")
        return
    assert_ok(result)
    with h5py.File(tmp_path / "result" / "trajectory.h5", "r") as file:
        q0 = file["frames/quaternion"][0, 0]
    np.testing.assert_allclose(q0, [2**-0.5, 0.0, 0.0, 2**-0.5], rtol=1e-12)
