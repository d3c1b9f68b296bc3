"""Build the project's FMUs with pythonfmu (``pptc build``).

Each FMU ships, in its ``resources/``:

- the adapter script (``fmus/plant_fmu.py`` or ``fmus/controller_fmu.py``)
  under a module name unique to the FMU and its content;
- its numerical package (``plant`` or ``controller``) and ``fmus/support.py``,
  renamed ``pptcfmu_<package>_<hash>`` - the packages use relative imports, so
  renaming is all it takes;
- ``pptc_variant.json``: which model or order, the names above and the source
  hash.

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

__all__ = ["FmuVariant", "VARIANTS", "build_all", "build_fmu", "build_reference_table", "default_fmu_dir",
           "source_hash", "fmu_path"]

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


VARIANTS: tuple[FmuVariant, ...] = (
    FmuVariant("PptcPlantExample1", "plant_fmu.py", "plant", (("plant_model", "example1"),)),
    FmuVariant("PptcPlantExample2", "plant_fmu.py", "plant", (("plant_model", "example2"),)),
    FmuVariant("PptcControllerN3", "controller_fmu.py", "controller", (("order", 3), ("preset", "example1"))),
    FmuVariant("PptcControllerN2", "controller_fmu.py", "controller", (("order", 2), ("preset", "example2"))),
    FmuVariant("PptcReference", "reference_fmu.py", "reference", ()),
)
"""The built-in FMUs: one plant FMU per plant model, one controller FMU per order, the reference signals."""


def default_fmu_dir() -> Path:
    """Where ``pptc build`` writes by default: ``$PPTC_FMU_DIR`` if set, else the project's ``fmus/``."""
    env = os.environ.get("PPTC_FMU_DIR")
    return Path(env) if env else FMUS_DIR


def fmu_path(name: str, out_dir: Path | None = None) -> Path:
    """Path of a built-in FMU by name (``PptcPlantExample1`` ...)."""
    return Path(out_dir or default_fmu_dir()) / f"{name}.fmu"


def _package_files(package: str) -> list[Path]:
    base = ROOT / package
    return sorted(p for p in base.rglob("*.py") if "__pycache__" not in p.parts)


def source_hash(variant: FmuVariant) -> str:
    """SHA-256 over everything that goes into the FMU's behaviour."""
    import pythonfmu

    h = hashlib.sha256()
    h.update(f"pythonfmu {pythonfmu.__version__}\n".encode())
    h.update(json.dumps([variant.name, variant.adapter, variant.package, list(variant.config)]).encode())
    files = [FMUS_DIR / variant.adapter, FMUS_DIR / "support.py", Path(__file__)] + _package_files(variant.package)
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


def build_fmu(variant: FmuVariant, out_dir: Path, force: bool = False) -> tuple[Path, bool]:
    """Build one FMU into ``out_dir``; returns ``(path, rebuilt)``."""
    from pythonfmu import FmuBuilder

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / variant.filename
    digest = source_hash(variant)
    if not force and target.is_file() and _recorded_hash(target) == digest:
        return target, False
    tag = digest[:12]
    core = f"pptcfmu_{variant.package}_{tag}"
    support = f"pptcfmu_support_{tag}"
    script_module = f"pptcfmu_{variant.name.lower()}_{tag}"
    with tempfile.TemporaryDirectory(prefix="pptc_build_") as tmp:
        stage = Path(tmp)
        script = stage / f"{script_module}.py"
        shutil.copy2(FMUS_DIR / variant.adapter, script)
        pkg_dir = stage / core
        for f in _package_files(variant.package):
            dest = pkg_dir / f.relative_to(ROOT / variant.package)
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(f, dest)
        shutil.copy2(FMUS_DIR / "support.py", stage / f"{support}.py")
        config = {"fmu": variant.name, **dict(variant.config), "core": core, "support": support,
                  "source_hash": digest}
        (stage / VARIANT_FILE).write_text(json.dumps(config, indent=1), encoding="utf-8")
        partial = out_dir / f".{variant.name}.{os.getpid()}.partial"   # unique: builds may run in parallel
        saved_path = list(sys.path)
        try:
            FmuBuilder.build_FMU(
                script, dest=partial.with_suffix(".fmu"),
                project_files=[pkg_dir, stage / f"{support}.py", stage / VARIANT_FILE],
                needsExecutionTool=False, canGetAndSetFMUstate=True, canSerializeFMUstate=True,
            )
        finally:
            sys.path[:] = saved_path
        partial.with_suffix(".fmu").replace(target)
    return target, True


def build_all(out_dir: Path | None = None, force: bool = False, names=None, log=print) -> list[Path]:
    """Build every built-in FMU (or those in ``names``); unchanged ones are kept."""
    out = Path(out_dir) if out_dir is not None else default_fmu_dir()
    chosen = [v for v in VARIANTS if names is None or v.name in names]
    unknown = set(names or ()) - {v.name for v in VARIANTS}
    if unknown:
        raise ValueError(f"unknown FMU {sorted(unknown)[0]!r}; built-in FMUs: {', '.join(v.name for v in VARIANTS)}")
    paths = []
    for variant in chosen:
        path, rebuilt = build_fmu(variant, out, force)
        log(f"{'built' if rebuilt else 'up to date'}: {path}")
        paths.append(path)
    return paths


def build_reference_table(csv_path, name: str, out_dir: Path | None = None, force: bool = False) -> tuple[Path, bool]:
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
    return build_fmu(variant, Path(out_dir) if out_dir is not None else default_fmu_dir(), force)
