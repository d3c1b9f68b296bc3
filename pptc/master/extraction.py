"""Extracted FMUs, kept for the next instance and the next run: one folder per archive content.

An FMU is extracted once into ``<cache>/<sha256 of the archive>/``, its Python files compiled
there, and every later instance of the same bytes - in this run, in later runs, in a study's
other points - uses that folder: nothing is extracted, removed or compiled again (gains measured
in docs/performance.md). ``<cache>`` is
``$PPTC_EXTRACT_DIR``, or ``platformdirs.user_cache_dir("pptc-fmu")/extracted`` (on Linux
``~/.cache/pptc-fmu/extracted``), made readable by its owner only.

- A folder is complete when it holds ``.complete``: it is extracted into a temporary sibling and
  renamed into place, so two processes extracting the same FMU at once both end with one whole
  folder, and one that dies halfway leaves only a ``.tmp-<pid>-*`` folder, removed later.
- ``.complete`` records the size and SHA-256 of every file of the folder as extracted (and
  compiled); a folder is verified against it before each reuse (hashed again once per process and
  whenever a file's size, inode or times change), and one that does not match - a library cut
  short, a file removed or changed, a mark of an older pptc without the record - is set aside
  (renamed to a ``.tmp-<pid>-*`` folder and removed) and extracted again: a damaged entry is never
  loaded.
- Each use touches ``.complete``; when a new folder is made, folders unused for
  :data:`KEEP_DAYS` days go, and beyond :data:`KEEP_FOLDERS` folders the least recently used
  ones unused for a day (so that a folder in use by another process is never removed).
- Where the cache cannot be used (not writable, not the user's own), the FMU is extracted into a
  temporary folder of its own, removed when the instance is closed.

Only archives that :func:`pptc.master.archive.check_fmu_archive` accepted are extracted.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import stat
import tempfile
import time
import uuid
import zipfile
from pathlib import Path

from ..errors import UnsafeFmuError

__all__ = ["extract", "release", "verify", "cache_root", "KEEP_DAYS", "KEEP_FOLDERS"]

KEEP_DAYS = 30
KEEP_FOLDERS = 64
_MARK = ".complete"
_DIGESTS: dict = {}
"""(device, inode, size, mtime, ctime) of an archive -> its SHA-256, per process."""
_VERIFIED: dict = {}
"""Cache folder -> the signature (:func:`_signature`) of its files when last verified, per process."""


def cache_root() -> Path:
    env = os.environ.get("PPTC_EXTRACT_DIR")
    if env:
        return Path(env)
    import platformdirs

    return Path(platformdirs.user_cache_dir("pptc-fmu")) / "extracted"


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _digest(path: Path) -> str:
    st = os.stat(path)
    key = (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)
    digest = _DIGESTS.get(key)
    if digest is None:
        digest = _DIGESTS[key] = _sha256(path)
    return digest


def _manifest(folder: Path) -> dict:
    """``{relative path: [size, sha256]}`` of every regular file under ``folder`` but the mark."""
    files = {}
    for path in sorted(folder.rglob("*")):
        rel = path.relative_to(folder).as_posix()
        if rel != _MARK and path.is_file() and not path.is_symlink():
            files[rel] = [path.stat().st_size, _sha256(path)]
    return files


def _signature(folder: Path, files: dict) -> tuple | None:
    """(name, inode, size, mtime, ctime) of each recorded file, or None if one is missing or not a file."""
    out = []
    for rel in files:
        try:
            st = os.stat(folder / rel, follow_symlinks=False)
        except OSError:
            return None
        if not stat.S_ISREG(st.st_mode):
            return None
        out.append((rel, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns))
    return tuple(out)


def verify(folder) -> str | None:
    """Why the cache folder ``folder`` does not hold what was extracted there (a file missing, of
    another size or content, no record), or None when every file matches its record in ``.complete``."""
    import json

    folder = Path(folder)
    try:
        record = json.loads((folder / _MARK).read_text(encoding="utf-8"))
        files = record["files"]
        assert isinstance(files, dict) and files
    except (OSError, ValueError, KeyError, TypeError, AssertionError):
        return "no record of its files (.complete unreadable or of an older pptc)"
    signature = _signature(folder, files)
    if signature is None:
        return "a recorded file is missing or not a regular file"
    if _VERIFIED.get(str(folder)) == signature:
        return None
    for (rel, _ino, size, *_), (want_size, want_hash) in zip(signature, files.values()):
        if size != want_size:
            return f"{rel} holds {size} bytes, not the {want_size} extracted"
        if _sha256(folder / rel) != want_hash:
            return f"{rel} changed since it was extracted"
    _VERIFIED[str(folder)] = signature
    return None


def _usable(root: Path) -> bool:
    """The cache folder exists (made if needed), is a folder of this user's and is writable."""
    try:
        root.mkdir(mode=0o700, parents=True, exist_ok=True)
        st = os.stat(root, follow_symlinks=False)
    except OSError:
        return False
    return stat.S_ISDIR(st.st_mode) and st.st_uid == os.getuid() and os.access(root, os.W_OK | os.X_OK)


