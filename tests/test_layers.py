"""The house: every import goes down the layers, the command line is a leaf, the models import
nothing of pptc (they ship inside FMUs), no module takes another's private names, and no module
or function outgrows its room (400 and 60 lines)."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FOLDERS = {"pptc": "pptc", "plant": "pptc.plant", "controller": "pptc.controller", "reference": "pptc.reference",
           "fmus": "pptc.fmus"}
"""Repository folder -> the package it is installed as (pyproject.toml's package-dir)."""

LAYERS = {"pptc.errors": 0, "pptc.version": 0, "pptc.names": 0, "pptc.plant": 1, "pptc.controller": 1, "pptc.reference": 1, "pptc.fmus": 1,
          "pptc.master": 2, "pptc.oracle": 2, "pptc.config": 3, "pptc.fmubuild": 4, "pptc.results": 5,
          "pptc.figures": 6, "pptc.batch": 6, "pptc.report": 6, "pptc.runner": 7, "pptc.studies": 8, "pptc.export": 8, "pptc.designer": 9, "pptc.api": 10, "pptc.cli": 11,
          "pptc": 12}
"""Each part's floor, from the bottom up: a module imports only from its own part and from parts on
floors below (the package's face, ``pptc/__init__.py``, on top)."""

MODELS = {"pptc.plant", "pptc.controller", "pptc.reference", "pptc.fmus"}


def _modules():
    for folder, package in FOLDERS.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            rel = path.relative_to(ROOT / folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            yield ".".join([package, *parts]), path, path.name == "__init__.py"


MODULES = {name: (path, is_pkg) for name, path, is_pkg in _modules()}


def _part(name: str) -> str:
    """The part of ``name``: the longest key of :data:`LAYERS` it is in."""
    best = max((key for key in LAYERS if name == key or name.startswith(key + ".")), key=len, default=None)
    assert best is not None, name
    return best


def _imports(name: str, path: Path, is_pkg: bool):
    """(line, imported module, imported names) of every import in the module ``name``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name if is_pkg else name.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name, []
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            yield node.lineno, module, [a.name for a in node.names]


def _ours(module: str) -> bool:
    return module == "pptc" or module.startswith("pptc.")


def test_every_import_goes_down_the_layers_and_the_models_import_nothing_of_pptc():
    wrong = []
    for name, (path, is_pkg) in MODULES.items():
        here = _part(name)
        for line, module, names in _imports(name, path, is_pkg):
            if not _ours(module):
                continue
            targets = [module] + [f"{module}.{n}" for n in names if f"{module}.{n}" in MODULES]
            for target in targets:
                there = _part(target)
                if there == here or (here == "pptc" and name == "pptc"):
                    continue
                if here in MODELS:
                    wrong.append(f"{path.relative_to(ROOT)}:{line}: a model imports {target} (models ship alone)")
                elif LAYERS[there] >= LAYERS[here]:
                    wrong.append(f"{path.relative_to(ROOT)}:{line}: {here} (floor {LAYERS[here]}) imports {target} "
                                 f"(floor {LAYERS[there]})")
    assert not wrong, "\n".join(wrong)


def test_nothing_imports_the_command_line():
    wrong = [f"{path.relative_to(ROOT)}:{line}: imports {module}"
             for name, (path, is_pkg) in MODULES.items() if _part(name) != "pptc.cli"
             for line, module, _ in _imports(name, path, is_pkg) if module.startswith("pptc.cli")]
    assert not wrong, "\n".join(wrong)


def test_no_module_takes_another_modules_private_names():
    wrong = []
    for name, (path, is_pkg) in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        aliases = set()
        for line, module, names in _imports(name, path, is_pkg):
            if _ours(module) and module != name:
                wrong += [f"{path.relative_to(ROOT)}:{line}: from {module} import {n}" for n in names
                          if n.startswith("_") and not n.startswith("__")]
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                aliases |= {(a.asname or a.name) for a in node.names if _ours(a.name)}
            elif isinstance(node, ast.ImportFrom) and node.level:
                aliases |= {(a.asname or a.name) for a in node.names}
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases \
                    and node.attr.startswith("_") and not node.attr.startswith("__"):
                wrong.append(f"{path.relative_to(ROOT)}:{node.lineno}: {node.value.id}.{node.attr}")
    assert not wrong, "\n".join(wrong)


DECLARATIVE = {"pptc/fmus/controller_fmu.py:controller_interface"}
"""Functions that are tables written as code (one line per variable), exempt from the 60-line rule."""


@pytest.mark.parametrize("limit_module, limit_function", [(400, 60)])
def test_no_module_over_400_lines_and_no_function_over_60(limit_module, limit_function):
    long = []
    for name, (path, _) in MODULES.items():
        text = path.read_text(encoding="utf-8")
        lines = text.count("\n") + 1
        if lines > limit_module:
            long.append(f"{path.relative_to(ROOT)}: {lines} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > limit_function and f"{name.replace('.', '/')}:{node.name}" not in DECLARATIVE:
                    long.append(f"{path.relative_to(ROOT)}:{node.lineno}: {node.name}, {length} lines")
    assert not long, "\n".join(long)
