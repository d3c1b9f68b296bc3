"""Waiting in tests for an event (a file appearing, a process state, a row written), never for a fixed time."""

import time
from pathlib import Path


def wait_for(condition, what: str, timeout: float = 60.0, every: float = 0.01, proc=None):
    """``condition()``'s first true value, checked every ``every`` s until ``timeout`` s have passed.

    Parameters
    ----------
    condition : callable
        Of no arguments; true once the event has happened.
    what : str
        The event, for the failure's message ("results.csv has its first row").
    timeout : float
        Seconds before the test fails.
    every : float
        Seconds between two checks.
    proc : subprocess.Popen, optional
        A process the event needs: its end before the event fails the test at once, with its stderr.

    Raises
    ------
    AssertionError
        The event did not happen within ``timeout`` s, or ``proc`` ended first.
    """
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if proc is not None and proc.poll() is not None:
            err = proc.stderr.read() if proc.stderr is not None else ""
            raise AssertionError(f"the process ended (exit code {proc.returncode}) before {what}: {err}")
        if time.monotonic() >= deadline:
            raise AssertionError(f"waited {timeout:g} s for {what}: it did not happen")
        time.sleep(every)


def wait_for_signal(what: str, timeout: float = 30.0):
    """Wait until a signal's handler raises (a SIGINT's KeyboardInterrupt) out of this call.

    Raises
    ------
    AssertionError
        No handler raised within ``timeout`` s.
    """
    wait_for(lambda: False, what, timeout)


def last_time(results: Path):
    """The time of the last complete row of a results.csv (its first column), or None before the
    first row (no file, the header alone, or a row still being written)."""
    try:
        with open(results, "rb") as f:
            f.seek(0, 2)
            f.seek(max(0, f.tell() - 4096))
            tail = f.read()
    except OSError:
        return None
    lines = tail.split(b"\n")[:-1]          # the last complete lines (a file ends with "\n")
    if not lines:
        return None
    try:
        return float(lines[-1].split(b",")[0])
    except ValueError:                      # the header
        return None


def rows_written(results: Path) -> int:
    """The complete rows of a results.csv on disk, the header aside (0 before the file exists)."""
    try:
        return max(0, Path(results).read_bytes().count(b"\n") - 1)
    except OSError:
        return 0
