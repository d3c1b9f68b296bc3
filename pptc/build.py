"""Build the project's FMUs with pythonfmu (``pptc build``).

Each FMU ships, in its ``resources/``, every module under a name unique to the FMU's
content (``pptcfmu_<module>_<hash>``; the hash covers the FMI version):

- the script: ``fmus/fmi2.py`` (FMI 2.0, pythonfmu) or ``fmus/fmi3.py`` (FMI 3.0,
  pythonfmu3), which defines the FMU class from the next three;
- the adapter (``fmus/plant_fmu.py``, ``controller_fmu.py`` or ``reference_fmu.py``),
  ``fmus/core.py`` (the interface description and failure policy) and the FMI layer
  (``fmus/support.py`` or ``fmus/support3.py``);
- the numerical package (``plant``, ``controller`` or ``reference``) - the packages use
  relative imports, so renaming is all it takes;
- ``pptc_variant.json``: which model or order, the names above and the source hash.

FMI 3.0 FMUs have the same names and go into the ``fmi3/`` subfolder of the FMU folder
(``pptc build --fmi 3``); a built-in name written ``fmi3/<name>`` (:func:`fmu_path`,
:func:`build_all`) means the FMI 3.0 one.

All pythonfmu FMUs in a process share one interpreter and one ``sys.modules``;
content-hashed names mean two FMUs can share a module only if its code is
identical. An FMU is rebuilt only when its source hash (adapter, packages,
variant, pythonfmu version) differs from the one recorded inside the existing
file.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

__all__ = ["FmuVariant", "VARIANTS", "DEFAULT_BUILD", "CONTROLLER_ORDERS", "controller_variant", "plant_variant",
           "build_all", "build_fmu", "build_description", "build_reference_table", "default_fmu_dir", "source_hash",
           "fmu_path", "FMI_VERSIONS", "FMI3_PREFIX", "split_fmi", "Fmi3Description"]

ROOT = Path(__file__).resolve().parent.parent
FMUS_DIR = ROOT / "fmus"
VARIANT_FILE = "pptc_variant.json"


@dataclass(frozen=True)
class FmuVariant:
    """One FMU to build: an adapter, the package it wraps and its configuration."""

    name: str          # modelIdentifier and file stem
    adapter: str       # file in fmus/
    package: str       # top-level package the adapter wraps
    config: tuple      # (key, value) pairs written to the variant file

    @property
    def filename(self) -> str:
        return f"{self.name}.fmu"


CONTROLLER_ORDERS = range(2, 9)
"""Orders n of the built-in controller FMUs ``PptcControllerN<n>``."""


def controller_variant(order: int) -> FmuVariant:
    """The built-in controller FMU of order ``order`` (2..8), with the generic defaults."""
    if isinstance(order, bool) or not isinstance(order, int) or order not in CONTROLLER_ORDERS:
        raise ValueError(f"controller order must be an integer in {CONTROLLER_ORDERS.start}.."
                         f"{CONTROLLER_ORDERS.stop - 1}, got {order!r}")
    return FmuVariant(f"PptcControllerN{order}", "controller_fmu.py", "controller", (("order", order),))


FMI_VERSIONS = (2, 3)
FMI3_PREFIX = "fmi3/"
"""A built-in FMU's name with this prefix means its FMI 3.0 version (built into ``<dir>/fmi3/``)."""
_LAYERS = {2: ("fmi2.py", "support.py", "pythonfmu"), 3: ("fmi3.py", "support3.py", "pythonfmu3")}


def _check_fmi(fmi) -> int:
    if isinstance(fmi, bool) or fmi not in FMI_VERSIONS:
        raise ValueError(f"FMI version must be one of {', '.join(map(str, FMI_VERSIONS))}, got {fmi!r}")
    return fmi


def split_fmi(name: str) -> tuple[str, int]:
    """``"fmi3/PptcPlantExample1"`` -> ``("PptcPlantExample1", 3)``; a plain name is FMI 2.0."""
    return (name[len(FMI3_PREFIX):], 3) if name.startswith(FMI3_PREFIX) else (name, 2)


