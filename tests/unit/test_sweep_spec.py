"""The sweep file: expansion of grids, zips and points, run names, overrides, bad files."""

from pathlib import Path

import pytest

from edem_cli.config.load import parse_override_value
from edem_cli.errors import CaseError
from edem_cli.sweep.spec import load_sweep, toml_value, validate_points

CASE = Path(__file__).parents[2] / "configs" / "head_on_spheroids.toml"


def _sweep(tmp_path: Path, body: str, name: str = "study") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(f'case = "{CASE}"\n{body}', encoding="utf-8")
    return path


def test_grid_is_the_cartesian_product_last_key_fastest(tmp_path):
    sweep = load_sweep(
        _sweep(
            tmp_path,
            '[grid]\n"contact.restitution" = [0.3, 0.9]\n"contact.friction" = [0.0, 0.2, 0.5]\n',
        )
    )
    values = [(p.values["contact.restitution"], p.values["contact.friction"]) for p in sweep.points]
    assert values == [(e, mu) for e in (0.3, 0.9) for mu in (0.0, 0.2, 0.5)]
    assert [p.name for p in sweep.points] == [f"study-{i:03d}" for i in range(6)]
    assert sweep.swept_keys == ["contact.restitution", "contact.friction"]


def test_zip_varies_together_and_crosses_the_grid_then_points_follow(tmp_path):
    sweep = load_sweep(
        _sweep(
            tmp_path,
            '[grid]\n"contact.friction" = [0.0, 0.5]\n'
            '[zip]\n"contact.restitution" = [0.3, 0.9]\n"time.steps" = [10, 20]\n'
            '[[point]]\n"contact.restitution" = 0.5\n',
        )
    )
    assert [p.values for p in sweep.points] == [
        {"contact.friction": 0.0, "contact.restitution": 0.3, "time.steps": 10},
        {"contact.friction": 0.0, "contact.restitution": 0.9, "time.steps": 20},
        {"contact.friction": 0.5, "contact.restitution": 0.3, "time.steps": 10},
        {"contact.friction": 0.5, "contact.restitution": 0.9, "time.steps": 20},
        {"contact.restitution": 0.5},
    ]


def test_fixed_keys_come_first_and_names_follow_the_template(tmp_path):
    sweep = load_sweep(
        _sweep(
            tmp_path,
            'name = "q{particle.0.charge}-v{particle.0.velocity}-{index}"\n'
            '[set]\n"time.steps" = 50\n'
            '[[point]]\n"particle.0.charge" = 2e-11\n"particle.0.velocity" = [0.5, 0.0, 0.0]\n'
            '[[point]]\n"particle.0.charge" = 1e20\n"particle.0.velocity" = [1, 0, 0]\n',
        )
    )
    assert [p.name for p in sweep.points] == ["q2e-11-v0.5_0.0_0.0-000", "q1e20-v1_0_0-001"]
    assert sweep.points[0].overrides == (
        "time.steps=50",
        "particle.0.charge=2e-11",
        "particle.0.velocity=[0.5, 0.0, 0.0]",
    )


@pytest.mark.parametrize(
    "value", [1e-11, 0.1 + 0.2, -3, True, "auto", 'a "quoted" name', [1.0, 2e-300], {"a": 1}]
)
def test_values_reach_the_run_unchanged_through_set(value):
    """A point's value goes to `edem run --set` as TOML text: it must parse back equal."""
    assert parse_override_value(toml_value(value)) == value


@pytest.mark.parametrize(
    "body, fragments",
    [
        ('[zip]\n"a.b" = [1, 2]\n"c.d" = [1]\n', ["[zip]", "one length"]),
        ('[grid]\n"a.b" = 3\n', ["grid", "non-empty list"]),
        ('[grid]\n"a.b" = []\n', ["grid", "non-empty list"]),
        ('[set]\n"time.steps" = 5\n', ["no runs"]),
        ('[grid]\n"a.b" = [1]\n[zip]\n"a.b" = [1]\n', ["both"]),
        ('colour = 1\n[grid]\n"a.b" = [1]\n', ["unknown key 'colour'", "grid"]),
        ('name = "fixed"\n[grid]\n"a.b" = [1, 2]\n', ["several runs", "fixed"]),
        ('name = "{nope}"\n[grid]\n"a.b" = [1]\n', ["{nope}", "a.b"]),
        (
            '[grid]\n"a" = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]\n"b" = '
            + str(list(range(10001)))
            + "\n",
            ["100010 runs", "at most"],
        ),
    ],
)
def test_bad_sweep_files_name_the_key(tmp_path, body, fragments):
    with pytest.raises(CaseError) as caught:
        load_sweep(_sweep(tmp_path, body))
    for fragment in fragments:
        assert fragment in str(caught.value)


def test_a_missing_base_case_key_is_named(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[grid]\n"a.b" = [1]\n', encoding="utf-8")
    with pytest.raises(CaseError, match="case = "):
        load_sweep(path)


def test_every_point_is_validated_as_edem_run_would(tmp_path):
    sweep = load_sweep(_sweep(tmp_path, '[grid]\n"contact.restitution" = [0.5, 1.5, 0.7]\n'))
    problems = validate_points(sweep)
    assert len(problems) == 1
    assert "run 1 (study-001)" in problems[0]
    assert "contact.restitution" in problems[0]


def test_a_missing_base_case_is_named_once(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('case = "nowhere.toml"\n[grid]\n"a.b" = [1, 2]\n', encoding="utf-8")
    with pytest.raises(CaseError, match=r"'nowhere\.toml'.*does not exist"):
        load_sweep(path)
