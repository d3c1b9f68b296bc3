"""Build one FMU with pythonfmu (FMI 2.0) or pythonfmu3 (FMI 3.0) from its variant.

Each FMU ships, in its ``resources/``, every module under a name unique to the FMU's
content (``pptcfmu_<module>_<hash>``, the script ``pptcfmu_script_<name>_<hash>``; the hash covers the
FMI version):

- the script: ``fmus/fmi2_script.py`` (FMI 2.0, pythonfmu) or ``fmus/fmi3_script.py`` (FMI 3.0,
  pythonfmu3), which defines the FMU class from the next three;
- the adapter (``fmus/plant_fmu.py``, ``controller_fmu.py`` or ``reference_fmu.py``),
  ``fmus/core.py`` (the interface description and failure policy) and the FMI layer
  (``fmus/fmi2_layer.py`` or ``fmus/fmi3_layer.py``);
- the model package (``plant``, ``controller`` or ``reference``) - the packages use only
  relative imports, so renaming is all it takes;
- ``pptc_variant.json``: which model or order, the names above and the source hash.

All pythonfmu FMUs in a process share one interpreter and one ``sys.modules``; content-hashed
names mean two FMUs can share a module only if its code is identical. An FMU is rebuilt only
when its source hash (adapter, packages, variant, pythonfmu version) differs from the one
recorded inside the existing file.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path

from ..errors import OutputError
from .fmudir import ensure_folder, source_folder
from .error_status import errors_not_fatal
from .unload_hook import rewrite_libraries, without_unload_hook
from .variants import FmuVariant, check_fmi

__all__ = ["build_fmu", "source_hash", "VARIANT_FILE"]

VARIANT_FILE = "pptc_variant.json"
_LAYERS = {2: ("fmi2_script.py", "fmi2_layer.py", "pythonfmu"), 3: ("fmi3_script.py", "fmi3_layer.py", "pythonfmu3")}


def _package_files(package: str) -> tuple[Path, list[Path]]:
    """The model package's folder and its Python files."""
    base = source_folder(package)
    return base, sorted(p for p in base.rglob("*.py") if "__pycache__" not in p.parts)


def _shipped_modules(variant: FmuVariant, fmi: int) -> dict[str, Path]:
    """Module role -> source file of the modules an FMU ships (besides its package)."""
    script, layer, _ = _LAYERS[fmi]
    fmus = source_folder("fmus")
    return {"script": fmus / script, "adapter": fmus / variant.adapter, "fmucore": fmus / "core.py",
            "layer": fmus / layer}


def source_hash(variant: FmuVariant, fmi: int = 2) -> str:
    """SHA-256 over everything that goes into the FMU's behaviour (FMI 2.0 or 3.0 build)."""
    import importlib

    tool = _LAYERS[check_fmi(fmi)][2]
    h = hashlib.sha256()
    h.update(f"{tool} {importlib.import_module(tool).__version__}\n".encode())
    h.update(json.dumps([variant.name, variant.adapter, variant.package, list(variant.config)] + ([fmi] if fmi != 2
                                                                                                   else []),
                        sort_keys=True).encode())
    base, files = _package_files(variant.package)
    named = [(f"fmus/{p.name}", p) for p in _shipped_modules(variant, fmi).values()]
    named += [(f"pptc/fmubuild/{p.name}", p) for p in sorted(Path(__file__).parent.glob("*.py"))]
    named += [(f"{variant.package}/{p.relative_to(base).as_posix()}", p) for p in files]
    for name, path in named:
        h.update(name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _recorded_hash(fmu: Path) -> str | None:
    try:
        with zipfile.ZipFile(fmu) as z:
            return json.loads(z.read(f"resources/{VARIANT_FILE}"))["source_hash"]
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


def build_fmu(variant: FmuVariant, out_dir: Path, force: bool = False, fmi: int = 2, log=print) -> tuple[Path, bool]:
    """Build one FMU (FMI 2.0 with pythonfmu, or 3.0 with pythonfmu3) into ``out_dir``; returns ``(path, rebuilt)``.

    Raises
    ------
    pptc.errors.OutputError
        When the FMU cannot be written (the folder, the disk) or staged (the temporary folder).
    """
    check_fmi(fmi)
    out_dir = ensure_folder(out_dir, log)
    target = out_dir / variant.filename
    digest = source_hash(variant, fmi)
    if not force and target.is_file() and _recorded_hash(target) == digest:
        return target, False
    _remove_leftovers(out_dir, variant.name)
    try:
        _build(variant, out_dir, target, digest, fmi)
    except OSError as exc:
        where = exc.filename if getattr(exc, "filename", None) else out_dir
        raise OutputError(f"cannot write the FMUs to {where}: {exc.strerror or exc}") from None
    return target, True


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


def _build(variant: FmuVariant, out_dir: Path, target: Path, digest: str, fmi: int) -> None:
    tag = digest[:12]
    core = f"pptcfmu_{variant.package}_{tag}"
    modules = {role: f"pptcfmu_{src.stem}_{tag}" for role, src in _shipped_modules(variant, fmi).items()}
    # the script's own prefix: no FMU name (a description called "core" or "plant") can take the
    # name of a module it ships (issue 24.4)
    modules["script"] = f"pptcfmu_script_{variant.name.lower()}_{tag}"
    with tempfile.TemporaryDirectory(prefix=f"pptc_build_{os.getpid()}_") as tmp:
        stage = Path(tmp)
        for role, src in _shipped_modules(variant, fmi).items():
            shutil.copy2(src, stage / f"{modules[role]}.py")
        pkg_dir = stage / core
        base, files = _package_files(variant.package)
        for f in files:
            dest = pkg_dir / f.relative_to(base)
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(f, dest)
        config = {"fmu": variant.name, **dict(variant.config), "core": core, "adapter": modules["adapter"],
                  "fmucore": modules["fmucore"], "layer": modules["layer"], "source_hash": digest}
        if fmi != 2:
            config["fmi"] = fmi
        (stage / VARIANT_FILE).write_text(json.dumps(config, indent=1), encoding="utf-8")
        partial = out_dir / f".{variant.name}.{os.getpid()}.partial.fmu"   # unique: builds may run in parallel
        project = [pkg_dir, stage / VARIANT_FILE] + [stage / f"{modules[r]}.py" for r in ("adapter", "fmucore",
                                                                                           "layer")]
        try:
            _run_builder(stage / f"{modules['script']}.py", stage, partial, project, fmi)
            rewrite_libraries(partial, _patched_library)
            partial.replace(target)
        finally:
            partial.unlink(missing_ok=True)


def _patched_library(lib: bytes) -> bytes:
    """pythonfmu's binary as an FMU ships it: Python exceptions returned as fmi2Error with the instance
    kept (:mod:`.error_status`), no second release of the interpreter at exit (:mod:`.unload_hook`)."""
    return without_unload_hook(errors_not_fatal(lib))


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