def _unpack(path: Path, folder: Path) -> None:
    try:
        with zipfile.ZipFile(path) as archive:
            archive.extractall(folder)
    except BaseException as exc:
        shutil.rmtree(folder, ignore_errors=True)
        if isinstance(exc, Exception):
            raise UnsafeFmuError(f"{path}: cannot extract: {getattr(exc, 'strerror', None) or exc}") from None
        raise


def _compile(folder: Path) -> None:
    """Bytecode of the FMU's Python files beside them (written here whatever PYTHONDONTWRITEBYTECODE
    says: the interpreter reads it on every instantiation, and writes none of its own then)."""
    import compileall

    if folder.is_dir():
        compileall.compile_dir(str(folder), quiet=2, workers=1)


def extract(path) -> tuple[str, bool]:
    """The extracted folder of the checked archive ``path``: ``(folder, temporary)``; a temporary
    one is removed by :func:`release`."""
    path = Path(path)
    root = cache_root()
    if not _usable(root):
        folder = tempfile.mkdtemp(prefix=f"pptc-fmu-{os.getpid()}-")
        _unpack(path, Path(folder))
        return folder, True
    target = root / _digest(path)[:32]
    mark = target / _MARK
    if mark.is_file():
        if verify(target) is None:
            try:
                os.utime(mark)
            except OSError:
                pass
            return str(target), False
        _set_aside(root, target)
    tmp = root / f".tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    _unpack(path, tmp)
    _compile(tmp / "resources")
    _write_mark(tmp, path)
    try:
        os.rename(tmp, target)
    except OSError:                 # another process put it there first: use that one
        shutil.rmtree(tmp, ignore_errors=True)
        if not mark.is_file() or verify(target) is not None:
            raise UnsafeFmuError(f"{path}: cannot extract into {target}") from None
    _evict(root)
    return str(target), False


def _write_mark(folder: Path, archive: Path) -> None:
    """``.complete``: the archive it came from and every file's size and SHA-256 (:func:`verify`)."""
    import json

    record = {"archive": str(archive), "files": _manifest(folder)}
    (folder / _MARK).write_text(json.dumps(record, indent=0), encoding="utf-8")


def _set_aside(root: Path, target: Path) -> None:
    """A damaged folder out of the way (renamed, then removed; a process still using it keeps its
    files open), so that it is extracted again."""
    aside = root / f".tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    _VERIFIED.pop(str(target), None)
    try:
        os.rename(target, aside)
    except OSError:
        shutil.rmtree(target, ignore_errors=True)
        return
    shutil.rmtree(aside, ignore_errors=True)


def release(folder: str, temporary: bool) -> None:
    """Done with ``folder``: a temporary extraction is removed, a cached one stays."""
    if temporary:
        shutil.rmtree(folder, ignore_errors=True)


def _dead(pid: str) -> bool:
    if not pid.isdigit():
        return False
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return True
    except OSError:
        return False
    return False


def _evict(root: Path) -> None:
    """Remove what the cache should no longer hold (see the module docstring)."""
    now = time.time()
    entries = []
    try:
        children = list(root.iterdir())
    except OSError:
        return
    for entry in children:
        if entry.name.startswith(".tmp-"):
            if _dead(entry.name.split("-")[1]):
                shutil.rmtree(entry, ignore_errors=True)
            continue
        try:
            entries.append((os.stat(entry / _MARK).st_mtime, entry))
        except OSError:
            continue
    entries.sort(reverse=True)
    for rank, (used, entry) in enumerate(entries):
        age_days = (now - used) / 86400
        if age_days > KEEP_DAYS or (rank >= KEEP_FOLDERS and age_days > 1):
            shutil.rmtree(entry, ignore_errors=True)
