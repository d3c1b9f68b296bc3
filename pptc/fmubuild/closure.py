"""What an FMU ships: its script and the import closure of the script, read from the sources.

Nothing is imported: the script and every module it reaches are parsed with :mod:`ast` and their
imports followed, as :mod:`modulefinder` would, within the project's own code.

- The FMU side (``fmus/``: the script, the adapter, ``core.py``, the FMI layer) ships its modules
  renamed, so they cannot import each other by name: they import through the variant file,
  ``importlib.import_module(_VARIANT["<key>"])`` or ``importlib.import_module(_VARIANT["core"] +
  ".<module>")`` (the variant may also be called ``_BUILT`` or ``variant``, and ``_BUILT["<key>"] if
  _BUILT else ...`` is read as its first branch, the one that runs in an FMU). The builder says which file each key names (:func:`fmu_closure`'s ``roles``;
  ``core`` is the model package); any other dynamic import, a relative import or an import of
  ``pptc`` there is refused (the FMU could not run it).
- The model package (``plant``, ``controller``, ``reference``) imports itself with relative imports
  only: ``from .x import y``, ``from . import x``, ``from .x.y import z``, anywhere in a module
  (also inside a function: it may run in the FMU). A submodule brings its parent packages'
  ``__init__.py``. An import of ``pptc``, a relative import out of the package or a dynamic import
  is refused. Other absolute imports (the standard library, numpy) are the host's.

So a module of a model package that the FMU's code does not import (the batch engine's array code,
a module only tests use) is not shipped, and its edits rebuild no FMU
(:func:`pptc.fmubuild.builder.source_hash` covers what :func:`fmu_closure` lists).
"""

from __future__ import annotations

import ast
import functools
from dataclasses import dataclass
from pathlib import Path

from ..errors import BuildError

__all__ = ["Closure", "fmu_closure", "package_closure"]

_VARIANT_NAME = "_VARIANT"
_VARIANT_NAMES = (_VARIANT_NAME, "_BUILT", "variant")
"""The names the variant file (its parsed JSON) goes by in ``fmus/``: the adapters read it into
``_BUILT`` and hand it to :func:`pptc.fmus.core.wrapped` as ``variant``."""
_CORE = "core"
"""The variant file's key of the model package (``pptcfmu_<package>_<hash>``)."""


@dataclass(frozen=True)
class Closure:
    """What one FMU ships: ``roles`` (variant key -> file of ``fmus/``, ``script`` first) and
    ``package`` (the model package's files it imports, as paths relative to the package folder)."""

    roles: dict
    package: tuple


def _parse(path: Path) -> ast.Module:
    """The module's tree, parsed once per process and file version (every run asks whether its FMUs
    are up to date, which reads their closures)."""
    try:
        st = path.stat()
        return _parsed(str(path), st.st_size, st.st_mtime_ns)
    except (OSError, SyntaxError, ValueError) as exc:
        raise BuildError(f"cannot read what it imports: {exc}", path) from None


@functools.lru_cache(maxsize=256)
def _parsed(path: str, size: int, mtime_ns: int) -> ast.Module:
    data = Path(path).read_bytes()
    try:
        return ast.parse(data, filename=path)
    except SystemError:     # CPython 3.11's spurious "AST constructor recursion depth mismatch" when another
        return ast.parse(data, filename=path)    # thread parses at the same time (python/cpython#106905): once more


def _variant_key(node) -> tuple[str, str] | None:
    """``(key, submodule)`` of ``_VARIANT["key"]`` or ``_VARIANT["key"] + ".sub"`` (or of the branch
    ``_BUILT["key"] if _BUILT else ...`` that runs in an FMU); None for anything else."""
    if isinstance(node, ast.IfExp) and isinstance(node.test, ast.Name) and node.test.id in _VARIANT_NAMES:
        node = node.body
    sub = ""
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add) and isinstance(node.right, ast.Constant) \
            and isinstance(node.right.value, str) and node.right.value.startswith("."):
        node, sub = node.left, node.right.value[1:]
    if isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name) and node.value.id in _VARIANT_NAMES \
            and isinstance(node.slice, ast.Constant) and isinstance(node.slice.value, str):
        return node.slice.value, sub
    return None


