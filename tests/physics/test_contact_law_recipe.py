"""docs/architecture.md, "Add a contact law", tried on a copy of the package.

A law is a branch of the compiled contact kernel, so it cannot be registered from a test at
run time as a backend or a writer can. This test follows the recipe on a copy of edem_cli in
a temporary folder: a code constant and a branch in kernels/hertz.py, an entry in
contact_laws.py. Then, in a subprocess that imports the copy (with its own numba cache), the
law's name validates, a misspelt one is a case error listing it, and the contact tests
parametrised over FRICTION_LAWS (tests/physics/test_contact_laws.py) run the new law and pass,
without being edited. The copy goes with the temporary folder.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import edem_cli

HERE = Path(__file__).parent

CODE = '''SLIDING = 1
STIFF_SLIDING = 2
"""Recipe test: sliding friction regularised over half the slip speed."""
'''
BRANCH = """    elif model == STIFF_SLIDING:
        speed = np.sqrt(vt0 * vt0 + vt1 * vt1 + vt2 * vt2)
        ft0 = ft1 = ft2 = 0.0
        if speed > 0.0:
            along = -min(limit, 2.0 * np.sqrt(m_star * k_t) * speed) / speed
            ft0, ft1, ft2 = along * vt0, along * vt1, along * vt2
        kept = (0.0, 0.0, 0.0)
    else:
"""
ENTRY = """
FRICTION_LAWS.register(
    "stiff_sliding", ContactLaw("STIFF_SLIDING", "sliding, regularised over half the speed")
)
"""


def _apply_recipe(package: Path) -> None:
    hertz = package / "kernels" / "hertz.py"
    text = hertz.read_text(encoding="utf-8")
    unknown = "    else:\n        # A code no branch implements"
    assert text.count("SLIDING = 1\n") == 1 and text.count(unknown) == 1, (
        "kernels/hertz.py no longer has the shape the recipe describes: update the recipe in "
        "docs/architecture.md and this test"
    )
    text = text.replace("SLIDING = 1\n", CODE).replace(unknown, BRANCH + unknown[10:])
    hertz.write_text(text, encoding="utf-8")
    laws = package / "contact_laws.py"
    laws.write_text(laws.read_text(encoding="utf-8") + ENTRY, encoding="utf-8")


CHECK = """
import pytest
from edem_cli.config import validate_case
from edem_cli.contact_laws import FRICTION_LAWS
from edem_cli.errors import CaseError
from test_registries import _with
assert "stiff_sliding" in FRICTION_LAWS.names()
validate_case(_with("contact.friction_model", "stiff_sliding"), "case.toml")
try:
    validate_case(_with("contact.friction_model", "stiff_slidin"), "case.toml")
except CaseError as exc:
    assert "'stiff_sliding'" in str(exc)
else:
    raise AssertionError("a misspelt law was accepted")
print("validated")
"""


@pytest.mark.slow  # its copy compiles every kernel afresh: minutes on two cores
def test_contact_law_recipe(tmp_path):
    package = tmp_path / "edem_cli"
    shutil.copytree(
        Path(edem_cli.__file__).parent, package, ignore=shutil.ignore_patterns("__pycache__")
    )
    _apply_recipe(package)
    env = dict(
        os.environ,
        PYTHONPATH=os.pathsep.join([str(tmp_path), str(HERE.parent / "unit")]),
        NUMBA_CACHE_DIR=str(tmp_path / "numba-cache"),
    )
    checked = subprocess.run(
        [sys.executable, "-c", CHECK],
        env=env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert checked.returncode == 0 and "validated" in checked.stdout, checked.stderr[-2000:]
    tests = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            str(HERE / "test_contact_laws.py"),
            "-k",
            "stiff_sliding",
            "-q",
            "-p",
            "no:cacheprovider",
        ],
        env=env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert tests.returncode == 0, tests.stdout[-3000:] + tests.stderr[-2000:]
    # both law tests of test_contact_laws.py took the new law, and it is the copy's
    assert "2 passed" in tests.stdout, tests.stdout[-2000:]
