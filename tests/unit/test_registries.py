"""The registries of edem_cli: every case key that names a part takes exactly the registered
names, an unknown name is a case error that lists them, and an entry registered at run time
(as docs/architecture.md's recipes do) is accepted by validation and used by the run."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from edem_cli.bem.registry import AUTO, BACKENDS, BackendEntry, make_backend
from edem_cli.config import validate_case
from edem_cli.contact_laws import FRICTION_LAWS, NORMAL_LAWS
from edem_cli.errors import CaseError
from edem_cli.io.writers import WRITERS, Cadence, WriterEntry, run_files
from edem_cli.registry import Registry

BASE = {
    "name": "registry",
    "time": {"dt": 1e-6, "steps": 3, "output_every": 1},
    "material": [
        {"name": "glass", "density": 2500.0, "youngs_modulus": 1e7, "poisson_ratio": 0.25}
    ],
    "particle": [{"material": "glass", "semi_axes": [1e-3, 1e-3, 1e-3], "position": [0, 0, 0]}],
}

KEYS = {
    "electrostatics.backend": BACKENDS,
    "contact.normal_model": NORMAL_LAWS,
    "contact.friction_model": FRICTION_LAWS,
    "output.writers": WRITERS,
}
"""Case key -> the registry its names come from."""


def _with(key: str, value) -> dict:
    data = copy.deepcopy(BASE)
    table, name = key.split(".")
    data.setdefault(table, {})[name] = [value] if key == "output.writers" else value
    return data


@pytest.mark.parametrize("key", KEYS)
def test_unknown_name_is_a_case_error_listing_the_registered_names(key):
    with pytest.raises(CaseError) as error:
        validate_case(_with(key, "no_such_thing"), "case.toml")
    message = str(error.value)
    assert key in message and "no_such_thing" in message
    for name in KEYS[key].allowed():
        assert repr(name) in message


@pytest.mark.parametrize(("key", "name"), [(k, n) for k, r in KEYS.items() for n in r.allowed()])
def test_every_registered_name_validates(key, name):
    case = validate_case(_with(key, name), "case.toml")
    table, field = key.split(".")
    value = getattr(getattr(case, table), field)
    assert value == ([name] if key == "output.writers" else name)


@pytest.mark.parametrize("registry", [NORMAL_LAWS, FRICTION_LAWS])
def test_every_contact_law_names_a_kernel_code(registry):
    """Each law's code is an integer constant of kernels/hertz.py, distinct within its kind."""
    codes = [registry[name].code() for name in registry]
    assert all(isinstance(c, int) for c in codes)
    assert len(set(codes)) == len(codes)


def test_registry_rejects_a_taken_name_and_forgets_an_unregistered_one():
    registry: Registry[int] = Registry("thing", "table.thing", extra_names=("auto",))
    registry.register("one", 1)
    with pytest.raises(ValueError):
        registry.register("one", 2)
    with pytest.raises(ValueError):
        registry.register("auto", 3)
    assert registry.allowed() == ("auto", "one") and registry["one"] == 1
    registry.unregister("one")
    with pytest.raises(ValueError, match="'auto'"):
        registry.check("one")


def test_backend_recipe_a_registered_backend_is_validated_and_used():
    """docs/architecture.md, "Add an electrostatics backend": a backend that counts its calls
    around the direct sums is registered, accepted by the case models, built by
    make_backend and used by a solve, whose forces equal the direct backend's; then it is
    removed and the name is rejected again."""
    from edem_cli.bem.backends import DirectBackend
    from edem_cli.bem.induced_charge import InducedCharge

    class CountingBackend(DirectBackend):
        calls = 0

        def normal_field(self, *args):
            CountingBackend.calls += 1
            return super().normal_field(*args)

    BACKENDS.register("counting", BackendEntry(lambda tolerance: CountingBackend(), "test"))
    try:
        validate_case(_with("electrostatics.backend", "counting"), "case.toml")
        assert isinstance(make_backend("counting", 10, 1e-6), CountingBackend)
        semi = np.array([[1e-3, 8e-4, 6e-4], [9e-4, 9e-4, 5e-4]])
        position = np.array([[0.0, 0.0, 0.0], [2.4e-3, 3e-4, 0.0]])
        quaternion = np.tile([0.0, 0.0, 0.0, 1.0], (2, 1))
        charge = np.array([1e-12, -2e-12])
        results = {}
        for name in ("counting", "direct"):
            solver = InducedCharge(
                semi, charge, np.array([3.0, 5.0]), 1.0, np.zeros(3), 100, 1e-9, name
            )
            results[name] = solver.solve(position, quaternion)
        assert CountingBackend.calls > 0
        np.testing.assert_array_equal(results["counting"].force, results["direct"].force)
    finally:
        BACKENDS.unregister("counting")
    with pytest.raises(CaseError, match="counting"):
        validate_case(_with("electrostatics.backend", "counting"), "case.toml")


def test_auto_picks_a_registered_backend():
    assert type(make_backend(AUTO, 10, 1e-6)).__name__ == "DirectBackend"
    assert type(make_backend(AUTO, 10**6, 1e-6)).__name__ == "OctreeBackend"


class _StepsWriter(Cadence):
    """A trivial writer for the recipe test: one line per due step in steps.txt."""

    def __init__(self, context):
        super().__init__(context.sim.case.time.output_every, context.sim.steps)
        self.state = context.state
        self.handle = open(context.folder / "steps.txt", "a", encoding="utf-8")  # noqa: SIM115

    def write(self):
        self.handle.write(f"{self.state.step}\n")

    def save(self):
        self.handle.flush()

    def close(self):
        self.handle.close()


def test_writer_recipe_a_registered_writer_runs_on_its_cadence(tmp_path):
    """docs/architecture.md, "Add an output writer": a writer registered at run time is named
    in [output] writers, validated, called by the runner on its cadence (step 0, every
    output_every steps, the last step), and its file counts as the run's own for
    --overwrite; then it is removed and the name is rejected again."""
    from edem_cli.config.load import case_to_toml
    from edem_cli.runner import run

    WRITERS.register("steps", WriterEntry(_StepsWriter, ("steps.txt",), "test"))
    try:
        assert "steps.txt" in run_files()
        data = _with("output.writers", "steps")
        data["time"] = {"dt": 1e-6, "steps": 7, "output_every": 3}
        case_path = tmp_path / "case.toml"
        case_path.write_text(case_to_toml(validate_case(data, "case.toml")), encoding="utf-8")
        run(case_path, out=tmp_path / "run")
        assert (tmp_path / "run" / "steps.txt").read_text().split() == ["0", "3", "6", "7"]
        run(case_path, out=tmp_path / "run", overwrite=True)  # its own file: not foreign
        assert (tmp_path / "run" / "steps.txt").read_text().split() == ["0", "3", "6", "7"]
    finally:
        WRITERS.unregister("steps")
    assert "steps.txt" not in run_files()
    with pytest.raises(CaseError, match="steps"):
        validate_case(_with("output.writers", "steps"), "case.toml")


def test_a_writer_registered_later_runs_before_the_checkpoint():
    """The checkpoint is a sync point: it comes after every other writer of a run, also one
    registered after it, so that what it refers to is on disk when it is."""
    from edem_cli.io.writers import run_writers

    WRITERS.register("late", WriterEntry(_StepsWriter, ("late.txt",), "test"))
    try:
        order = [name for name, _ in run_writers(["late", "thermo"])]
        assert order[-1] == "checkpoint"
        assert set(order) == {"trajectory", "thermo", "late", "checkpoint"}
    finally:
        WRITERS.unregister("late")
