"""Build one FMU with pythonfmu (FMI 2.0) or pythonfmu3 (FMI 3.0) from its variant.

An FMU ships its script and what the script imports, nothing else (:mod:`pptc.fmubuild.closure`
reads the imports from the sources), in its ``resources/``, every module under a name unique to
the FMU's content (``pptcfmu_<module>_<hash>``, the script ``pptcfmu_script_<name>_<hash>``; the
hash covers the FMI version):

- the script: ``fmus/fmi2_script.py`` (FMI 2.0, pythonfmu) or ``fmus/fmi3_script.py`` (FMI 3.0,
  pythonfmu3), and the modules of ``fmus/`` it reaches through the variant file: the adapter
  (``fmus/plant_fmu.py``, ``controller_fmu.py`` or ``reference_fmu.py``), ``fmus/core.py`` (the
  interface description and failure policy) and the FMI layer (``fmus/fmi2_layer.py`` or
  ``fmus/fmi3_layer.py``);
- the modules of the model package (``plant``, ``controller`` or ``reference``) that the adapter
  imports, and what those import (the packages use only relative imports, so renaming is all it
  takes); the batch engine's array code and anything else no shipped module imports stay out;
- ``pptc_variant.json``: which model or order, the names above, the source hash and the builder
  (``tool``, ``tool_hash``).

All pythonfmu FMUs in a process share one interpreter and one ``sys.modules``; content-hashed
names mean two FMUs can share a module only if its code is identical. An FMU is rebuilt when its
source hash differs from the one recorded inside the existing file: the hash covers exactly what
the FMU ships of the project (the files above, the variant) and the build code that writes into
it (:data:`GENERATORS`), so an edit anywhere else rebuilds nothing. ``pptc build`` also rebuilds
when the builder changed (:func:`pptc.fmubuild.toolchain.tool_hash`: its version and every file it
ships, the native binaries too); an FMU wanted for a run (``same_tool=False``) is used as built,
with the binary it carries, so that a run needs no known binary of the builder installed.

A new build first checks that the builder's Linux x86-64 binary is one pptc knows how to patch
(:func:`pptc.fmubuild.toolchain.check_binaries`: one line and exit code 7 otherwise), then patches
it in the FMU (:mod:`.error_status`, :mod:`.start_time`, :mod:`.unload_hook`), and declares the
parameters' ranges in its model description (:mod:`.ranges`); a binary for another
platform ships as the builder made it, which the build says in one warning line through ``log``
naming the FMU and what that binary does (docs/interop.md, "Patched binaries").
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
import tempfile
import time
import zipfile
from pathlib import Path

from ..errors import OutputError
from .closure import Closure, fmu_closure
from .fmudir import ensure_folder, source_folder
from .error_status import errors_not_fatal
from . import toolchain
from .ranges import declare_ranges
from .start_time import passes_start_time
from .unload_hook import rewrite_libraries, without_unload_hook
from .variants import FmuVariant, check_fmi

__all__ = ["build_fmu", "is_up_to_date", "source_hash", "hashed_files", "shipped", "VARIANT_FILE", "GENERATORS",
           "checked_source_hash", "hash_cache_file", "RACY_S"]

VARIANT_FILE = "pptc_variant.json"
_LAYERS = {2: ("fmi2_script.py", "fmi2_layer.py", "pythonfmu"), 3: ("fmi3_script.py", "fmi3_layer.py", "pythonfmu3")}


GENERATORS = ("builder", "closure", "error_status", "start_time", "unload_hook", "ranges")
"""The modules of :mod:`pptc.fmubuild` that write into an FMU (what it ships, its variant file, its
patched binary), in the source hash; the others (where FMUs go, which variants exist, reading a
built FMU) write nothing into one, and their edits rebuild none. :mod:`pptc.fmubuild.defaults`
also counts for a variant built with a scenario's values (it rewrites the model description)."""


def shipped(variant: FmuVariant, fmi: int = 2) -> Closure:
    """What the FMU of ``variant`` ships of the project's code (:func:`pptc.fmubuild.closure.fmu_closure`)."""
    script, layer, _ = _LAYERS[check_fmi(fmi)]
    fmus = source_folder("fmus")
    roles = {"adapter": fmus / variant.adapter, "layer": fmus / layer, "fmucore": fmus / "core.py"}
    return fmu_closure(fmus / script, roles, source_folder(variant.package))


def _generators(variant: FmuVariant) -> list[str]:
    return list(GENERATORS) + (["defaults"] if "defaults" in dict(variant.config) else [])


