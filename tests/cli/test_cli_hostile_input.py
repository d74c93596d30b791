"""Hostile case files are bad input (exit 2, one paragraph, no traceback) before any work:
nesting, huge integers, numbers beyond floating-point range, derived quantities that are not
finite and positive, and sizes beyond [limits]; a long offending value is abbreviated.
`edem run` of such a case creates no folder."""

from __future__ import annotations

import pytest
from cli_helpers import (
    assert_bad_input,
    case_text,
    material,
    particle,
    run_many,
    table,
    write,
)


def _case(particles=None, materials=None, extra="", **time) -> str:
    return case_text(particles=particles, materials=materials, extra=extra, **time)


def _charged(semi_axes, patches=956) -> str:
    return _case(
        particles=[particle(semi_axes=semi_axes, charge=1e-12)],
        extra=table("electrostatics", enabled=True, patches_per_unit_sphere=patches),
    )


def _population(count: int) -> str:
    return _case(
        particles=[],
        extra="\n[[population]]\n"
        f"count = {count}\nmaterial = 'glass'\nradius = 1e-4\n"
        "region = { min = [0.0, 0.0, 0.0], max = [1.0, 1.0, 1.0] }\n",
    )


HOSTILE = {
    "nested-arrays": ("x = " + "[" * 500 + "]" * 500 + "\n" + _case(), ["nest"]),
    "nested-tables": ("x = " + "{a = " * 500 + "1" + "}" * 500 + "\n" + _case(), ["nest"]),
    "integer-of-4401-digits": (_case(steps=123457).replace("123457", "9" * 4401), ["number"]),
    "huge-semi-axes": (_case(particles=[particle(semi_axes=[1e300] * 3)]), ["semi_axes"]),
    "denormal-semi-axes": (_case(particles=[particle(semi_axes=[5e-324] * 3)]), ["semi_axes"]),
    # Computable (E* ~ 1e308, dt ~ 5e-157 s): it runs; the test asks for no traceback.
    "huge-modulus": (_case(materials=[material(youngs_modulus=1.797e308)]), None),
    "tiny-modulus-gives-infinite-dt": (
        _case(dt="auto", materials=[material(youngs_modulus=5e-324)]),
        ["youngs_modulus"],
    ),
    "zero-mass": (_case(materials=[material(density=5e-324)]), ["mass"]),
    "needle-with-a-charge": (_charged([1e-3, 1e-3, 1e-300]), []),
    "patches-beyond-the-limit": (
        _charged([1e-3, 1e-3, 1e-3], patches=3_000_000),
        ["limits.patches"],
    ),
    "a-trillion-particles": (_population(10**12), ["limits.particles", "GB"]),
    "a-hundred-million-particles": (_population(10**8), ["limits.particles"]),
}


ALSO_RUN = {"huge-semi-axes", "tiny-modulus-gives-infinite-dt", "zero-mass",
            "a-trillion-particles"}  # fmt: skip
"""Cases also given to `edem run` (which loads and builds as `edem check` does)."""


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    root = tmp_path_factory.mktemp("hostile")
    calls = []
    for name, (text, _) in HOSTILE.items():
        write(root / name / "case.toml", text)
        calls.append((root / name, ["check", "case.toml"]))
        if name in ALSO_RUN:
            calls.append((root / name, ["run", "case.toml", "--out", "run"]))
    results = iter(run_many(calls))
    return {name: (next(results), next(results) if name in ALSO_RUN else None, root / name)
            for name in HOSTILE}  # fmt: skip


@pytest.mark.parametrize("name", list(HOSTILE))
def test_hostile_case_is_bad_input_before_any_work(outcomes, name):
    check, run, work = outcomes[name]
    fragments = HOSTILE[name][1]
    for result in (check, run) if run is not None else (check,):
        if fragments is None:
            assert result.returncode in (0, 2) and "Traceback" not in result.stderr
            continue
        assert_bad_input(result, *fragments)
        assert len(result.stderr) < 1500, result.stderr[:3000]
        assert "RuntimeWarning" not in result.stderr, result.stderr
    if fragments is not None:
        assert not (work / "run").exists(), "a run folder was created"


def test_a_long_bad_value_is_abbreviated(tmp_path):
    text = _case(particles=[particle(semi_axes=[1e-3] * 1_000_000)])
    write(tmp_path / "case.toml", text)
    (result,) = run_many([(tmp_path, ["check", "case.toml"])])
    assert_bad_input(result, "semi_axes", "1000000 entries")
    assert len(result.stderr) < 1500
