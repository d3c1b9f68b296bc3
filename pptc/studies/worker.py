"""Worker processes that run study points (:func:`pptc.studies.points.run_point_here`).

pythonfmu runs every FMU of a process in its one interpreter, so each point runs in a process
that runs no other co-simulation at the same time. A :class:`Worker` keeps one such process for
many points, one after the other (fresh FMU instances for each): it reads a
:class:`~pptc.studies.points.PointSpec` (JSON, one per line) on stdin, runs it, and answers
``{"returncode": ..., "stderr": ...}`` on stdout. After a point that did not end with an exit code
in :data:`~pptc.studies.points.REUSE_AFTER` the process ends; the next point starts a new one, so
no point runs after a failed FMU in the same interpreter. A worker that dies (a crash) or does not
answer within a point's time limit plus :data:`~pptc.studies.points.KILL_MARGIN_S` is reported
as a subprocess would be (a negative exit code).

:func:`serve` is the worker's side; its program is ``python -m pptc.cli.worker``
(:mod:`pptc.cli.worker`, which makes SIGTERM stop a point as Ctrl-C does, as ``pptc`` does);
with ``--once`` it runs the one point given on stdin and exits with its code (a Dask worker's point).
"""

from __future__ import annotations

import json
import select
import signal
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import IO

from .points import KILL_MARGIN_S, REUSE_AFTER, PointSpec, run_point_here

__all__ = ["Worker", "reap", "run_in_subprocess", "serve"]


def _command(once: bool = False) -> list[str]:
    return [sys.executable, "-m", "pptc.cli.worker"] + (["--once"] if once else [])


class Worker:
    """One worker process, started on first use and again after a point that ended it."""

    def __init__(self) -> None:
        self._proc: subprocess.Popen | None = None
        self._err: IO[str] | None = None

    @property
    def pid(self) -> int | None:
        """The worker process's id, or None when none runs."""
        return None if self._proc is None or self._proc.poll() is not None else self._proc.pid

    def _start(self) -> subprocess.Popen:
        if self._proc is None or self._proc.poll() is not None:
            self._err = tempfile.TemporaryFile("w+")      # a file: what the FMUs write never blocks
            self._proc = subprocess.Popen(_command(), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                          stderr=self._err, text=True, bufsize=1)
        return self._proc

    def run(self, spec: PointSpec, work: Path) -> tuple[int, str, bool]:
        """Run ``spec`` into ``work`` in the worker process: (exit code, message, killed after its time limit)."""
        proc = self._start()
        timeout = None if spec.time_limit is None else spec.time_limit + KILL_MARGIN_S
        assert proc.stdin is not None and self._err is not None     # started with stdin=PIPE and a file
        try:
            proc.stdin.write(json.dumps({"spec": json.loads(spec.to_json()), "work": str(work)}) + "\n")
            proc.stdin.flush()
            line = _read_line(proc, timeout)
        except (BrokenPipeError, OSError):
            line = ""
        killed = line is None
        if killed:
            proc.kill()
        if not line:                        # the process died or was killed: report it as subprocess.run would
            code = proc.wait()
            self._err.seek(0)
            err = self._err.read()
            self._proc = None
            return (code if code != 0 else 1), err, killed
        answer = json.loads(line)
        if answer["returncode"] not in REUSE_AFTER:
            self.close()
        return answer["returncode"], answer["stderr"], False

    def terminate(self) -> None:
        """Ask the point it runs to stop (SIGTERM, which the worker's program takes as Ctrl-C): it
        ends at its next communication point."""
        proc = self._proc
        if proc is not None and proc.poll() is None:
            try:
                proc.send_signal(signal.SIGTERM)
            except OSError:
                pass

    def close(self, wait: bool = True):
        """End the process: its stdin closes and it exits after the point it runs.

        ``wait=False`` returns at once with the process (or None), for :func:`reap` later: an
        interpreter that loaded FMUs is slow to exit (docs/performance.md), which a study
        need not wait for before writing its table and figures."""
        proc, self._proc = self._proc, None
        if proc is not None:
            try:
                if proc.stdin is not None:
                    proc.stdin.close()
            except Exception:  # noqa: BLE001 - it is gone already
                pass
            if wait:
                reap([proc])
        return proc


def _read_line(proc, timeout: float | None):
    """The next line of the worker's answer; "" when it ended, None when ``timeout`` passed first."""
    if timeout is not None:
        deadline = time.monotonic() + timeout
        while True:
            ready, _, _ = select.select([proc.stdout], [], [], max(0.0, min(1.0, deadline - time.monotonic())))
            if ready:
                break
            if time.monotonic() >= deadline:
                return None
    return proc.stdout.readline()


def reap(procs, timeout: float = 30) -> None:
    """Wait for worker processes told to end (:meth:`Worker.close`); kill those that do not."""
    for proc in procs:
        if proc is None:
            continue
        try:
            proc.wait(timeout=timeout)
        except Exception:  # noqa: BLE001
            proc.kill()
            proc.wait()


def run_in_subprocess(spec: PointSpec, work: Path) -> tuple[int, str, bool]:
    """Run ``spec`` into ``work`` in a process of its own (a Dask worker's point): as :meth:`Worker.run`."""
    timeout = None if spec.time_limit is None else spec.time_limit + KILL_MARGIN_S
    message = json.dumps({"spec": json.loads(spec.to_json()), "work": str(work)}) + "\n"
    proc = subprocess.Popen(_command(once=True), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        out, err = proc.communicate(message, timeout=timeout)
        killed = False
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        killed = True
    if killed or not out.strip():
        return proc.returncode, err, killed
    answer = json.loads(out.strip().splitlines()[-1])
    return answer["returncode"], answer["stderr"], False


def _answer(line: str) -> dict:
    request = json.loads(line)
    try:
        code, message = run_point_here(PointSpec(**request["spec"]), Path(request["work"]))
    except KeyboardInterrupt:
        code, message = 130, "interrupted"
    except BaseException as exc:  # noqa: BLE001 - as an uncaught exception ends ``pptc run``
        code, message = 1, failure_line(exc)
    return {"returncode": code, "stderr": message}


def failure_line(exc: BaseException) -> str:
    """A point's run that raised ``exc``, in one line: the exception's type and text, and the place
    in pptc (or in the FMU) it came from, never its traceback."""
    text = " ".join(str(exc).split()) or {"MemoryError": "out of memory"}.get(type(exc).__name__, "")
    frames = traceback.extract_tb(exc.__traceback__)
    where = next((f"{Path(f.filename).name}:{f.lineno}" for f in reversed(frames)), "")
    return f"the point's run failed: {type(exc).__name__}" + (f": {text}" if text else "") + \
        (f" (at {where})" if where else "")


def serve(once: bool = False) -> int:
    """The worker's side: answer points read on stdin until it closes (or one, with ``once``);
    returns the last point's exit code."""
    code = 0
    for line in sys.stdin:
        answer = _answer(line)
        sys.stdout.write(json.dumps(answer) + "\n")
        sys.stdout.flush()
        code = answer["returncode"]
        if once or code not in REUSE_AFTER:
            break
    return code

