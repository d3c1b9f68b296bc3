"""The FMU builders (pythonfmu for FMI 2.0, pythonfmu3 for FMI 3.0): what of theirs an FMU ships, and
whether pptc knows their native binaries.

pythonfmu's builder copies into every FMU its own Python files (the package's top level) and every
native binary of its wheel (``resources/binaries/<platform>/``: Linux x86-64 and Windows x86-64).
pptc patches the Linux x86-64 one (:mod:`pptc.fmubuild.error_status`, :mod:`pptc.fmubuild.unload_hook`),
which it recognises by its SHA-256: :func:`check_binaries` refuses, in one line, a build whose
builder ships another one (naming the package, its version, the file and the ``pip install`` that
fixes it), before anything is built. :func:`tool_hash` covers the version and every file the
builder ships, so a changed binary is a rebuild (``pptc build``), where the version alone would not
see it. Nothing here imports the builder.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import importlib.util
from dataclasses import dataclass
from pathlib import Path

from ..errors import UnsupportedEnvironmentError
from .error_status import KNOWN_BINARIES
from .unload_hook import is_elf_x86_64

__all__ = ["TOOLS", "Tool", "tool", "tool_folder", "shipped_files", "tool_hash", "check_binaries", "known_release"]

TOOLS = {2: "pythonfmu", 3: "pythonfmu3"}
"""The builder of each FMI version (its import and distribution name)."""

_BINARY_SUFFIXES = (".so", ".dll", ".dylib")


@dataclass(frozen=True)
class Tool:
    """One builder as installed: package name, version and package folder."""

    package: str
    version: str
    folder: Path

    @property
    def binaries(self) -> list[Path]:
        """The native binaries its builder puts into every FMU."""
        root = self.folder / "resources" / "binaries"
        return sorted(p for p in root.rglob("*") if p.suffix in _BINARY_SUFFIXES and p.is_file())


def tool_folder(package: str) -> Path:
    """The installed package's folder, found without importing it.

    Raises
    ------
    pptc.errors.UnsupportedEnvironmentError
        The package is not installed, or the package this process imports is another copy than the
        installed one: an FMU loaded in-process puts its own copy of pythonfmu (without the native
        binaries) first on ``sys.path``, and a build with it would make FMUs that cannot run.
    """
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        raise UnsupportedEnvironmentError(f"{package} is not installed; pptc builds its FMUs with it: pip install "
                                          f"{package}=={known_release(package)}")
    folder = Path(list(spec.submodule_search_locations)[0])
    installed = _installed_folder(package)
    if installed is not None and installed.is_dir() and folder.resolve() != installed:
        raise UnsupportedEnvironmentError(f"this process imports {package} from {folder}, not the installed "
                                          f"{package} ({installed}): an FMU loaded in this process put its copy "
                                          f"first; build the FMUs before loading any (pptc build)", folder)
    return folder


def _installed_folder(package: str) -> Path | None:
    """The package's folder as its installed distribution records it (None if unknown)."""
    try:
        return Path(str(importlib.metadata.distribution(package).locate_file(package))).resolve()
    except (importlib.metadata.PackageNotFoundError, OSError, TypeError):
        return None


def tool(fmi: int) -> Tool:
    """The builder of FMI version ``fmi``, as installed (:func:`tool_folder`)."""
    package = TOOLS[fmi]
    folder = tool_folder(package)
    try:
        version = importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        version = "(unknown version)"
    return Tool(package, version, folder)


def shipped_files(found: Tool) -> list[Path]:
    """Every file of the builder's that goes into an FMU: its top-level Python files and its binaries."""
    return sorted(found.folder.glob("*.py")) + found.binaries


def tool_hash(fmi: int) -> str:
    """SHA-256 over the builder's name, version and every file it ships (:func:`shipped_files`)."""
    found = tool(fmi)
    h = hashlib.sha256(f"{found.package} {found.version}\n".encode())
    for path in shipped_files(found):
        h.update(path.relative_to(found.folder).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def known_release(package: str) -> str:
    """The release of ``package`` whose binary pptc knows (``0.7.0`` for pythonfmu)."""
    versions = [release.split()[1] for release, _ in KNOWN_BINARIES.values() if release.split()[0] == package]
    return versions[0]


def check_binaries(fmi: int) -> Tool:
    """The builder of FMI version ``fmi``, if its Linux x86-64 binary is one pptc knows how to patch.

    Raises
    ------
    pptc.errors.UnsupportedEnvironmentError
        One line naming the package, its installed version, the binary and the command that fixes
        it: the binary is not a known one (another release, or a file changed since it was
        installed), or there is none.
    """
    found = tool(fmi)
    release = known_release(found.package)
    fix = (f"pip install --force-reinstall {found.package}=={release}" if found.version == release
           else f"pip install {found.package}=={release}")
    linux = [p for p in found.binaries if is_elf_x86_64(p.read_bytes()[:64])]
    if not linux:
        raise UnsupportedEnvironmentError(f"{found.package} {found.version} ships no Linux x86-64 binary, which "
                                          f"pptc's FMUs need; run: {fix}", found.folder / "resources" / "binaries")
    for path in linux:
        known = KNOWN_BINARIES.get(hashlib.sha256(path.read_bytes()).hexdigest())
        if known is None or known[0] != f"{found.package} {found.version}":
            what = "is not the one pptc knows" if found.version == release else "is not one pptc knows"
            raise UnsupportedEnvironmentError(f"{found.package} {found.version}'s binary {what} how to patch (pptc "
                                              f"knows {found.package} {release}'s; the FMUs need the patch not to "
                                              f"crash on a refused parameter); run: {fix}", path)
    return found
