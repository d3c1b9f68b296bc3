"""Which of the project's FMUs a file is: read from the variant file it ships, whatever its name.

Every FMU that :mod:`pptc.fmubuild.builder` makes ships ``resources/pptc_variant.json``; its
``core`` entry names the model package inside (``pptcfmu_<package>_<hash>``) and its ``fmu``
entry the FMU's name; a controller's also holds its ``order``. An FMU without that file (any
other tool's, a hand-written pythonfmu one) is nobody's: :func:`project_fmu` gives None, and
the project-specific checks of a run (:mod:`pptc.runner.checks`) leave it alone.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass
from pathlib import Path

from .builder import VARIANT_FILE

__all__ = ["ProjectFmu", "project_fmu", "read_variant", "PACKAGES"]

PACKAGES = ("plant", "controller", "reference")
"""The model packages an FMU of the project wraps."""

_MAX_VARIANT_BYTES = 4 << 20
"""A variant file is a few kB (a reference table's rows: more); anything larger is not one."""


@dataclass(frozen=True)
class ProjectFmu:
    """One of the project's FMUs: its model package, its name and (a controller's) order."""

    package: str        # "plant", "controller" or "reference"
    name: str           # the FMU's name (modelIdentifier) when it was built
    order: int | None   # the controller's order n; None for a plant or a reference


def read_variant(path) -> dict | None:
    """The variant file the FMU file ``path`` ships, or None (no such file, or not a JSON table).

    Nothing is extracted: one small member of the archive is read. An unreadable archive or
    variant file counts as none (the master reports what is wrong with the file).
    """
    try:
        with zipfile.ZipFile(Path(path)) as archive:
            member = archive.getinfo(f"resources/{VARIANT_FILE}")
            if member.file_size > _MAX_VARIANT_BYTES:
                return None
            variant = json.loads(archive.read(member))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile, RuntimeError):
        return None
    return variant if isinstance(variant, dict) else None


def project_fmu(path) -> ProjectFmu | None:
    """What the project built the FMU file ``path`` as, or None for an FMU it did not build
    (:func:`read_variant`)."""
    variant = read_variant(path)
    if variant is None:
        return None
    core, name = variant.get("core"), variant.get("fmu")
    package = core.split("_")[1] if isinstance(core, str) and core.count("_") >= 2 else None
    if package not in PACKAGES or not isinstance(name, str):
        return None
    order = variant.get("order")
    if package == "controller" and (isinstance(order, bool) or not isinstance(order, int)):
        return None
    return ProjectFmu(package, name, order if package == "controller" else None)
