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

__all__ = ["FmuVariant", "VARIANTS", "DEFAULT_BUILD", "CONTROLLER_ORDERS", "controller_variant", "plant_variant",
           "build_all", "build_fmu", "build_description", "build_reference_table", "default_fmu_dir", "source_hash",
           "fmu_path"]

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
    h.update(json.dumps([variant.name, variant.adapter, variant.package, list(variant.config)],
                        sort_keys=True).encode())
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
    """Build the built-in FMUs ``names`` (default :data:`DEFAULT_BUILD`); unchanged ones are kept."""
    out = Path(out_dir) if out_dir is not None else default_fmu_dir()
    names = DEFAULT_BUILD if names is None else names
    chosen = [v for v in VARIANTS if v.name in names]
    unknown = set(names or ()) - {v.name for v in VARIANTS}
    if unknown:
        raise ValueError(f"unknown FMU {sorted(unknown)[0]!r}; built-in FMUs: {', '.join(v.name for v in VARIANTS)}")
    paths = []
    for variant in chosen:
        path, rebuilt = build_fmu(variant, out, force)
        log(f"{'built' if rebuilt else 'up to date'}: {path}")
        paths.append(path)
    return paths


def build_description(path, out_dir: Path | None = None, force: bool = False, log=print) -> Path:
    """Build the plant FMU of a description file into ``out_dir``; returns its path.

    Rebuilt only when the description (or the plant code) changed: the description's
    data is part of the source hash. A description may not take the name of a
    built-in FMU unless it is that FMU's own shipped file.

    Raises
    ------
    plant.DescriptionError
        For any mistake in the file (one line, naming the key).
    """
    from plant import DescriptionError, load_description
    from plant.models import EXAMPLES_DIR

    path = Path(path)
    description = load_description(path)
    builtin = {v.name for v in VARIANTS}
    shipped = path.resolve().parent == EXAMPLES_DIR.resolve()
    if description.name in builtin and not shipped:
        raise DescriptionError(str(path), "name", f"{description.name!r} is the name of a built-in FMU; choose "
                                                  f"another")
    out = Path(out_dir) if out_dir is not None else default_fmu_dir()
    target, rebuilt = build_fmu(plant_variant(description), out, force)
    log(f"{'built' if rebuilt else 'up to date'}: {target}")
    return target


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
