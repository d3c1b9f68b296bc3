"""The type check: mypy, configured in pyproject.toml's [tool.mypy], finds no error in pptc and the
model packages (pptc.plant, pptc.controller, pptc.reference, pptc.fmus: the links inside pptc/ to the
repository's top-level folders, which is how mypy and editors see them as one tree).

It runs with the suite, so the README's test command (which CI runs verbatim) covers it
(docs/decisions.md, "The type check is a test")."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
MODELS = ("plant", "controller", "reference", "fmus")

pytestmark = pytest.mark.xdist_group("type_check")


def test_the_model_packages_are_links_inside_pptc():
    for name in MODELS:
        link = ROOT / "pptc" / name
        assert link.is_symlink() and link.resolve() == ROOT / name, f"pptc/{name} is not a link to ../{name}"


def test_mypy_finds_no_error_in_pptc_and_the_model_packages():
    done = subprocess.run([sys.executable, "-m", "mypy"], cwd=ROOT, capture_output=True, text=True, timeout=600)
    out = done.stdout + done.stderr
    assert done.returncode == 0, out[-6000:]
    checked = re.search(r"no issues found in (\d+) source files", out)
    assert checked, out[-2000:]
    sources = [p for p in (ROOT / "pptc").rglob("*.py") if "__pycache__" not in p.parts]
    sources += [p for name in MODELS for p in (ROOT / name).rglob("*.py") if "__pycache__" not in p.parts]
    assert int(checked.group(1)) >= len(sources), f"mypy checked {checked.group(1)} files of {len(sources)}:\n{out}"
