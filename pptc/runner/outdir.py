"""The run folder: chosen, checked writable and locked before a run writes anything.

The lock is ``flock`` on the folder itself, held until it is released or the process ends: one
``pptc run``, ``pptc sweep`` or ``pptc tune`` writes a folder at a time (:func:`choose_out_dir`
for a run, :func:`folder_lock` for a study's or a tuning's folder).
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path

from ..config.scenario import Scenario
from ..errors import OutputError

__all__ = ["choose_out_dir", "release", "lock_descriptor", "folder_lock", "RESULT_FILES"]

RESULT_FILES = ("results.csv", "summary.json")
_LOCKS: dict = {}
"""The run folders this process holds locked: resolved path -> the folder's open descriptor."""


def _lock(path: Path) -> bool:
    """Take the folder's lock (flock on the folder itself, released when the process ends)."""
    import fcntl

    fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return False
    _LOCKS[str(path.resolve())] = fd
    return True


def release(path: Path) -> None:
    """Release the lock of a run folder taken by :func:`choose_out_dir`."""
    fd = _LOCKS.pop(str(Path(path).resolve()), None)
    if fd is not None:
        os.close(fd)


def lock_descriptor(path: Path) -> int | None:
    """The open descriptor holding the folder's lock (None if this process holds none): a process
    given a copy of it (``pass_fds``) holds the lock too, until it ends."""
    return _LOCKS.get(str(Path(path).resolve()))


@contextmanager
def folder_lock(path: Path, command: str):
    """Hold the lock of the folder ``path`` (which exists) while the block runs: another process that
    asks for it meanwhile is refused. Held already by this process (a command that locks its folder
    and then calls a library function that does too): nothing more is taken or released.

    Raises
    ------
    pptc.errors.OutputError
        ``<path>: another pptc <command> is writing there now``, before anything is written.
    """
    path = Path(path)
    if lock_descriptor(path) is not None:
        yield path
        return
    try:
        taken = _lock(path)
    except OSError as exc:
        raise OutputError(f"cannot lock the folder: {exc.strerror or exc}", path) from None
    if not taken:
        raise OutputError(f"another pptc {command} is writing there now", path)
    try:
        yield path
    finally:
        release(path)


def _check_links(path: Path) -> None:
    for f in list(RESULT_FILES) + [p.name for p in path.glob("*.png")]:
        if (path / f).is_symlink():
            raise OutputError(f"--out {path}: {f} is a symbolic link; refusing to write through it "
                              f"(remove it, or use --force to replace the link itself)")


def choose_out_dir(scenario: Scenario, out: str | None, force: bool) -> Path:
    """The run folder: ``--out`` (refused if it holds a run, unless ``force``) or a new
    ``runs/<name>`` (``runs/<name>-2``, ``-3`` ... when taken). Checked writable now, and
    locked: one run writes a folder at a time (the lock lasts until :func:`release` or the
    process ends)."""
    try:
        if out:
            path = Path(out)
            if path.exists() and not path.is_dir():
                raise OutputError(f"--out {path}: exists and is not a folder")
            path.mkdir(parents=True, exist_ok=True)
            if not _lock(path):
                raise OutputError(f"--out {path}: another pptc run is writing there now")
            taken = any(os.path.lexists(path / f) for f in RESULT_FILES)
            if taken and not force:
                release(path)
                raise OutputError(f"--out {path}: already holds a run; use --force to replace it, or another folder")
            if not force:
                _check_links(path)
            if taken or force:
                for f in list(path.glob("*.png")) + [path / f for f in RESULT_FILES]:
                    f.unlink(missing_ok=True)
        else:
            base = Path("runs") / scenario.name
            path, n = base, 2
            while True:
                if not (path.exists() and any(path.iterdir())):
                    path.mkdir(parents=True, exist_ok=True)
                    if _lock(path):
                        if not any(path.iterdir()):
                            break
                        release(path)
                path, n = base.with_name(f"{scenario.name}-{n}"), n + 1
        probe = path / f".pptc-write-test.{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise OutputError(f"cannot write to the output folder {out or path}: {exc.strerror or exc}") from None
    return path
