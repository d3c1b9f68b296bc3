"""Files written into run, study and compare folders: never through a symbolic link.

:func:`write_file` writes a file's bytes to a temporary file it creates beside it (``mkstemp``:
``O_CREAT | O_EXCL`` and, where the system has it, ``O_NOFOLLOW``, under a random name, so no
existing name - a planted link included - is ever opened) and renames that over the file's name.
A link of that name is replaced by the file; its target is never touched. Readers see the old
file or the new one, never a part. ``results.csv``, which grows during a run, is opened in place
with ``O_NOFOLLOW`` instead (:class:`pptc.results.writer.ResultsWriter`).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["write_file", "save_figure"]


def _umask() -> int:
    """The process's umask, read without changing it (``/proc/self/status``; 0o022 where absent)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    return 0o022


def write_file(path, data: bytes | str, encoding: str = "utf-8") -> Path:
    """Write ``data`` to ``path`` as a new file renamed into place (see the module docstring); the
    file gets the mode a plain ``open(path, "w")`` would give it.

    Raises
    ------
    OSError
        As ``open`` and ``os.replace`` do; no temporary file is left behind.
    """
    path = Path(path)
    payload = data.encode(encoding) if isinstance(data, str) else bytes(data)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            os.fchmod(fh.fileno(), 0o666 & ~_umask())
            fh.write(payload)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return path


def save_figure(fig, path, fmt: str | None = None, **options) -> Path:
    """``fig.savefig`` into memory, then :func:`write_file` (the same bytes as saving to ``path``)."""
    import io

    path = Path(path)
    buffer = io.BytesIO()
    fig.savefig(buffer, format=fmt or path.suffix.lstrip(".") or "png", **options)
    return write_file(path, buffer.getvalue())
