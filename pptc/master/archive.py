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
  ``binaries/<arch>-<os>/``, e.g. ``x86_64-linux``), or one that is empty or not a shared library
  of this platform (checked by its magic number);
- encrypted entries, compression methods other than stored, deflate, bzip2 and lzma;
- an entry whose data does not match its CRC or whose real size differs from the declared one
  (every entry is read through once, bounded by its declared size).

A checked archive is extracted by :mod:`pptc.master.extraction`.
"""

from __future__ import annotations

import stat
import zipfile
from pathlib import Path, PurePosixPath

from ..errors import UnsafeFmuError

__all__ = ["check_fmu_archive", "check_fmi_version", "MAX_UNCOMPRESSED_BYTES", "MAX_ENTRIES"]

_METHODS = {zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED, zipfile.ZIP_BZIP2, zipfile.ZIP_LZMA}
_MAGIC = {".so": (b"\x7fELF",), ".dll": (b"MZ",),
          ".dylib": (b"\xcf\xfa\xed\xfe", b"\xce\xfa\xed\xfe", b"\xca\xfe\xba\xbe", b"\xfe\xed\xfa\xcf")}

MAX_UNCOMPRESSED_BYTES = 1 << 30
"""1 GiB: far above any FMU of this project (about 1.6 MB each)."""

MAX_ENTRIES = 100_000


def _platform(fmi_version: str = "2.0") -> tuple[str, str]:
    from fmpy import platform, platform_tuple, sharedLibraryExtension

    return (platform_tuple if fmi_version.startswith("3.") else platform), sharedLibraryExtension


FMI_VERSIONS = ("2.0", "3.0")
"""The model description versions accepted (co-simulation only)."""


def check_fmu_archive(path: Path, max_bytes: int = MAX_UNCOMPRESSED_BYTES):
    """Check ``path`` and return its parsed model description.

    Every entry is read through (CRC and size) each time: a damaged archive is refused before
    anything of it is extracted or loaded.

    Raises
    ------
    UnsafeFmuError
    """
    from fmpy import read_model_description

    path = Path(path)
    name = str(path)
    if path.is_dir():
        raise UnsafeFmuError(f"{name}: is a directory, not an FMU file")
    if not path.exists():
        raise UnsafeFmuError(f"{name}: no such file")
    if not path.is_file():
        raise UnsafeFmuError(f"{name}: not a regular file")
    try:
        archive = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError) as exc:
        raise UnsafeFmuError(f"{name}: not an FMU (not a zip archive: {exc})") from None
    with archive:
        infos = archive.infolist()
        _check_entries(infos, name, max_bytes)
        for info in infos:
            _read_through(archive, info, name)
        names = {i.filename for i in infos}
        _check_version(archive, names, name)
    try:
        md = read_model_description(name, validate=False)
    except Exception as exc:  # noqa: BLE001 - any parse failure is a bad archive
        raise UnsafeFmuError(f"{name}: unreadable modelDescription.xml: {exc}") from None
    if md.fmiVersion not in FMI_VERSIONS:
        raise UnsafeFmuError(f"{name}: FMI version {md.fmiVersion} is not supported (FMI 2.0 and 3.0 only)")
    if md.coSimulation is None:
        raise UnsafeFmuError(f"{name}: not a co-simulation FMU (no CoSimulation element)")
    _check_binary(path, md, names, name)
    return md


def _check_entries(infos, name: str, max_bytes: int) -> None:
    """Every entry inside the archive, not a link, not encrypted, of a known method; the sizes bounded."""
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
        if stat.S_ISLNK(info.external_attr >> 16):
            raise UnsafeFmuError(f"{name}: entry {entry!r} is a symbolic link")
        if info.flag_bits & 0x1:
            raise UnsafeFmuError(f"{name}: entry {entry!r} is encrypted")
        if info.compress_type not in _METHODS:
            raise UnsafeFmuError(f"{name}: entry {entry!r} uses compression method {info.compress_type}, "
                                 f"which is not supported")
        total += info.file_size
        if total > max_bytes:
            raise UnsafeFmuError(f"{name}: uncompressed size exceeds the limit of {max_bytes} bytes")


def check_fmi_version(path: Path) -> str:
    """The FMI version of the FMU archive ``path``, refused unless 2.0 or 3.0: the one check that
    ``pptc run`` (through :func:`check_fmu_archive`) and ``pptc inspect`` share.

    Only ``modelDescription.xml`` is read (up to :data:`MAX_UNCOMPRESSED_BYTES`); nothing is
    extracted or loaded.

    Raises
    ------
    UnsafeFmuError
        Not a zip archive, no or an unreadable ``modelDescription.xml``, or another FMI version
        ("FMI version 1.0 is not supported (FMI 2.0 and 3.0 only)").
    """
    name = str(path)
    try:
        archive = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError) as exc:
        raise UnsafeFmuError(f"{name}: not an FMU (not a zip archive: {' '.join(str(exc).split())})") from None
    with archive:
        infos = [i for i in archive.infolist() if i.filename == "modelDescription.xml"]
        if infos and infos[0].file_size > MAX_UNCOMPRESSED_BYTES:
            raise UnsafeFmuError(f"{name}: modelDescription.xml exceeds the limit of {MAX_UNCOMPRESSED_BYTES} bytes")
        if infos:
            _read_through(archive, infos[0], name)
        return _check_version(archive, {i.filename for i in infos}, name)


def _check_version(archive, names: set, name: str) -> str:
    """A modelDescription.xml at the top, of an FMI version the master runs; returns the version."""
    from xml.etree import ElementTree

    if "modelDescription.xml" not in names:
        raise UnsafeFmuError(f"{name}: no modelDescription.xml at the top of the archive")
    try:
        version = ElementTree.fromstring(archive.read("modelDescription.xml")).get("fmiVersion")
    except ElementTree.ParseError as exc:
        raise UnsafeFmuError(f"{name}: unreadable modelDescription.xml: {exc}") from None
    if version not in FMI_VERSIONS:
        raise UnsafeFmuError(f"{name}: FMI version {version} is not supported (FMI 2.0 and 3.0 only)")
    return version


def _check_binary(path: Path, md, names: set, name: str) -> None:
    """A binary for this platform, not empty, a shared library by its magic number."""
    platform, ext = _platform(md.fmiVersion)
    binary = f"binaries/{platform}/{md.coSimulation.modelIdentifier}{ext}"
    if binary not in names:
        found = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
        raise UnsafeFmuError(f"{name}: no binary for this platform ({binary}); the FMU has binaries for: "
                             f"{', '.join(found) or 'none'}")
    with zipfile.ZipFile(path) as archive:
        head = archive.open(binary).read(4)
    if not head:
        raise UnsafeFmuError(f"{name}: {binary} is empty")
    if ext in _MAGIC and not head.startswith(_MAGIC[ext]):
        raise UnsafeFmuError(f"{name}: {binary} is not a shared library for this platform")


def _read_through(archive, info, name):
    """Read one entry to its end: CRC and size as declared (bounded by the declared size)."""
    if info.is_dir():
        return
    try:
        with archive.open(info) as f:
            size = 0
            while True:
                chunk = f.read(1 << 20)
                if not chunk:
                    break
                size += len(chunk)
                if size > info.file_size:
                    break
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, OSError, ValueError, NotImplementedError,
            RuntimeError) as exc:
        raise UnsafeFmuError(f"{name}: entry {info.filename!r} is damaged ({' '.join(str(exc).split())})") from None
    except Exception as exc:  # noqa: BLE001 - zlib.error, lzma.LZMAError ...: a damaged entry
        raise UnsafeFmuError(f"{name}: entry {info.filename!r} is damaged ({type(exc).__name__}: "
                             f"{' '.join(str(exc).split())})") from None
    if size != info.file_size:
        raise UnsafeFmuError(f"{name}: entry {info.filename!r} holds {'more' if size > info.file_size else size} "
                             f"bytes, not the {info.file_size} it declares")