def _dynamic_imports(tree: ast.Module):
    """``(line, argument)`` of every ``importlib.import_module(...)`` and ``__import__(...)`` call."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else func.id if isinstance(func, ast.Name) else None
            if name in ("import_module", "__import__"):
                yield node.lineno, node.args[0] if node.args else None


def _fmu_side_imports(path: Path) -> list[tuple[str, str]]:
    """The ``(key, submodule)`` pairs an FMU-side module imports through the variant file."""
    tree = _parse(path)
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level:
            raise BuildError("a relative import cannot run in an FMU (its modules are renamed there): import "
                             "through the variant file", path, f"line {node.lineno}")
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [node.module or ""]
        else:
            continue
        for name in names:
            if name.split(".")[0] in ("pptc", "fmus", "plant", "controller", "reference"):
                raise BuildError(f"imports {name}, which an FMU does not ship under that name: import through the "
                                 f"variant file", path, f"line {node.lineno}")
    found = []
    for line, argument in _dynamic_imports(tree):
        key = _variant_key(argument)
        if key is None:
            raise BuildError("a dynamic import whose module cannot be read from the source (only "
                             f"importlib.import_module({_VARIANT_NAME}[\"key\"] [+ \".module\"]) is followed)", path,
                             f"line {line}")
        found.append(key)
    return found


def fmu_closure(script: Path, roles: dict, package_dir: Path) -> Closure:
    """What the FMU of ``script`` ships.

    Parameters
    ----------
    script : Path
        The FMU script (``fmus/fmi2_script.py`` or ``fmi3_script.py``).
    roles : dict
        Variant key -> the ``fmus/`` file it names (``adapter``, ``layer``, ``fmucore``); the key
        ``core`` names the model package, whose folder is ``package_dir``.
    package_dir : Path

    Raises
    ------
    pptc.errors.BuildError
        A module imports what an FMU cannot ship, or through a key ``roles`` does not know (naming
        the file and the line).
    """
    shipped, todo, submodules = {"script": script}, [script], {""}
    while todo:
        path = todo.pop()
        for key, sub in _fmu_side_imports(path):
            if key == _CORE:
                submodules.add(sub)
                continue
            if key not in roles or sub:
                raise BuildError(f"imports _VARIANT[{key!r}]{' + ' + repr('.' + sub) if sub else ''}, which the "
                                 f"builder does not write into the variant file", path)
            if key not in shipped:
                shipped[key] = roles[key]
                todo.append(roles[key])
    return Closure(shipped, package_closure(package_dir, sorted(submodules)))


def _module_file(package_dir: Path, parts: list) -> Path | None:
    """The file of the module ``parts`` (relative to the package; [] is the package itself), or None."""
    base = package_dir.joinpath(*parts)
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    if parts and base.with_name(base.name + ".py").is_file():
        return base.with_name(base.name + ".py")
    return None


def _relative_imports(package_dir: Path, path: Path) -> list[list]:
    """Each module (as parts relative to the package) that the package module ``path`` imports."""
    rel = path.relative_to(package_dir).with_suffix("").parts
    here = list(rel[:-1])                   # the package the module is in (a package's __init__: itself)
    tree = _parse(path)
    for line, _ in _dynamic_imports(tree):
        raise BuildError("a dynamic import in a model package cannot be followed (an FMU ships only what "
                         "its modules import)", path, f"line {line}")
    wanted = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import) or (isinstance(node, ast.ImportFrom) and not node.level):
            for name in [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]:
                if name.split(".")[0] == "pptc":
                    raise BuildError(f"imports {name}: a model package ships alone, with relative imports only",
                                     path, f"line {node.lineno}")
            continue
        if not isinstance(node, ast.ImportFrom):
            continue
        if node.level - 1 > len(here):
            raise BuildError("a relative import out of its package (a model package ships alone)", path,
                             f"line {node.lineno}")
        base = here[:len(here) - (node.level - 1)] + (node.module.split(".") if node.module else [])
        wanted.append(base)
        wanted += [base + [alias.name] for alias in node.names if alias.name != "*"
                   and _module_file(package_dir, base + [alias.name]) is not None]
    return wanted


def package_closure(package_dir: Path, submodules=("",)) -> tuple:
    """The files of the model package at ``package_dir`` that its ``__init__`` and the dotted
    ``submodules`` ("" for the package itself) import, transitively: paths relative to the folder,
    sorted.

    Raises
    ------
    pptc.errors.BuildError
        A module that cannot be shipped alone (see the module docstring), or an import of a module
        the package does not have.
    """
    package_dir = Path(package_dir)
    seen, todo = set(), [[p for p in sub.split(".") if p] for sub in submodules]
    while todo:
        parts = todo.pop()
        for depth in range(len(parts) + 1):        # a submodule runs its parent packages' __init__ first
            path = _module_file(package_dir, parts[:depth])
            if path is None:
                raise BuildError(f"no module {'.'.join(parts[:depth]) or '(the package)'} in {package_dir.name}, "
                                 f"which the FMU imports", package_dir)
            rel = path.relative_to(package_dir)
            if rel not in seen:
                seen.add(rel)
                todo += _relative_imports(package_dir, path)
    return tuple(sorted(seen, key=lambda p: p.as_posix()))
