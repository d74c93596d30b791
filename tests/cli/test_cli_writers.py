"""Every registered output writer (io/writers.py, WRITERS), named in [output] writers: its
files appear in the run folder on a fresh run, --resume continues them exactly as an
uninterrupted run writes them, and --overwrite counts them as the run's own. A writer
registered later is run by this test without further work."""

from __future__ import annotations

import pytest
from cli_helpers import (
    assert_ok,
    colliding_case,
    exactly_equal,
    h5_datasets,
    run_many,
    write,
)

from edem_cli.io.writers import WRITERS

STEPS = 300


def _case(name: str, writer: str, steps: int) -> str:
    text = colliding_case(name, steps=steps)
    return text + f'\n[output]\nwriters = ["{writer}"]\n'


def _same(a, b) -> bool:
    if a.suffix == ".h5":
        x, y = h5_datasets(a), h5_datasets(b)
        return sorted(x) == sorted(y) and all(exactly_equal(x[k], y[k]) for k in x)
    return a.read_bytes() == b.read_bytes()


@pytest.mark.parametrize("writer", WRITERS.names())
def test_writer_files_resume_exactly(tmp_path, writer):
    write(tmp_path / "straight.toml", _case("straight", writer, STEPS))
    write(tmp_path / "split.toml", _case("split", writer, 137))
    straight, split = run_many(
        [(tmp_path, ["run", "straight.toml"]), (tmp_path, ["run", "split.toml"])]
    )
    assert_ok(straight)
    assert_ok(split)
    (resumed,) = run_many(
        [(tmp_path, ["run", "split.toml", "--resume", "--set", f"time.steps={STEPS}"])]
    )
    assert_ok(resumed)
    files = [f for f in WRITERS[writer].files if not f.endswith(".tmp")]
    for name in files:
        a, b = tmp_path / "runs" / "straight" / name, tmp_path / "runs" / "split" / name
        assert a.exists(), f"{writer} did not write {name}"
        if name != "checkpoint.h5":  # the checkpoint keeps the run's own case text
            assert _same(a, b), f"{name} of the resumed run differs"
    (again,) = run_many([(tmp_path, ["run", "straight.toml", "--overwrite"])])
    assert_ok(again)
    for name in files:
        assert (tmp_path / "runs" / "straight" / name).exists()
