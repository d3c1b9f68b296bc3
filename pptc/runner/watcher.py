"""The watcher process of a ``pptc run`` (:mod:`pptc.runner.deathwatch`): ``python -P
.../pptc/runner/watcher.py PIPE_FD RING_FD``.

It blocks reading the pipe until the run's process has ended (the read returns nothing), then
reads the ring (:func:`pptc.results.ring.read_ring`). If the run wrote its summary.json itself,
it ends. Otherwise the run's process died: the rows results.csv is missing are appended (the file
is first cut back to its last complete row on record), summary.json is written with status
``error``, and one line goes to stderr.

It is started as a script, not with ``-m``: ``python -m pptc.runner.watcher`` would import the
``pptc.runner`` package first (the master, fmpy, numpy: 0.9 s of CPU measured), next to the run
it watches; as a script it imports only the standard library until a run has died (then
``pptc.results``, absolutely: the script's folder is not on ``sys.path`` with ``-P``).
"""

from __future__ import annotations

import os
import signal
import sys

__all__ = ["main", "finish_dead_run"]


def _append_rows(path: str, good_bytes: int, rows: list) -> int:
    """Cut results.csv back to ``good_bytes`` if it is longer, then append ``rows``; returns the number
    of rows appended (0 when the file cannot be opened: not through a link, never created anew)."""
    from pptc.results.rowformat import format_rows

    try:
        fd = os.open(path, os.O_WRONLY | os.O_NOFOLLOW)
    except OSError:
        return 0
    try:
        if os.fstat(fd).st_size > good_bytes:
            os.ftruncate(fd, good_bytes)
        os.lseek(fd, 0, os.SEEK_END)
        if rows:
            data = format_rows(rows)
            view, done = memoryview(data), 0
            while done < len(data):
                done += os.write(fd, view[done:])
        return len(rows)
    except OSError:
        return 0
    finally:
        os.close(fd)


def _last_time(path: str) -> float | None:
    """The time of results.csv's last row (None: no row, or not readable)."""
    try:
        with open(path, "rb") as f:
            f.seek(max(0, os.fstat(f.fileno()).st_size - 65536))
            lines = f.read().splitlines()
        return float(lines[-1].split(b",", 1)[0])      # the header's "time" is not a number: None
    except (OSError, ValueError, IndexError):
        return None


def _since(started) -> float:
    """Wall seconds from the watch's start to now (the run's wall time, to the moment it was found dead)."""
    import time

    return round(max(0.0, time.time() - started), 3) if isinstance(started, (int, float)) else 0.0


def _where(ring: dict) -> tuple[str | None, str | None, float]:
    """(instance, FMI function, time) of the call the trace names (:mod:`pptc.master.calls`)."""
    meta, code = ring["meta"], ring["code"]
    names, functions = meta["instances"], meta["functions"]
    index, function = divmod(code, meta["stride"])
    t = meta["start"] + ring["k"] * meta["step"]
    if code <= 0 or index >= len(names) or function >= len(functions):
        return None, None, t
    return names[index], functions[function], t


def finish_dead_run(ring: dict) -> str:
    """results.csv completed and summary.json written for a run whose process died; returns the line
    to print."""
    from pptc.results.summary import write_json_atomic

    meta = ring["meta"]
    appended = _append_rows(meta["results"], ring["good_bytes"], ring["rows"])
    instance, function, t = _where(ring)
    rows = ring["rows_on_disk"] + appended
    during = (f"while instance {instance} was in {function}" if instance else "between FMU calls (in the master's "
              "own code)")
    message = (f"the run's process (pid {meta['pid']}) ended {during} at t = {t:.9g} s, without returning: an FMU "
               f"that ends or crashes the process, or a signal such as SIGKILL; the {rows} rows recorded before are "
               f"in results.csv")
    s = meta["summary"]
    s.update({"status": "error", "message": message, "failed_instance": instance, "failed_call": function,
              "steps": max(0, ring["k"]), "rows": rows, "wall_s": _since(meta.get("started")),
              "t_end": _last_time(meta["results"]) if rows else None,
              "process_died": {"pid": meta["pid"], "instance": instance, "call": function, "t": t}})
    try:
        write_json_atomic(os.path.join(meta["out_dir"], "summary.json"), s)
    except OSError as exc:
        return f"pptc run {s['scenario']}: error: {message}; summary.json could not be written: {exc.strerror or exc}"
    return f"pptc run {s['scenario']}: error: {message}; summary in {meta['out_dir']}/summary.json"


def _still_running(ring_fd: int) -> bool:
    """Is the ring's state still "running" (its magic and state slots, read without importing
    :mod:`pptc.results`, whose package imports numpy: a normal run's end is not to wait for that)?"""
    import struct

    try:
        magic, state = struct.unpack("=qq", os.pread(ring_fd, 16, 0))
    except (OSError, struct.error):
        return False
    return magic == MAGIC and state == RUNNING_STATE


MAGIC, RUNNING_STATE = 0x70707463_72696E67, 0
"""The ring's first two header slots as :mod:`pptc.results.ring` writes them (tests/test_deathwatch.py
checks that they agree)."""


def main(argv: list[str]) -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)        # a Ctrl-C is the run's, not this process's
    pipe_fd, ring_fd = int(argv[0]), int(argv[1])
    try:
        while os.read(pipe_fd, 4096):
            pass
    except OSError:
        pass
    if not _still_running(ring_fd):
        return 0
    from pptc.results.ring import RUNNING, read_ring

    ring = read_ring(ring_fd)
    if ring is None or ring["state"] != RUNNING:
        return 0
    line = finish_dead_run(ring)
    try:
        print(line, file=sys.stderr, flush=True)
    except OSError:
        pass
    return 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
