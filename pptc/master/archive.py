"""FMU archives are untrusted input: checked before anything is extracted.

Loading an FMU runs its code (its shared library, and for pythonfmu FMUs the Python
inside), so these checks are about archives that are malformed or would write
outside their folder, not about making a hostile FMU safe.

Refused, each with a one-line reason:

- not a zip file;
- an entry with an absolute path, a drive letter or a ``..`` component;
- a symbolic link (zip entries carrying the Unix S_IFLNK mode);
- more than :data:`MAX_UNCOMPRESSED_BYTES` uncompressed in total, or more than
  :data:`MAX_ENTRIES` entries (zip bombs);
- no ``modelDescription.xml``;
- a model description that is not FMI 2.0 or 3.0 co-simulation;
- no binary for this platform (``binaries/<platform>/<modelIdentifier>.<ext>``; FMI 3.0:
  ``binaries/<arch>-<os>/``, e.g. ``x86_64-linux``).
"""

from __future__ import annotations

import stat
import zipfile
from pathlib import Path, PurePosixPath

from .errors import ConfigurationError

__all__ = ["UnsafeFmuError", "check_fmu_archive", "MAX_UNCOMPRESSED_BYTES", "MAX_ENTRIES"]

MAX_UNCOMPRESSED_BYTES = 1 << 30
"""1 GiB: far above any FMU of this project (about 1.6 MB each)."""

MAX_ENTRIES = 100_000


class UnsafeFmuError(ConfigurationError):
    """The archive was refused before extraction."""


def _platform(fmi_version: str = "2.0") -> tuple[str, str]:
    from fmpy import platform, platform_tuple, sharedLibraryExtension

    return (platform_tuple if fmi_version.startswith("3.") else platform), sharedLibraryExtension


FMI_VERSIONS = ("2.0", "3.0")
"""The model description versions accepted (co-simulation only)."""


def check_fmu_archive(path: Path, max_bytes: int = MAX_UNCOMPRESSED_BYTES):
    """Check ``path`` and return its parsed model description.

    Raises
    ------
    UnsafeFmuError
    """
    from fmpy import read_model_description

    path = Path(path)
    name = str(path)
    if not path.is_file():
        raise UnsafeFmuError(f"{name}: no such file")
    try:
        archive = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError) as exc:
        raise UnsafeFmuError(f"{name}: not an FMU (not a zip archive: {exc})") from None
    with archive:
        infos = archive.infolist()
        if len(infos) > MAX_ENTRIES:
            raise UnsafeFmuError(f"{name}: {len(infos)} entries, more than the limit of {MAX_ENTRIES}")
        total = 0
        for info in infos:
            entry = info.filename
            p = PurePosixPath(entry.replace("\\", "/"))
            if p.is_absolute() or entry.startswith(("/", "\\")) or (len(entry) > 1 and entry[1] == ":"):
                raise UnsafeFmuError(f"{name}: entry {entry!r} has an absolute path")
            if ".." in p.parts:
                raise UnsafeFmuError(f"{name}: entry {entry!r} points outside the archive ('..')")
            mode = info.external_attr >> 16
            if stat.S_ISLNK(mode):
                raise UnsafeFmuError(f"{name}: entry {entry!r} is a symbolic link")
            total += info.file_size
            if total > max_bytes:
                raise UnsafeFmuError(f"{name}: uncompressed size exceeds the limit of {max_bytes} bytes")
        names = {i.filename for i in infos}
        if "modelDescription.xml" not in names:
            raise UnsafeFmuError(f"{name}: no modelDescription.xml at the top of the archive")
        try:
            from xml.etree import ElementTree

            version = ElementTree.fromstring(archive.read("modelDescription.xml")).get("fmiVersion")
        except ElementTree.ParseError as exc:
            raise UnsafeFmuError(f"{name}: unreadable modelDescription.xml: {exc}") from None
    if version not in FMI_VERSIONS:
        raise UnsafeFmuError(f"{name}: FMI version {version} is not supported (FMI 2.0 and 3.0 only)")
    try:
        md = read_model_description(name, validate=False)
    except Exception as exc:  # noqa: BLE001 - any parse failure is a bad archive
        raise UnsafeFmuError(f"{name}: unreadable modelDescription.xml: {exc}") from None
    if md.fmiVersion not in FMI_VERSIONS:
        raise UnsafeFmuError(f"{name}: FMI version {md.fmiVersion} is not supported (FMI 2.0 and 3.0 only)")
    if md.coSimulation is None:
        raise UnsafeFmuError(f"{name}: not a co-simulation FMU (no CoSimulation element)")
    platform, ext = _platform(md.fmiVersion)
    binary = f"binaries/{platform}/{md.coSimulation.modelIdentifier}{ext}"
    if binary not in names:
        found = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
        raise UnsafeFmuError(f"{name}: no binary for this platform ({binary}); the FMU has binaries for: "
                             f"{', '.join(found) or 'none'}")
    return md
