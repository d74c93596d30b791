"""What a new user meets at the command line: --version, checking several cases, `edem info`
on several runs and on a checkpoint, the warning for charges that nothing acts on, the hint
to resume from the folder's own case, bare words in --set, punctuated unknown-key messages,
vectors on one line, and the JSON schema of the case file (checked with jsonschema against
the shipped cases and against a typo)."""

from __future__ import annotations

import json
import os
import pty
import select
import shutil
import signal
import subprocess
import time
import tomllib
from pathlib import Path

import jsonschema
import pytest
from cli_helpers import (
    assert_bad_input,
    assert_ok,
    case_text,
    edem_command,
    particle,
    run_edem,
    run_many,
    table,
    write,
)

import edem_cli

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
CHARGED = case_text(name="charged", particles=[particle(charge=1e-14)])
PLAIN = case_text(name="plain")


def test_version_prints_the_package_version(tmp_path):
    result = run_edem(tmp_path, "--version")
    assert_ok(result)
    assert result.stdout.strip() == f"edem {edem_cli.__version__}"


def test_check_checks_every_case_and_fails_if_any_is_bad(tmp_path):
    write(tmp_path / "a.toml", PLAIN)
    write(tmp_path / "b.toml", CHARGED)
    write(tmp_path / "bad.toml", PLAIN.replace("steps = 10", "steps = -1"))
    good = run_edem(tmp_path, "check", "a.toml", "b.toml")
    assert_ok(good)
    assert "# a.toml" in good.stdout and "# b.toml" in good.stdout
    assert good.stdout.count("# resolved case") == 2
    mixed = run_edem(tmp_path, "check", "a.toml", "bad.toml", "b.toml")
    assert mixed.returncode == 2
    assert "# a.toml" in mixed.stdout and "# b.toml" in mixed.stdout  # checked past the bad
    assert "time.steps" in mixed.stderr and "1 of 3 case files are bad" in mixed.stderr


def test_check_prints_vectors_on_one_line(tmp_path):
    write(tmp_path / "case.toml", case_text(gravity=[0.0, 0.0, -9.81]))
    result = run_edem(tmp_path, "check", "case.toml")
    assert_ok(result)
    assert "gravity = [0.0, 0.0, -9.81]" in result.stdout
    assert "semi_axes = [0.0015, 0.001, 0.0005]" in result.stdout
    resolved = result.stdout.split("# derived quantities")[0]
    assert tomllib.loads(resolved)["field"]["gravity"] == [0.0, 0.0, -9.81]


def test_charges_without_electrostatics_are_warned_about(tmp_path):
    write(tmp_path / "charged.toml", CHARGED)
    write(tmp_path / "field.toml", PLAIN + table("field", external=[0.0, 0.0, 1e5]))
    write(tmp_path / "plain.toml", PLAIN)
    charged, field, plain = run_many(
        [
            (tmp_path, ["run", f"{name}.toml", "--out", name])
            for name in ("charged", "field", "plain")
        ]
    )
    for result in (charged, field, plain):
        assert_ok(result)
    assert "warning: 1 particle carries charge, but electrostatics.enabled = false" in (
        charged.stderr
    )
    assert "field.external is set, but electrostatics.enabled = false" in field.stderr
    assert "electrostatics" not in plain.stderr


def test_a_changed_case_on_resume_points_to_the_folders_own_case(tmp_path):
    write(tmp_path / "case.toml", PLAIN)
    assert_ok(run_edem(tmp_path, "run", "case.toml", "--set", "time.steps=5"))
    changed = run_edem(tmp_path, "run", "case.toml", "--resume", "--set", "contact.friction=0.5")
    folder = Path("runs") / "plain"
    assert_bad_input(changed, "contact.friction",
                     f"edem run {folder / 'case.toml'} --out {folder} --resume")  # fmt: skip
    assert_ok(run_edem(tmp_path, "run", str(folder / "case.toml"), "--out", str(folder),
                       "--resume", "--set", "time.steps=10"))  # fmt: skip


def test_set_takes_bare_words_for_strings(tmp_path):
    write(tmp_path / "case.toml", PLAIN)
    result = run_edem(tmp_path, "run", "case.toml", "--set", "name=renamed",
                      "--set", "contact.friction_model=sliding")  # fmt: skip
    assert_ok(result)
    resolved = tomllib.loads((tmp_path / "runs" / "renamed" / "case.toml").read_text())
    assert resolved["contact"]["friction_model"] == "sliding"


