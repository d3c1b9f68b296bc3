"""The watcher process of a ``pptc run`` (:mod:`pptc.runner.deathwatch`): ``python -P
.../pptc/runner/watcher.py PIPE_FD RING_FD [DIR_FD [DEVICE:INODE]]`` (a descriptor of the run
folder and the identity of its results.csv, both taken when the run began).

It blocks reading the pipe until the run's process has ended (the read returns nothing), then
reads the ring (:func:`pptc.results.ring.read_ring`). If the run wrote its summary.json itself,
it ends. Otherwise the run's process died: the rows results.csv is missing are appended (the file
is first cut back to its last complete row on record), summary.json is written with status
``error``, and one line goes to stderr. Both go into the run's own folder, by its descriptor, and
results.csv only if it is still the run's own file (not a link, not another file put in its place):
otherwise nothing is written to it, and the summary says how many rows were recorded, that they are
not in results.csv and why (and, if the folder was moved or replaced, where the run's own folder is).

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


def _open_results(folder: dict):
    """``(fd, None)`` of the run's own results.csv in its own folder, or ``(None, why not)``: missing,
    a link (never written through), or another file than the run's (replaced since the run began)."""
    name, dir_fd = folder["results"], folder.get("dir_fd")
    try:
        fd = os.open(os.path.basename(name) if dir_fd is not None else name, os.O_WRONLY | os.O_NOFOLLOW,
                     dir_fd=dir_fd)
    except FileNotFoundError:
        return None, "results.csv is missing (removed or renamed since the run began)"
    except OSError as exc:
        import errno

        if exc.errno == errno.ELOOP:
            return None, "results.csv is a symbolic link, not the run's own file (nothing was written through it)"
        return None, f"results.csv cannot be opened ({exc.strerror or exc})"
    st = os.fstat(fd)
    own = folder.get("identity")
    if own is not None and (st.st_dev, st.st_ino) != tuple(own):
        os.close(fd)
        return None, "results.csv is not the run's own file (replaced since the run began; left as it is)"
    return fd, None


def _append_rows(folder: dict, good_bytes: int, rows: list) -> tuple[int, str | None]:
    """Cut the run's results.csv back to ``good_bytes`` if it is longer, then append ``rows``; returns
    (rows appended, None), or (0, why the file was left alone: :func:`_open_results`)."""
    from pptc.results.rowformat import format_rows

    fd, problem = _open_results(folder)
    if fd is None:
        return 0, problem
    try:
        if os.fstat(fd).st_size > good_bytes:
            os.ftruncate(fd, good_bytes)
        os.lseek(fd, 0, os.SEEK_END)
        if rows:
            data = format_rows(rows)
            view, done = memoryview(data), 0
            while done < len(data):
                done += os.write(fd, view[done:])
        return len(rows), None
    except OSError as exc:
        return 0, f"results.csv could not be completed ({exc.strerror or exc})"
    finally:
        os.close(fd)


def _last_time(path: str, dir_fd: int | None = None) -> float | None:
    """The time of results.csv's last row (None: no row, or not readable); in the folder ``dir_fd``
    when given (the run's own, wherever it is now)."""
    try:
        fd = os.open(os.path.basename(path) if dir_fd is not None else path, os.O_RDONLY | os.O_NOFOLLOW,
                     dir_fd=dir_fd)
        with open(fd, "rb") as f:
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


def _folder_state(meta: dict, dir_fd: int | None) -> str | None:
    """None if the run folder is still where the run began; else where it is now, as a phrase."""
    if dir_fd is None:
        return None
    try:
        here = os.stat(meta["out_dir"], follow_symlinks=False)
        own = os.fstat(dir_fd)
        if (here.st_dev, here.st_ino) == (own.st_dev, own.st_ino):
            return None
    except FileNotFoundError:
        pass
    except OSError:
        return None
    try:
        now = os.readlink(f"/proc/self/fd/{dir_fd}")
    except OSError:
        now = "an unknown place"
    if now.endswith(" (deleted)") or os.fstat(dir_fd).st_nlink == 0:
        return f"the run folder {meta['out_dir']} was removed or replaced since the run began (its own folder is gone)"
    return f"the run folder {meta['out_dir']} was moved or replaced since the run began (its own folder is now {now})"


