"""The FMUs an exported archive ships: by default built with the scenario's values as their defaults.

fmpy's ``simulate_ssp`` ignores an SSD's parameter bindings and the ``ecos`` program applies them
only with ``--parameterSet``: such a host runs each FMU with the FMU's own defaults, the generic
ones (Example 1: x1 off by 0.110 over 10 s, ``python bench/archive_defaults.py``). So ``pptc export-ssp``
and ``pptc export-container`` ship, for every instance the scenario gives parameters, a variant
of its FMU whose defaults are those values (:mod:`pptc.fmubuild.defaults`; ``--defaults scenario``,
the default): a host that applies nothing runs the scenario, and one that applies the SSD's
parameter sets (or the container's parameters) sets the same values again. Made the default
because an archive is expected to run the scenario it was exported from in any host; the
generic FMUs stay untouched in the FMU folder, and ``--defaults generic`` ships them as they are.

An instance without parameters ships its FMU as built. An FMU the project did not build cannot
be built again: it ships as it is, its values only in the SSD's parameter set (or the
container's parameters), and :func:`archive_fmus` says so through ``warn``.
"""

from __future__ import annotations

import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

from ..fmubuild.defaults import build_with_defaults, built_variant
from ..errors import BuildError, ConfigurationError
from ..master.modeldesc import load_model_description
from .values import typed_value

__all__ = ["DEFAULTS", "archive_fmus"]

DEFAULTS = ("scenario", "generic")
"""What an archive's FMUs start with: the scenario's values (variants) or their own generic defaults."""


@contextmanager
def archive_fmus(scenario, paths: dict, defaults: str = "scenario", warn=None):
    """``{instance: FMU file}`` to put into an archive of ``scenario`` whose FMUs are ``paths``.

    With ``defaults="scenario"`` the variants are built into a temporary folder, removed when the
    ``with`` block ends; ``"generic"`` gives ``paths`` themselves.

    Raises
    ------
    pptc.errors.ConfigurationError
        One line naming the scenario file and the key: an FMU built from other sources
        (``instances.<i>.fmu``), values its model refuses (``instances.<i>.parameters``).
    """
    if defaults not in DEFAULTS:
        raise ConfigurationError(f"must be one of {', '.join(DEFAULTS)}, got {defaults!r}", key="--defaults")
    if defaults == "generic":
        yield dict(paths)
        return
    work = Path(tempfile.mkdtemp(prefix="pptc_archive_"))
    try:
        yield {inst.name: _archive_fmu(scenario, inst, Path(paths[inst.name]), work, warn) for inst in
               scenario.instances}
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _archive_fmu(scenario, inst, path: Path, work: Path, warn) -> Path:
    """The FMU of ``inst`` for the archive: ``path`` itself, or its variant built into ``work``."""
    if not inst.parameters:
        return path
    if built_variant(path) is None:
        if warn is not None:
            warn(f"instances.{inst.name}: {path.name} was not built by pptc, so it keeps its own defaults; its "
                 f"parameters are only in the archive's parameter set, which a host may ignore")
        return path
    variables = {v.name: v for v in load_model_description(path).modelVariables}
    values = {name: typed_value(variables[name], value) for name, value in inst.parameters.items()}
    def log(line: str) -> None:         # the build's warnings (a binary shipped unpatched) reach the archive's
        if warn is not None and line.startswith("warning: "):
            warn(line.removeprefix("warning: "))
    try:
        return build_with_defaults(path, values, work, log=log)
    except BuildError as exc:
        key = "parameters" if exc.key == "parameters" else "fmu"
        raise ConfigurationError(f"{path.name}: {exc.problem}", scenario.source,
                                 f"instances.{inst.name}.{key}") from None