def plant_variant(description) -> FmuVariant:
    """The plant FMU of a checked :class:`plant.PlantDescription` (named after it)."""
    return FmuVariant(description.name, "plant_fmu.py", "plant", (("description", description.to_data()),))


def _example_plants() -> tuple[FmuVariant, ...]:
    from plant import EXAMPLES, example_description

    return tuple(plant_variant(example_description(name)) for name in EXAMPLES)


VARIANTS: tuple[FmuVariant, ...] = (_example_plants() + tuple(controller_variant(n) for n in CONTROLLER_ORDERS)
                                    + (FmuVariant("PptcReference", "reference_fmu.py", "reference", ()),))
"""The built-in FMUs: the paper's two plants (from ``plant/examples/*.toml``), one controller FMU
per order 2..8, and the reference signals."""

DEFAULT_BUILD = ("PptcPlantExample1", "PptcPlantExample2", "PptcControllerN3", "PptcControllerN2", "PptcReference")
"""What ``pptc build`` builds without ``--only``, ``--all`` or ``--controller-order``: the paper's examples."""


def default_fmu_dir() -> Path:
    """Where ``pptc build`` writes by default: ``$PPTC_FMU_DIR`` if set, else the project's ``fmus/``."""
    env = os.environ.get("PPTC_FMU_DIR")
    return Path(env) if env else FMUS_DIR


def fmu_path(name: str, out_dir: Path | None = None) -> Path:
    """Path of a built-in FMU by name (``PptcPlantExample1`` ...; ``fmi3/PptcPlantExample1`` for FMI 3.0)."""
    return Path(out_dir or default_fmu_dir()) / f"{name}.fmu"


def _package_files(package: str) -> list[Path]:
    base = ROOT / package
    return sorted(p for p in base.rglob("*.py") if "__pycache__" not in p.parts)


def _shipped_modules(variant: FmuVariant, fmi: int) -> dict[str, Path]:
    """Module role -> source file of the modules an FMU ships (besides its package)."""
    script, layer, _ = _LAYERS[fmi]
    return {"script": FMUS_DIR / script, "adapter": FMUS_DIR / variant.adapter, "fmucore": FMUS_DIR / "core.py",
            "support": FMUS_DIR / layer}


