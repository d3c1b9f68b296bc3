"""Where built FMUs go: never into the installed package.

:func:`default_fmu_dir`, in this order:

1. ``$PPTC_FMU_DIR`` when it is set;
2. in a checkout of the repository (the sources of :mod:`pptc.fmus` are the repository's
   ``fmus/`` folder, beside its ``pyproject.toml``): that ``fmus/`` folder;
3. otherwise (an installed package) the per-user cache folder,
   ``platformdirs.user_cache_dir("pptc-fmu", version=pptc.__version__)/fmus`` (on Linux
   ``~/.cache/pptc-fmu/<version>/fmus``).

``pptc build --out DIR`` writes into DIR instead, FMI 3.0 FMUs too. In the default folder the FMI
3.0 FMUs go into its ``fmi3/`` subfolder (:func:`fmu_folder`), beside the FMI 2.0 ones of the same
names. The first build into a folder that did not exist
says where in one line (:func:`ensure_folder`).
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

from ..errors import OutputError

__all__ = ["default_fmu_dir", "fmu_folder", "fmu_path", "ensure_folder", "checkout_root", "source_folder"]


def source_folder(package: str) -> Path:
    """The folder of the sources of ``pptc.<package>`` (``plant``, ``controller``, ``reference``,
    ``fmus``), found without importing it."""
    spec = importlib.util.find_spec(f"pptc.{package}")
    if spec is None or not spec.submodule_search_locations:
        raise OutputError(f"pptc.{package}: its sources cannot be found; reinstall pptc-fmu")
    return Path(list(spec.submodule_search_locations)[0]).resolve()


def checkout_root() -> Path | None:
    """The repository's root when pptc runs from a checkout (editable install), else None."""
    root = source_folder("fmus").parent
    try:
        project = (root / "pyproject.toml").read_text(encoding="utf-8")
    except OSError:
        return None
    return root if 'name = "pptc-fmu"' in project and (root / "pptc" / "__init__.py").is_file() else None


def default_fmu_dir() -> Path:
    """Where FMUs are built and looked up by default (see the module docstring)."""
    env = os.environ.get("PPTC_FMU_DIR")
    if env:
        return Path(env)
    root = checkout_root()
    if root is not None:
        return root / "fmus"
    import platformdirs

    from ..version import __version__

    return Path(platformdirs.user_cache_dir("pptc-fmu", version=__version__)) / "fmus"


def fmu_folder(out_dir=None, fmi: int = 2) -> Path:
    """The folder of the FMUs of FMI version ``fmi``: ``out_dir`` when given (``--out`` names the
    folder the FMUs go to), else :func:`default_fmu_dir`, whose FMI 3.0 FMUs are in its ``fmi3/``
    subfolder."""
    if out_dir is not None:
        return Path(out_dir)
    base = default_fmu_dir()
    return base / "fmi3" if fmi == 3 else base


def fmu_path(name: str, out_dir=None, fmi: int = 2) -> Path:
    """The file of the FMU called ``name`` (built-in or not) in :func:`fmu_folder`."""
    return fmu_folder(out_dir, fmi) / f"{name}.fmu"


def ensure_folder(folder: Path, log=print) -> Path:
    """Create ``folder`` if needed; the first time, say where the FMUs go (one line through ``log``).

    Raises
    ------
    pptc.errors.OutputError
        When the folder cannot be created or is not a folder.
    """
    folder = Path(folder)
    if folder.is_dir():
        return folder
    if folder.exists() or folder.is_symlink():
        raise OutputError(f"cannot write the FMUs to {folder}: it exists and is not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot write the FMUs to {folder}: {exc.strerror or exc}") from None
    log(f"FMUs are built into {folder} (set PPTC_FMU_DIR to use another folder)")
    return folder
