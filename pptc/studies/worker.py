"""A worker process that runs many study points, one after the other, each as ``pptc run`` would.

A study's points used to start a new ``python -m pptc.cli run`` each (start-up, imports, the
build check's imports, about 200 ms beyond the point's loop). A :class:`Worker` keeps one such
process: it reads a command line (JSON, one per line) on stdin, runs it with
``pptc.cli.main`` in-process - new FMU instances, extracted afresh, for every point - and answers
``{"returncode": ..., "stderr": ...}`` on stdout: what :func:`subprocess.run` would have given.

A point that did not end with exit code 0 or 3 (an FMU error, a refused point, an interruption)
ends the process after answering; the next point starts a new one, so no point runs after a
failed FMU in the same interpreter. A worker that dies (a crash) answers with its negative exit
code and the end of its stderr, as a subprocess would.
"""

from __future__ import annotations

import io
import json
import subprocess
import sys
import tempfile
import traceback
from contextlib import redirect_stderr, redirect_stdout

__all__ = ["Worker", "REUSE_AFTER", "reap"]

REUSE_AFTER = (0, 3)
"""Exit codes after which the worker process runs the next point."""


class _Completed:
    def __init__(self, returncode: int, stderr: str) -> None:
        self.returncode, self.stderr, self.stdout = returncode, stderr, ""


class Worker:
    """One worker process, started on first use and again after a point that ended it."""

    def __init__(self) -> None:
        self._proc = None

    def run(self, argv: list[str]) -> _Completed:
        """``argv`` as for ``python -m pptc.cli`` (``["run", scenario, ...]``)."""
        if self._proc is None or self._proc.poll() is not None:
            self._err = tempfile.TemporaryFile("w+")      # a file: what the FMUs write never blocks
            self._proc = subprocess.Popen([sys.executable, "-m", "pptc.studies.worker"], stdin=subprocess.PIPE,
                                          stdout=subprocess.PIPE, stderr=self._err, text=True, bufsize=1)
        proc = self._proc
        try:
            proc.stdin.write(json.dumps(argv) + "\n")
            proc.stdin.flush()
            line = proc.stdout.readline()
        except (BrokenPipeError, OSError):
            line = ""
        if not line:                        # the process died: report it as subprocess.run would
            code = proc.wait()
            self._err.seek(0)
            err = self._err.read()
            self._proc = None
            return _Completed(code if code != 0 else 1, err)
        answer = json.loads(line)
        if answer["returncode"] not in REUSE_AFTER:
            self.close()
        return _Completed(answer["returncode"], answer["stderr"])

    def close(self, wait: bool = True):
        """End the process: its stdin closes and it exits after the point it runs.

        ``wait=False`` returns at once with the process (or None), for :func:`reap` later: an
        interpreter that loaded FMUs takes a tenth of a second or more to exit, which a study
        need not wait for before writing its table and figures."""
        proc, self._proc = self._proc, None
        if proc is not None:
            try:
                proc.stdin.close()
            except Exception:  # noqa: BLE001 - it is gone already
                pass
            if wait:
                reap([proc])
        return proc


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


def _serve() -> None:
    from pptc.cli.main import main

    for line in sys.stdin:
        argv = json.loads(line)
        err = io.StringIO()
        try:
            with redirect_stderr(err), redirect_stdout(io.StringIO()):
                code = main(argv)
        except SystemExit as exc:           # argparse and friends
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
            if not isinstance(exc.code, (int, type(None))):
                err.write(f"{exc.code}\n")
        except KeyboardInterrupt:
            err.write("KeyboardInterrupt\n")
            code = 130
        except BaseException:  # noqa: BLE001 - as an uncaught exception ends ``python -m pptc.cli``
            err.write(traceback.format_exc())
            code = 1
        sys.stdout.write(json.dumps({"returncode": code, "stderr": err.getvalue()}) + "\n")
        sys.stdout.flush()
        if code not in REUSE_AFTER:
            return


if __name__ == "__main__":
    _serve()
