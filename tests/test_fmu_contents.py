"""What an FMU carries: its scalar code and what that imports, nothing else; its source hash
covers exactly that and the build code that writes into it, so an edit elsewhere rebuilds no FMU.

No module is named here as shipped or not: what the FMUs import is read from the sources
(pptc.fmubuild.closure), and the tests edit what that reading leaves out and what it keeps.
"""

from __future__ import annotations

import ast
import json
import shutil
import zipfile
from pathlib import Path

import pytest

from pptc.errors import BuildError
from pptc.fmubuild import VARIANTS, build_all, builtin_variant
from pptc.fmubuild import builder
from pptc.fmubuild.closure import package_closure

ROOT = Path(__file__).resolve().parent.parent
SOURCES = ("fmus", "plant", "controller", "reference")
ONE_OF_EACH = ("PptcPlantExample1", "PptcControllerN2", "PptcReference")


def _package_files(folder: Path) -> set[str]:
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*.py") if "__pycache__" not in p.parts}


def _shipped_package_files(fmu: Path) -> tuple[str, set[str]]:
    with zipfile.ZipFile(fmu) as z:
        core = json.loads(z.read("resources/pptc_variant.json"))["core"]
        prefix = f"resources/{core}/"
        return core.split("_")[1], {n[len(prefix):] for n in z.namelist() if n.startswith(prefix) and n.endswith(".py")}


def test_each_fmu_ships_what_its_script_imports_and_nothing_else(built_fmus):
    for name, path in built_fmus.items():
        package, files = _shipped_package_files(path)
        wanted = {p.as_posix() for p in builder.shipped(builtin_variant(name)).package}
        assert files == wanted, name
        assert files <= _package_files(ROOT / package), name
    with zipfile.ZipFile(built_fmus["PptcPlantExample1"]) as z:
        plant = [z.read(n).decode() for n in z.namelist() if "/pptcfmu_plant_" in n and n.endswith(".py")]
    imported = {alias.name for text in plant for node in ast.walk(ast.parse(text)) if isinstance(node, ast.Import)
                for alias in node.names}
    imported |= {node.module for text in plant for node in ast.walk(ast.parse(text))
                 if isinstance(node, ast.ImportFrom) and not node.level}
    assert "numpy" not in imported        # the plant's scalar code needs no numpy: its array path is not shipped


def test_the_hash_reads_only_what_ships_and_what_writes_it():
    for variant in VARIANTS:
        for fmi in (2, 3):
            files = builder.hashed_files(variant, fmi)
            paths = [path.resolve() for _, path in files]
            assert not [p for p in paths if (ROOT / "pptc" / "batch") in p.parents or (ROOT / "tests") in p.parents]
            closure = builder.shipped(variant, fmi)
            build_code = [p for p in paths if (ROOT / "pptc") in p.parents]
            assert {p.stem for p in build_code} == set(builder.GENERATORS)
            assert len(paths) == len(closure.roles) + len(closure.package) + len(builder.GENERATORS)


@pytest.fixture
def sources(tmp_path, monkeypatch):
    """A copy of the model packages and fmus/ that the builder reads instead of the repository's."""
    copy = tmp_path / "src"
    for name in SOURCES:
        shutil.copytree(ROOT / name, copy / name, ignore=shutil.ignore_patterns("__pycache__", "*.fmu"))
    monkeypatch.setattr(builder, "source_folder", lambda package: copy / package)
    return copy


def _build(out: Path) -> dict[str, str]:
    lines = []
    build_all(out, names=list(ONE_OF_EACH), log=lines.append)
    done = [line.split(": ", 1) for line in lines if line.startswith(("built: ", "up to date: "))]
    return {Path(path).stem: state for state, path in done}


def _edit(path: Path) -> None:
    path.write_text(path.read_text(encoding="utf-8") + "\n# edited\n", encoding="utf-8")


def test_an_edit_of_what_no_fmu_ships_rebuilds_no_fmu_and_an_edit_of_a_shipped_module_does(sources, tmp_path):
    out = tmp_path / "out"
    assert set(_build(out).values()) == {"built"}
    assert set(_build(out).values()) == {"up to date"}
    unshipped = []
    for name in ONE_OF_EACH:
        variant = builtin_variant(name)
        shipped = {p.as_posix() for p in builder.shipped(variant).package}
        unshipped += [sources / variant.package / rel for rel in _package_files(sources / variant.package) - shipped]
    for path in unshipped:          # (none today: the array code is outside the packages, in pptc/batch)
        _edit(path)
    (sources / "plant" / "used_by_tests_only.py").write_text("VALUE = 1\n", encoding="utf-8")   # a module no FMU imports
    (sources / "controller" / "used_by_tests_only.py").write_text("VALUE = 1\n", encoding="utf-8")
    assert set(_build(out).values()) == {"up to date"}
    # one module the plant FMU ships (the last its imports reach, whatever it is called) edited:
    # that FMU is rebuilt, the others are not
    plant = builtin_variant("PptcPlantExample1")
    _edit(sources / "plant" / builder.shipped(plant).package[-1])
    assert _build(out) == {"PptcPlantExample1": "built", "PptcControllerN2": "up to date",
                           "PptcReference": "up to date"}
    _edit(sources / "fmus" / "core.py")                       # shipped by every FMU
    assert set(_build(out).values()) == {"built"}


def _package(tmp_path: Path, files: dict) -> Path:
    folder = tmp_path / "pkg"
    folder.mkdir()
    for name, text in files.items():
        (folder / name).write_text(text, encoding="utf-8")
    return folder


def test_the_closure_follows_relative_imports_only_and_refuses_what_cannot_ship_alone(tmp_path):
    other = tmp_path / "other"
    other.mkdir()
    (other / "shared.py").write_text("X = 1\n", encoding="utf-8")
    folder = _package(tmp_path, {"__init__.py": "from .a import f\nfrom . import b\nimport math\n",
                                 "a.py": "def f():\n    from .c import g\n    return g\n",
                                 "b.py": "from .shared import X\n", "c.py": "g = 2\n", "unused.py": "import numpy\n"})
    (folder / "shared.py").symlink_to(other / "shared.py")         # a module shared by two packages
    assert [p.as_posix() for p in package_closure(folder)] == ["__init__.py", "a.py", "b.py", "c.py", "shared.py"]
    for text, problem in (("from pptc.errors import BuildError\n", "ships alone"),
                          ("from ..elsewhere import x\n", "out of its package"),
                          ("import importlib\nm = importlib.import_module('pkg.c')\n", "dynamic import"),
                          ("from .missing import x\n", "no module missing")):
        (folder / "__init__.py").write_text(text, encoding="utf-8")
        with pytest.raises(BuildError, match=problem) as info:
            package_closure(folder)
        assert "\n" not in str(info.value)


def test_the_run_side_states_the_reason_output_itself():
    """pptc/runner/prepare.py imports nothing of the FMU side; its statement of the convention agrees."""
    from pptc.fmus.core import ERROR_MESSAGE
    from pptc.runner.prepare import REASON_OUTPUT

    assert REASON_OUTPUT == (ERROR_MESSAGE, "String")
    tree = ast.parse((ROOT / "pptc" / "runner" / "prepare.py").read_text(encoding="utf-8"))
    modules = {("." * node.level) + (node.module or "") for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    modules |= {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names}
    sides = ("fmus", "plant", "controller", "reference")
    assert not [m for m in modules if m.lstrip(".").split(".")[0] in sides or any(f"pptc.{s}" in m for s in sides)]