def source_hash(variant: FmuVariant, fmi: int = 2) -> str:
    """SHA-256 over everything that goes into the FMU's behaviour (FMI 2.0 or 3.0 build)."""
    import importlib

    tool = _LAYERS[_check_fmi(fmi)][2]
    h = hashlib.sha256()
    h.update(f"{tool} {importlib.import_module(tool).__version__}\n".encode())
    h.update(json.dumps([variant.name, variant.adapter, variant.package, list(variant.config)] + ([fmi] if fmi != 2
                                                                                                   else []),
                        sort_keys=True).encode())
    files = list(_shipped_modules(variant, fmi).values()) + [Path(__file__)] + _package_files(variant.package)
    for f in files:
        h.update(str(f.relative_to(ROOT)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _recorded_hash(fmu: Path) -> str | None:
    try:
        with zipfile.ZipFile(fmu) as z:
            return json.loads(z.read(f"resources/{VARIANT_FILE}"))["source_hash"]
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


def build_fmu(variant: FmuVariant, out_dir: Path, force: bool = False, fmi: int = 2) -> tuple[Path, bool]:
    """Build one FMU (FMI 2.0 with pythonfmu, or 3.0 with pythonfmu3) into ``out_dir``; returns ``(path, rebuilt)``."""
    _check_fmi(fmi)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / variant.filename
    digest = source_hash(variant, fmi)
    if not force and target.is_file() and _recorded_hash(target) == digest:
        return target, False
    tag = digest[:12]
    core = f"pptcfmu_{variant.package}_{tag}"
    modules = {role: f"pptcfmu_{src.stem}_{tag}" for role, src in _shipped_modules(variant, fmi).items()}
    modules["script"] = f"pptcfmu_{variant.name.lower()}_{tag}"
    with tempfile.TemporaryDirectory(prefix="pptc_build_") as tmp:
        stage = Path(tmp)
        for role, src in _shipped_modules(variant, fmi).items():
            shutil.copy2(src, stage / f"{modules[role]}.py")
        pkg_dir = stage / core
        for f in _package_files(variant.package):
            dest = pkg_dir / f.relative_to(ROOT / variant.package)
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(f, dest)
        config = {"fmu": variant.name, **dict(variant.config), "core": core, "adapter": modules["adapter"],
                  "fmucore": modules["fmucore"], "support": modules["support"], "source_hash": digest}
        if fmi != 2:
            config["fmi"] = fmi
        (stage / VARIANT_FILE).write_text(json.dumps(config, indent=1), encoding="utf-8")
        partial = out_dir / f".{variant.name}.{os.getpid()}.partial"   # unique: builds may run in parallel
        project = [pkg_dir, stage / VARIANT_FILE] + [stage / f"{modules[r]}.py" for r in ("adapter", "fmucore",
                                                                                           "support")]
        saved_path, saved_modules = list(sys.path), set(sys.modules)
        try:
            if fmi == 2:
                from pythonfmu import FmuBuilder

                FmuBuilder.build_FMU(stage / f"{modules['script']}.py", dest=partial.with_suffix(".fmu"),
                                     project_files=project, needsExecutionTool=False, canGetAndSetFMUstate=True,
                                     canSerializeFMUstate=True)
            else:
                from pythonfmu3 import FmuBuilder as Fmu3Builder

                built = Fmu3Builder.build_FMU(stage / f"{modules['script']}.py", dest=stage / "out",
                                              project_files=project, needsExecutionTool=False,
                                              canGetAndSetFMUState=True, canSerializeFMUState=True,
                                              canHandleVariableCommunicationStepSize=True)
                shutil.move(built, partial.with_suffix(".fmu"))
        finally:
            sys.path[:] = saved_path
            for name in set(sys.modules) - saved_modules:   # the staged modules: their files are gone
                if name.startswith("pptcfmu_"):
                    del sys.modules[name]
        _add_bytecode(partial.with_suffix(".fmu"))
        partial.with_suffix(".fmu").replace(target)
    return target, True


def _add_bytecode(fmu: Path) -> None:
    """Add compiled bytecode of the FMU's Python files, for this interpreter, to the archive.

    An FMU is extracted afresh for every run, so without it the FMU's modules are compiled at
    every instantiation (about 30 ms for a plant and a controller: a tenth of a study point's cost
    beyond its loop). The files are ``__pycache__/<name>.<tag>.pyc`` beside each source
    (pythonfmu leaves them out), *checked-hash* pycs (PEP 552): the interpreter compares them with
    the source's hash before using them, so an edited source is compiled as before, and another
    Python version looks for a file of its own tag and ignores these. Compiled unoptimized (``-O``
    bytecode has a name of its own), whatever flags this interpreter runs with."""
    import posixpath
    import py_compile

    tag = sys.implementation.cache_tag
    if tag is None:             # an interpreter that caches no bytecode
        return
    with zipfile.ZipFile(fmu) as z:
        sources = [(info.filename, z.read(info)) for info in z.infolist()
                   if info.filename.startswith("resources/") and info.filename.endswith(".py")]
    with tempfile.TemporaryDirectory(prefix="pptc_pyc_") as tmp, zipfile.ZipFile(fmu, "a", zipfile.ZIP_DEFLATED) as z:
        for i, (name, data) in enumerate(sources):
            src = Path(tmp) / f"{i}.py"
            src.write_bytes(data)
            folder, base = posixpath.split(name)
            cached = posixpath.join(folder, "__pycache__", f"{base[:-3]}.{tag}.pyc")
            py_compile.compile(str(src), cfile=str(Path(tmp) / f"{i}.pyc"), dfile=name, doraise=True,
                               optimize=0, invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH)
            z.write(Path(tmp) / f"{i}.pyc", arcname=cached)


def build_all(out_dir: Path | None = None, force: bool = False, names=None, log=print, fmi: int = 2) -> list[Path]:
    """Build the built-in FMUs ``names`` (default :data:`DEFAULT_BUILD`); unchanged ones are kept.

    ``fmi = 3`` builds their FMI 3.0 versions into ``out_dir``; a name ``fmi3/<name>`` builds
    the FMI 3.0 version of ``<name>`` into ``out_dir/fmi3`` whatever ``fmi`` says (how
    scenarios with ``[experiment] fmi = 3`` name their built-in FMUs).
    """
    _check_fmi(fmi)
    out = Path(out_dir) if out_dir is not None else default_fmu_dir()
    names = DEFAULT_BUILD if names is None else names
    wanted = [split_fmi(n) for n in names]
    unknown = {n for n, _ in wanted} - {v.name for v in VARIANTS}
    if unknown:
        raise ValueError(f"unknown FMU {sorted(unknown)[0]!r}; built-in FMUs: {', '.join(v.name for v in VARIANTS)}")
    jobs = [(v, 3 if version == 3 else fmi, out / "fmi3" if version == 3 else out)
            for v in VARIANTS for version in sorted({ver for n, ver in wanted if n == v.name})]
    paths = []
    for variant, version, where in jobs:
        path, rebuilt = build_fmu(variant, where, force, fmi=version)
        log(f"{'built' if rebuilt else 'up to date'}: {path}")
        paths.append(path)
    return paths


def build_description(path, out_dir: Path | None = None, force: bool = False, log=print, fmi: int | None = None) -> Path:
    """Build the plant FMU of a description file into ``out_dir``; returns its path.

    Rebuilt only when the description (or the plant code) changed: the description's
    data is part of the source hash. A description may not take the name of a
    built-in FMU unless it is that FMU's own shipped file.

    Raises
    ------
    plant.DescriptionError
        For any mistake in the file (one line, naming the key).

    ``fmi = 3`` builds the FMI 3.0 version into ``out_dir``. ``path`` may be a
    :class:`Fmi3Description` (what a scenario with ``[experiment] fmi = 3`` gives): then the
    FMI 3.0 version is built into ``out_dir/fmi3``.
    """
    from plant import DescriptionError, load_description
    from plant.models import EXAMPLES_DIR

    if fmi is None and isinstance(path, Fmi3Description):
        fmi, out_dir = 3, Path(out_dir if out_dir is not None else default_fmu_dir()) / "fmi3"
    fmi = _check_fmi(2 if fmi is None else fmi)

    path = Path(path)
    description = load_description(path)
    builtin = {v.name for v in VARIANTS}
    shipped = path.resolve().parent == EXAMPLES_DIR.resolve()
    if description.name in builtin and not shipped:
        raise DescriptionError(str(path), "name", f"{description.name!r} is the name of a built-in FMU; choose "
                                                  f"another")
    out = Path(out_dir) if out_dir is not None else default_fmu_dir()
    target, rebuilt = build_fmu(plant_variant(description), out, force, fmi=fmi)
    log(f"{'built' if rebuilt else 'up to date'}: {target}")
    return target


class Fmi3Description(type(Path())):
    """A plant description path that is to be built as FMI 3.0 (see :func:`build_description`)."""


def build_reference_table(csv_path, name: str, out_dir: Path | None = None, force: bool = False,
                          fmi: int = 2) -> tuple[Path, bool]:
    """Build ``out_dir/name.fmu``: the reference FMU with the table of ``csv_path`` (``signal`` = 4, table).

    The CSV holds ``time,value`` rows (a header row allowed); the table is embedded in the FMU's
    variant file. Returns ``(path, rebuilt)`` like :func:`build_fmu`.

    Raises
    ------
    ValueError
        One line: ``name`` is not a plain identifier or is a built-in FMU's name, or the CSV is
        wrong (:class:`reference.TableError`, naming the row and column).
    """
    from reference import read_table_csv

    if not (name.isascii() and name.isidentifier()):
        raise ValueError(f"--name {name!r}: must be a plain identifier (letters, digits, _; not starting with a digit)")
    if name in {v.name for v in VARIANTS}:
        raise ValueError(f"--name {name}: is a built-in FMU's name; choose another")
    table = read_table_csv(csv_path)
    variant = FmuVariant(name, "reference_fmu.py", "reference", (("table", tuple(zip(table.times, table.values))),))
    return build_fmu(variant, Path(out_dir) if out_dir is not None else default_fmu_dir(), force, fmi=fmi)