def _write_summary(meta: dict, dir_fd: int | None, summary: dict) -> None:
    """summary.json, atomically, into the run's own folder (by its descriptor: wherever it is now)."""
    if dir_fd is None:
        from pptc.results.summary import write_json_atomic

        write_json_atomic(os.path.join(meta["out_dir"], "summary.json"), summary)
        return
    import json

    tmp = f".summary.json.{os.getpid()}.tmp"
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644, dir_fd=dir_fd)
    try:
        data = (json.dumps(summary, indent=2, allow_nan=False, default=str) + "\n").encode()
        view, done = memoryview(data), 0
        while done < len(data):
            done += os.write(fd, view[done:])
    finally:
        os.close(fd)
    os.replace(tmp, "summary.json", src_dir_fd=dir_fd, dst_dir_fd=dir_fd)


def finish_dead_run(ring: dict, dir_fd: int | None = None, identity=None) -> str:
    """results.csv completed and summary.json written for a run whose process died; returns the line
    to print.

    ``dir_fd``: a descriptor of the run's own folder, opened when the run began (the folder may have
    been moved or replaced since: the summary goes into the run's own one); ``identity``: (device,
    inode) of the run's results.csv. The message says what holds: the rows recorded, and whether
    they are in results.csv or why not (missing, a link, another file, the folder moved)."""
    meta = ring["meta"]
    moved = _folder_state(meta, dir_fd)
    folder = {"results": meta["results"], "dir_fd": dir_fd, "identity": identity}
    appended, problem = _append_rows(folder, ring["good_bytes"], ring["rows"])
    instance, function, t = _where(ring)
    recorded = ring["rows_on_disk"] + len(ring["rows"])
    rows = ring["rows_on_disk"] + appended if problem is None else 0
    during = (f"while instance {instance} was in {function}" if instance else "between FMU calls (in the master's "
              "own code)")
    kept = (f"the {rows} rows recorded before are in results.csv" if problem is None else
            f"{recorded} rows were recorded, but {problem}: they are not in it")
    message = (f"the run's process (pid {meta['pid']}) ended {during} at t = {t:.9g} s, without returning: an FMU "
               f"that ends or crashes the process, or a signal such as SIGKILL; {kept}"
               + (f"; {moved}" if moved else ""))
    s = meta["summary"]
    s.update({"status": "error", "message": message, "failed_instance": instance, "failed_call": function,
              "steps": max(0, ring["k"]), "rows": rows, "rows_recorded": recorded, "wall_s": _since(meta.get("started")),
              "t_end": _last_time(meta["results"], dir_fd) if rows else None,
              "process_died": {"pid": meta["pid"], "instance": instance, "call": function, "t": t}})
    if problem is not None:
        s["results_problem"] = problem
    try:
        _write_summary(meta, dir_fd, s)
    except OSError as exc:
        return f"pptc run {s['scenario']}: error: {message}; summary.json could not be written: {exc.strerror or exc}"
    where = "the run's own folder" if moved else f"{meta['out_dir']}/summary.json"
    return f"pptc run {s['scenario']}: error: {message}; summary in {where}"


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
    dir_fd = int(argv[2]) if len(argv) > 2 and argv[2] != "-" else None
    identity = tuple(int(x) for x in argv[3].split(":")) if len(argv) > 3 and argv[3] != "-" else None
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
    line = finish_dead_run(ring, dir_fd, identity)
    try:
        print(line, file=sys.stderr, flush=True)
    except OSError:
        pass
    return 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
