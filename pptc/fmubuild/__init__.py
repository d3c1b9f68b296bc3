"""Building the project's FMUs (``pptc build``, and on demand for ``pptc run`` and ``pptc inspect``).

- :mod:`pptc.fmubuild.variants` - what can be built (the built-in FMUs, descriptions, tables);
- :mod:`pptc.fmubuild.builder` - one FMU from its variant, rebuilt only when its sources changed;
- :mod:`pptc.fmubuild.defaults` - an FMU built again with a scenario's values as its defaults (archives);
- :mod:`pptc.fmubuild.fmudir` - where FMUs go (never into the installed package);
- :mod:`pptc.fmubuild.closure` - what an FMU ships (the import closure of its script);
- :mod:`pptc.fmubuild.toolchain` - pythonfmu and pythonfmu3 as installed: their files, known binaries;

The model packages raise their own errors (:class:`pptc.plant.DescriptionError`,
:class:`pptc.reference.TableError`); here they become :class:`pptc.errors.BuildError`.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import BuildError
from .builder import build_fmu, source_hash, unpatched_warning
from .defaults import build_with_defaults
from .fmudir import default_fmu_dir, fmu_folder, fmu_path
from .variants import (BUILTIN_NAMES, CONTROLLER_ORDERS, DEFAULT_BUILD, FMI_VERSIONS, VARIANTS, FmuVariant,
                       adapter_file, builtin_variant, check_fmi, controller_variant, plant_variant)

__all__ = ["build_all", "build_with_defaults", "build_builtin", "build_description", "build_reference_table",
           "unpatched_warning",
           "build_fmu", "source_hash",
           "default_fmu_dir", "fmu_folder", "fmu_path", "BUILTIN_NAMES", "CONTROLLER_ORDERS", "DEFAULT_BUILD",
           "FMI_VERSIONS", "VARIANTS", "FmuVariant", "builtin_variant", "controller_variant", "plant_variant",
           "load_plant_description"]


def build_all(out_dir=None, force: bool = False, names=None, log=print, fmi: int = 2,
              same_tool: bool = True, unpatched: list | None = None) -> list[Path]:
    """Build the built-in FMUs ``names`` (default :data:`DEFAULT_BUILD`) of FMI version ``fmi`` into
    :func:`fmu_folder` of ``out_dir``; unchanged ones are kept (``same_tool``: also unchanged builder,
    :func:`pptc.fmubuild.builder.is_up_to_date`). Returns their paths. The binaries they ship
    unpatched are one warning at the end, or appended to ``unpatched`` for the caller's
    (:func:`pptc.fmubuild.builder.build_fmu`)."""
    check_fmi(fmi)
    variants = [builtin_variant(name) for name in (DEFAULT_BUILD if names is None else names)]
    paths: list = []
    said: list = [] if unpatched is None else unpatched      # one warning for all the builds
    for variant in variants:
        path, rebuilt = build_fmu(variant, fmu_folder(out_dir, fmi), force, fmi=fmi, log=log, same_tool=same_tool,
                                  unpatched=said)
        log(f"{'built' if rebuilt else 'up to date'}: {path}")
        paths.append(path)
    if said and unpatched is None:
        log(unpatched_warning(said, fmi))
    return paths


def build_builtin(name: str, fmi: int = 2, log=print, same_tool: bool = False, unpatched: list | None = None) -> Path:
    """The built-in FMU ``name`` in the default FMU folder, built first if missing or out of date,
    for a run: by default whatever builder built it (``same_tool``,
    :func:`pptc.fmubuild.builder.is_up_to_date`); a host that has loaded an FMU in-process may see
    that FMU's own copy of pythonfmu first on ``sys.path``, which is not the installed builder."""
    (path,) = build_all(None, names=[name], log=log, fmi=fmi, same_tool=same_tool, unpatched=unpatched)
    return path


def load_plant_description(path):
    """A plant description file, checked (:func:`pptc.plant.load_description`), and its name,
    description and units holdable by the modelDescription (XML 1.0: :mod:`pptc.master.xmltext`).

    Raises
    ------
    pptc.errors.BuildError
        Naming the file and the key at fault.
    """
    from ..master.xmltext import first_bad_string
    from ..plant import DescriptionError, load_description

    try:
        description = load_description(Path(path))
    except DescriptionError as exc:
        raise BuildError(exc.problem, exc.source, exc.where) from None
    bad = first_bad_string({"name": description.name, "description": description.description,
                            "units": description.units})     # the strings that reach its modelDescription
    if bad is not None:
        raise BuildError(bad[1], path, bad[0])
    return description


def build_description(path, out_dir=None, force: bool = False, log=print, fmi: int = 2,
                      same_tool: bool = True, unpatched: list | None = None) -> Path:
    """Build the plant FMU of a description file into :func:`fmu_folder` of ``out_dir``; returns its path.

    Rebuilt only when the description (or the plant code; with ``same_tool``, the builder) changed:
    the description's data is part of the source hash. A description may not take the name of a
    built-in FMU unless it is that FMU's own shipped file.

    Raises
    ------
    pptc.errors.BuildError
        For any mistake in the file (one line, naming the key).
    """
    from ..plant.models import EXAMPLES_DIR

    check_fmi(fmi)
    path = Path(path)
    description = load_plant_description(path)
    shipped = path.resolve().parent == EXAMPLES_DIR.resolve()
    if description.name in BUILTIN_NAMES and not shipped:
        raise BuildError(f"{description.name!r} is the name of a built-in FMU; choose another", path, "name")
    target, rebuilt = build_fmu(plant_variant(description), fmu_folder(out_dir, fmi), force, fmi=fmi, log=log,
                                same_tool=same_tool, unpatched=unpatched)
    log(f"{'built' if rebuilt else 'up to date'}: {target}")
    return target


def build_reference_table(csv_path, name: str, out_dir=None, force: bool = False, fmi: int = 2,
                          log=None) -> tuple[Path, bool]:
    """Build ``NAME.fmu`` in :func:`fmu_folder` of ``out_dir``: the reference FMU with the table of
    ``csv_path`` (``signal`` = 4, table).

    The CSV holds ``time,value`` rows (a header row allowed); the table is embedded in the FMU's
    variant file. Returns ``(path, rebuilt)`` like :func:`build_fmu`; ``log`` gets the build's
    warnings (a binary shipped unpatched), nothing else.

    Raises
    ------
    pptc.errors.BuildError
        One line: ``name`` is not a plain identifier or is a built-in FMU's name, or the CSV is
        wrong (naming the row and column).
    """
    from ..reference import TableError, read_table_csv

    if not (isinstance(name, str) and name.isascii() and name.isidentifier()):
        raise BuildError(f"--name {name!r}: must be a plain identifier (letters, digits, _; not starting with a "
                         f"digit)")
    if name in BUILTIN_NAMES:
        raise BuildError(f"--name {name}: is a built-in FMU's name; choose another")
    try:
        table = read_table_csv(csv_path)
    except TableError as exc:
        raise BuildError(" ".join(str(exc).split())) from None
    variant = FmuVariant(name, adapter_file("reference"), "reference",
                         (("table", tuple(zip(table.times, table.values))),))
    warn = log or (lambda *_: None)
    return build_fmu(variant, fmu_folder(out_dir, fmi), force, fmi=fmi,
                     log=lambda line: warn(line) if str(line).startswith("warning: ") else None)