def hashed_files(variant: FmuVariant, fmi: int = 2) -> list[tuple[str, Path]]:
    """``(name, file)`` of every file :func:`source_hash` reads: what the FMU ships, then the build
    code that writes into it."""
    closure = shipped(variant, fmi)
    base = source_folder(variant.package)
    named = [(f"fmus/{role}:{path.name}", path) for role, path in closure.roles.items()]
    named += [(f"{variant.package}/{rel.as_posix()}", base / rel) for rel in closure.package]
    here = Path(__file__).parent
    return named + [(f"pptc/fmubuild/{name}.py", here / f"{name}.py") for name in _generators(variant)]


def source_hash(variant: FmuVariant, fmi: int = 2) -> str:
    """SHA-256 over what the FMU ships of the project and what writes it (:func:`hashed_files`), its
    variant and the FMI version (the builder's own files: :func:`pptc.fmubuild.toolchain.tool_hash`)."""
    return _digest(variant, fmi, hashed_files(variant, fmi))


def _digest(variant: FmuVariant, fmi: int, files: list) -> str:
    """:func:`source_hash` of ``files`` (:func:`hashed_files` of the variant, read once by the caller)."""
    h = hashlib.sha256()
    h.update(f"{_LAYERS[check_fmi(fmi)][2]}\n".encode())
    h.update(json.dumps([variant.name, variant.adapter, variant.package, list(variant.config)] + ([fmi] if fmi != 2
                                                                                                   else []),
                        sort_keys=True).encode())
    for name, path in files:
        h.update(name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


RACY_S = 2.0
"""A source modified less than this many seconds ago is not cached (:func:`checked_source_hash`): a
write within the file system's timestamp granularity could leave its stamp unchanged."""

_CACHE_KEEP = 32
"""The entries the cache of source hashes keeps (the most recent: each tree and variant has one)."""


def hash_cache_file() -> Path:
    """The cache of :func:`checked_source_hash`: ``source-hashes.json`` in the per-user cache folder."""
    from platformdirs import user_cache_dir

    return Path(user_cache_dir("pptc-fmu")) / "source-hashes.json"


def _stamps(paths) -> list:
    """Each path's ``[size, mtime_ns, ctime_ns, inode]`` (None for one that is gone): any write,
    rename or ``touch`` changes one of them; a folder's changes when an entry is added or removed."""
    out: list = []
    for path in paths:
        try:
            st = os.stat(path)
            out.append([st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino])
        except OSError:
            out.append(None)
    return out


def _watched(variant: FmuVariant, files: list) -> list[str]:
    """What the hash of ``variant`` depends on: its files (:func:`hashed_files`) and the folders its
    closure is looked up in (a module added there may join it)."""
    package = source_folder(variant.package)
    folders = [str(package)] + [os.path.join(top, d) for top, dirs, _ in os.walk(package) for d in dirs
                                if d != "__pycache__"]
    return [str(path) for _, path in files] + folders + [str(source_folder("fmus")), str(Path(__file__).parent)]


def _cache_key(variant: FmuVariant, fmi: int) -> str:
    folders = [str(source_folder(variant.package)), str(source_folder("fmus")), str(Path(__file__).resolve().parent)]
    return json.dumps([variant.name, variant.adapter, variant.package, list(variant.config), fmi, folders],
                      sort_keys=True, default=str)


def _read_cache(path: Path) -> dict:
    try:
        cache = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return cache if isinstance(cache, dict) else {}


def checked_source_hash(variant: FmuVariant, fmi: int = 2) -> str:
    """:func:`source_hash`, through a cache keyed on the stamps (size, times, inode) of every file it
    reads and every folder its closure is looked up in (:func:`hash_cache_file`): what every command's
    up-to-date check asks (0.1 s of parsing the closure with :mod:`ast`, against a few milliseconds).
    Any change of a stamp recomputes the hash; a source modified in the last :data:`RACY_S` seconds is
    not cached (a later write within its timestamp's granularity would keep its stamp); a cache that cannot be read or written is no error (the hash is computed)."""
    cache_path, key = hash_cache_file(), _cache_key(variant, fmi)
    cache = _read_cache(cache_path)
    entry = cache.get(key)
    if isinstance(entry, dict) and isinstance(entry.get("paths"), list) and entry.get("stamps") == _stamps(
            entry["paths"]) and isinstance(entry.get("hash"), str):
        return entry["hash"]
    files = hashed_files(variant, fmi)          # the closure parsed once: the hash's and the stamps' files
    paths = _watched(variant, files)
    stamps = _stamps(paths)
    digest = _digest(variant, fmi, files)
    fresh = time.time_ns() - int(RACY_S * 1e9)
    if stamps == _stamps(paths) and all(s is not None and s[1] < fresh for s in stamps):
        cache.pop(key, None)
        cache[key] = {"hash": digest, "paths": paths, "stamps": stamps}
        kept = dict(list(cache.items())[-_CACHE_KEEP:])
        try:
            cache_path.parent.mkdir(parents=True, exist_ok=True)
            tmp = cache_path.with_name(f".{cache_path.name}.{os.getpid()}.tmp")
            tmp.write_text(json.dumps(kept), encoding="utf-8")
            os.replace(tmp, cache_path)
        except OSError:
            pass
    return digest


def _recorded(fmu: Path) -> dict:
    try:
        with zipfile.ZipFile(fmu) as z:
            recorded = json.loads(z.read(f"resources/{VARIANT_FILE}"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return {}
    return recorded if isinstance(recorded, dict) else {}


def is_up_to_date(variant: FmuVariant, target: Path, fmi: int = 2, same_tool: bool = True) -> bool:
    """Whether the FMU file ``target`` is ``variant`` built from the sources as they are (its recorded
    source hash) and, with ``same_tool``, by the builder as installed (its recorded ``tool_hash``: a
    changed binary is not up to date). Without ``same_tool`` the builder is not read at all. The
    source hash comes through its cache (:func:`checked_source_hash`)."""
    recorded = _recorded(target) if Path(target).is_file() else {}
    if recorded.get("source_hash") != checked_source_hash(variant, fmi):
        return False
    return not same_tool or recorded.get("tool_hash") == toolchain.tool_hash(fmi)


def build_fmu(variant: FmuVariant, out_dir: Path, force: bool = False, fmi: int = 2, log=print,
              same_tool: bool = True, unpatched: list | None = None) -> tuple[Path, bool]:
    """Build one FMU (FMI 2.0 with pythonfmu, or 3.0 with pythonfmu3) into ``out_dir`` unless it is
    there and :func:`is_up_to_date` (``same_tool``: see there); returns ``(path, rebuilt)``.

    The binaries it ships unpatched (another platform's) are a warning in ``log``, or, given a list
    ``unpatched``, appended to it as ``(file name, binaries)`` for the caller's one warning of all
    its builds (:func:`unpatched_warning`).

    Raises
    ------
    pptc.errors.OutputError
        When the FMU cannot be written (the folder, the disk) or staged (the temporary folder).
    pptc.errors.UnsupportedEnvironmentError
        The builder's Linux x86-64 binary is not one pptc knows (one line, with the remedy): nothing built.
    """
    check_fmi(fmi)
    out_dir = ensure_folder(out_dir, log)
    target = out_dir / variant.filename
    if not force and is_up_to_date(variant, target, fmi, same_tool):
        return target, False
    found = toolchain.check_binaries(fmi)
    _remove_leftovers(out_dir, variant.name)
    try:
        others = _build(variant, out_dir, target, source_hash(variant, fmi), fmi,
                        {"tool": f"{found.package} {found.version}", "tool_hash": toolchain.tool_hash(fmi)})
    except OSError as exc:
        where = exc.filename if getattr(exc, "filename", None) else out_dir
        raise OutputError(f"cannot write the FMUs to {where}: {exc.strerror or exc}") from None
    if others and unpatched is not None:
        unpatched.append((variant.filename, others))
    elif others:
        log(unpatched_warning([(variant.filename, others)], fmi))
    return target, True


def unpatched_warning(unpatched: list, fmi: int) -> str:
    """One line for the FMUs ``unpatched`` (``(file name, binaries)``): their binaries for other
    platforms than Linux x86-64 ship unpatched, and what that does there."""
    found = toolchain.check_binaries(fmi)
    fatal, error = ("fmi2Fatal", "fmi2Error") if fmi == 2 else ("fmi3Fatal", "fmi3Error")
    binaries = sorted({b for _, others in unpatched for b in others})
    if len(unpatched) == 1:
        name, others = unpatched[0]
        what = f"{name}: {', '.join(others)} ship{'s' if len(others) == 1 else ''}"
    else:
        platforms = sorted({b.split("/")[1] for b in binaries if b.count("/") >= 2})
        what = (f"{', '.join(name for name, _ in unpatched)}: their {', '.join(platforms) or 'other'} binaries "
                f"({len(binaries)}) ship")
    start = ", and the FMU starts at t = 0 whatever fmi3EnterInitializationMode's start time" if fmi == 3 else ""
    return (f"warning: {what} unpatched, as {found.package} {found.version} built them (pptc patches Linux "
            f"x86-64 only): there a Python exception in the FMU (a refused parameter) answers {fatal}, not {error}, "
            f"and freeing the lost instance releases its Python objects twice{start} (docs/interop.md, "
            f"\"Patched binaries\")")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True         # another user's process (or a number that is no pid): leave its files
    return True


def _remove_leftovers(out_dir: Path, name: str) -> None:
    """What a build killed before its cleanup (SIGKILL) left: ``.<name>.<pid>.partial.fmu`` in the FMU
    folder and ``pptc_build_<pid>_*`` in the temporary folder, of processes that are gone."""
    leftovers = [(p, p.name.split(".")[-3]) for p in out_dir.glob(f".{name}.*.partial.fmu")]
    leftovers += [(p, p.name.split("_")[2]) for p in Path(tempfile.gettempdir()).glob("pptc_build_*_*")]
    for path, pid in leftovers:
        if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path, ignore_errors=True)
            else:
                path.unlink(missing_ok=True)


def _build(variant: FmuVariant, out_dir: Path, target: Path, digest: str, fmi: int, tool: dict) -> list[str]:
    """Stage, build and patch the FMU; returns the binaries left unpatched (another platform's)."""
    tag = digest[:12]
    core = f"pptcfmu_{variant.package}_{tag}"
    closure = shipped(variant, fmi)
    modules = {role: f"pptcfmu_{src.stem}_{tag}" for role, src in closure.roles.items()}
    # the script's own prefix: no FMU name (a description called "core" or "plant") can take the
    # name of a module it ships
    modules["script"] = f"pptcfmu_script_{variant.name.lower()}_{tag}"
    with tempfile.TemporaryDirectory(prefix=f"pptc_build_{os.getpid()}_") as tmp:
        stage = Path(tmp)
        for role, src in closure.roles.items():
            shutil.copy2(src, stage / f"{modules[role]}.py")
        pkg_dir, base = stage / core, source_folder(variant.package)
        for rel in closure.package:
            dest = pkg_dir / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(base / rel, dest)            # a symbolic link ships as the file it names
        config = {"fmu": variant.name, **dict(variant.config), "core": core,
                  **{role: name for role, name in modules.items() if role != "script"}, "source_hash": digest, **tool}
        if fmi != 2:
            config["fmi"] = fmi
        (stage / VARIANT_FILE).write_text(json.dumps(config, indent=1), encoding="utf-8")
        partial = out_dir / f".{variant.name}.{os.getpid()}.partial.fmu"   # unique: builds may run in parallel
        project = [pkg_dir, stage / VARIANT_FILE] + [stage / f"{name}.py" for role, name in modules.items()
                                                     if role != "script"]
        try:
            _run_builder(stage / f"{modules['script']}.py", stage, partial, project, fmi)
            others = rewrite_libraries(partial, _patched_library)
            declare_ranges(partial, variant.package)        # min/max, which pythonfmu cannot declare
            partial.replace(target)
        finally:
            partial.unlink(missing_ok=True)
    return others


def _patched_library(lib: bytes) -> bytes:
    """pythonfmu's binary as an FMU ships it: Python exceptions returned as fmi2Error with the instance
    kept (:mod:`.error_status`), FMI 3.0's start time passed on (:mod:`.start_time`), no second release
    of the interpreter at exit (:mod:`.unload_hook`)."""
    return without_unload_hook(passes_start_time(errors_not_fatal(lib)), required=True)


def _run_builder(script: Path, stage: Path, partial: Path, project: list, fmi: int) -> None:
    """pythonfmu's or pythonfmu3's builder, leaving ``sys.path`` and ``sys.modules`` as they were."""
    saved_path, saved_modules = list(sys.path), set(sys.modules)
    try:
        if fmi == 2:
            from pythonfmu import FmuBuilder

            FmuBuilder.build_FMU(script, dest=partial, project_files=project, needsExecutionTool=False,
                                 canGetAndSetFMUstate=True, canSerializeFMUstate=True)
        else:
            from pythonfmu3 import FmuBuilder as Fmu3Builder

            built = Fmu3Builder.build_FMU(script, dest=stage / "out", project_files=project, needsExecutionTool=False,
                                          canGetAndSetFMUState=True, canSerializeFMUState=True,
                                          canHandleVariableCommunicationStepSize=True)
            shutil.move(built, partial)
    finally:
        sys.path[:] = saved_path
        for name in set(sys.modules) - saved_modules:   # the staged modules: their files are gone
            if name.startswith("pptcfmu_"):
                del sys.modules[name]
