"""What the ``pptc`` command does to its process, and the library never does.

:func:`as_command` makes stdout and stderr safe to write to (a closed pipe loses the text, not the
exit code), makes SIGTERM stop the command as Ctrl-C does, runs the command, turns a Ctrl-C
outside a run into exit code 130, and leaves with ``os._exit`` once stdout and stderr are
flushed: a run abandoned in a hung FMU call leaves a thread in it, and an FMU built by another
pythonfmu build than ours may still free memory twice at process exit (docs/interop.md).
"""

from __future__ import annotations

import os
import signal
import sys

from ..errors import EXIT_INTERRUPTED, PptcError, check_platform

__all__ = ["command", "as_command", "SafeStream", "HELD"]


class SafeStream:
    """stdout/stderr that never raise: a closed pipe (``pptc run ... | head -1``) or a full
    device loses the text, not the exit code."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text):
        try:
            return self._stream.write(text)
        except (OSError, ValueError):
            return len(text)

    def flush(self):
        try:
            self._stream.flush()
        except (OSError, ValueError):
            pass

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _terminated(signum, frame):
    raise KeyboardInterrupt(signal.Signals(signum).name)


HELD = (signal.SIGINT, signal.SIGTERM)
"""The signals :func:`command` holds back while the command's modules load."""


def _mask(how: str) -> None:
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(getattr(signal, how), HELD)


def command() -> None:
    """The ``pptc`` console script (and ``python -m pptc.cli``).

    SIGINT and SIGTERM are blocked while the commands' modules load (numpy, fmpy, ...: a large share
    of a short command), and unblocked inside :func:`as_command`'s handling: one that arrived during
    the imports is delivered there and ends the command with exit code 130 and one line, not with
    a traceback from the middle of an import. (Only the interpreter's own start, before this
    function runs, is not covered.)"""
    signal.signal(signal.SIGTERM, _terminated)
    _mask("SIG_BLOCK")
    try:
        check_platform()        # before the imports, which may fail elsewhere than on POSIX
        from .app import main
    except PptcError as exc:
        print(f"pptc: error: {exc}", file=sys.stderr)
        if sys.stderr is not None:
            sys.stderr.flush()
        os._exit(exc.exit_code)
    except BaseException:
        _mask("SIG_UNBLOCK")
        raise
    as_command(main, unblock=True)


def as_command(main, interrupted: int = EXIT_INTERRUPTED, unblock: bool = False) -> None:
    """Run ``main()`` as the process's command and exit with the code it returns.

    SIGTERM is made to stop the command as Ctrl-C does (a batch system ending the job); with
    ``unblock``, the signals :func:`command` held back are let through first, inside the handling
    of Ctrl-C."""
    signal.signal(signal.SIGTERM, _terminated)
    for name in ("stdout", "stderr"):
        if getattr(sys, name) is not None:
            setattr(sys, name, SafeStream(getattr(sys, name)))
    try:
        if unblock:
            _mask("SIG_UNBLOCK")        # a signal held back is raised here
        check_platform()
        code = main()
    except PptcError as exc:
        print(f"pptc: error: {exc}", file=sys.stderr)
        code = exc.exit_code
    except KeyboardInterrupt:       # Ctrl-C outside a run (a run handles it itself: exit 130 with a summary)
        print("pptc: interrupted", file=sys.stderr)
        code = interrupted
    for stream in (sys.stdout, sys.stderr):
        if stream is not None:          # None: the command was started with that descriptor closed
            stream.flush()
    os._exit(code)