@pytest.mark.parametrize(
    "key, message",
    [
        ("contact.frction", "contact.frction: unknown key; did you mean 'friction'? Allowed"),
        ("contact.zzz", "contact.zzz: unknown key. Allowed keys here: "),
    ],
)
def test_unknown_key_messages_are_punctuated(tmp_path, key, message):
    write(tmp_path / "case.toml", PLAIN)
    result = run_edem(tmp_path, "check", "case.toml", "--set", f"{key}=0.1")
    assert_bad_input(result, message)
    assert result.stderr.rstrip().endswith(".")


def test_info_shows_several_runs_as_a_table_and_reads_a_checkpoint(tmp_path):
    write(tmp_path / "case.toml", PLAIN)
    assert_ok(run_edem(tmp_path, "run", "case.toml", "--out", "done"))
    assert_ok(run_edem(tmp_path, "run", "case.toml", "--out", "half", "--set", "time.steps=5"))
    table_result = run_edem(tmp_path, "info", "done", "half", "half/checkpoint.h5")
    assert_ok(table_result)
    rows = [line.split() for line in table_result.stdout.splitlines()]
    assert rows[0][:2] == ["run", "state"]
    assert rows[1][:3] == ["done", "finished", "1"] and "10 of 10" in table_result.stdout
    assert rows[2][:2] == ["half", "finished"]  # its case asks for 5 steps
    assert rows[3][:2] == ["half/checkpoint.h5", "finished"]
    single = run_edem(tmp_path, "info", "done/checkpoint.h5")
    assert_ok(single)
    assert "step 10 of 10" in single.stdout and "checkpoint           step 10" in single.stdout
    missing = run_edem(tmp_path, "info", "done", "nothing")
    assert missing.returncode == 2 and "unreadable" in missing.stdout


def test_schema_accepts_every_shipped_case_and_names_a_typo(tmp_path):
    result = run_edem(tmp_path, "schema")
    assert_ok(result)
    schema = json.loads(result.stdout)
    jsonschema.Draft7Validator.check_schema(schema)
    validator = jsonschema.Draft7Validator(schema)
    cases = sorted(CONFIGS.glob("*.toml"))
    assert len(cases) >= 4
    for path in cases:
        errors = [error.message for error in validator.iter_errors(tomllib.loads(path.read_text()))]
        assert not errors, (path.name, errors)
    case = tomllib.loads((CONFIGS / "pour.toml").read_text())
    case["contact"]["frction"] = 0.3
    case["electrostatics"] = {"backend": "fastest"}
    messages = " | ".join(error.message for error in validator.iter_errors(case))
    assert "'frction' was unexpected" in messages
    assert "'fastest' is not one of" in messages and "'direct'" in messages


def _stderr_on_a_terminal(tmp_path, environment, until: str | None, timeout: float = 120):
    """Run `edem run case.toml` with stderr on a pseudo-terminal (a progress bar shows);
    return what it printed, stopping it (SIGTERM) once `until` appears."""
    main, terminal = pty.openpty()
    process = subprocess.Popen(edem_command("run", "case.toml", "--out", "run"), cwd=tmp_path,
                               stdout=subprocess.DEVNULL, stderr=terminal,
                               env={**os.environ, **environment})  # fmt: skip
    os.close(terminal)
    text, deadline = "", time.monotonic() + timeout
    try:
        while time.monotonic() < deadline and (until is None or until not in text):
            ready, _, _ = select.select([main], [], [], 0.2)
            if ready:
                try:
                    chunk = os.read(main, 4096)
                except OSError:
                    break  # the run ended: the terminal closed
                if not chunk:
                    break
                text += chunk.decode(errors="replace")
            elif process.poll() is not None:
                break
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
        process.wait(timeout=60)
        os.close(main)
    return text


def test_the_first_compilation_says_so_on_a_terminal(tmp_path):
    write(tmp_path / "case.toml", PLAIN)
    note = "compiling the numba kernels"
    empty = tmp_path / "no-cache"
    empty.mkdir()
    assert note in _stderr_on_a_terminal(tmp_path, {"NUMBA_CACHE_DIR": str(empty)}, until=note)
    shutil.rmtree(tmp_path / "run", ignore_errors=True)
    assert note not in _stderr_on_a_terminal(tmp_path, {}, until=None)
