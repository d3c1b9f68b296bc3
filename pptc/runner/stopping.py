"""Stopping a run: Ctrl-C, SIGTERM (through the command line) and the time limit.

The co-simulation steps in a thread of its own (:class:`LoopThread`); the thread that called
:func:`pptc.runner.run_scenario` waits for it (:meth:`LoopThread.wait`). Python raises
``KeyboardInterrupt`` in the main thread only, so a Ctrl-C reaches the waiting thread, never the
FMUs' code (pythonfmu runs its FMUs' Python in the calling thread, where an exception would
become a fatal FMU error). The waiting thread then asks the loop to stop
(:class:`StopToken`): the loop ends at the next communication point, keeping its rows. An FMU
call that does not return within the grace period (or a second Ctrl-C) makes the wait give up:
the caller writes what there is and leaves the thread in the FMU.

Nothing here installs a signal handler: what a signal does is the process's business (the
``pptc`` command makes SIGTERM act as Ctrl-C: :mod:`pptc.cli.process`).
"""

from __future__ import annotations

import threading
import time

__all__ = ["StopToken", "LoopThread", "GRACE_S", "POLL_S"]

GRACE_S = 3.0
"""After Ctrl-C, SIGTERM or the time limit: seconds an FMU call may take before the run is ended
without it (rows flushed, summary written)."""

POLL_S = 0.1
"""How often the waiting thread wakes (a signal delivered to another thread is seen at the next wake)."""


class StopToken:
    """A request to stop, read by the loop at every communication point (``reason is not None``)."""

    __slots__ = ("reason", "status")

    def __init__(self) -> None:
        self.reason: str | None = None      # "SIGINT", "SIGTERM", "time limit"
        self.status: str | None = None      # "interrupted", "timed_out"

    def request(self, reason: str, status: str) -> None:
        if self.reason is None:
            self.reason, self.status = reason, status


class LoopThread:
    """``target()`` in a thread of its own, waited for by the caller (see the module docstring).

    Attributes
    ----------
    error : BaseException or None
        What ``target`` raised (re-raised in the caller by :meth:`result`).
    interrupted : KeyboardInterrupt or None
        The Ctrl-C (or SIGTERM) the wait turned into a stop request.
    abandoned : bool
        True when the wait gave up on the thread (an FMU call that did not return).
    """

    def __init__(self, target, token: StopToken) -> None:
        self.token, self.abandoned = token, False
        self.error: BaseException | None = None
        self.interrupted: KeyboardInterrupt | None = None
        self._done = threading.Event()

        def run():
            try:
                target()
            except BaseException as exc:  # noqa: BLE001 - handed to the caller
                self.error = exc
            finally:
                self._done.set()

        self._thread = threading.Thread(target=run, name="pptc-cosimulation", daemon=True)

    def _wait_until(self, deadline: float | None) -> bool:
        """Wait for the thread until ``deadline`` (monotonic; None: no limit); True when it ended."""
        while not self._done.is_set():
            left = POLL_S if deadline is None else min(POLL_S, deadline - time.monotonic())
            if left <= 0:
                return False
            self._done.wait(left)
        return True

    @property
    def started(self) -> bool:
        """The loop's thread was started, or a stop request reached :meth:`wait` (which then owns the
        interruption)."""
        return self._thread.ident is not None or self.interrupted is not None

    def wait(self, time_limit: float | None = None, grace: float = GRACE_S) -> None:
        """Start the loop (unless started) and wait for it; on Ctrl-C or at the time limit ask it to
        stop and wait ``grace`` more seconds for it (a second Ctrl-C ends that wait at once). A
        Ctrl-C while the thread is being started is a stop request like any other."""
        try:
            if self._thread.ident is None:
                self._thread.start()
            if self._wait_until(None if time_limit is None else time.monotonic() + time_limit):
                return
            self.token.request("time limit", "timed_out")
        except KeyboardInterrupt as exc:
            self.interrupted = exc
            self.token.request(str(exc) or "SIGINT", "interrupted")
            if self._thread.ident is None:      # interrupted before the thread began: nothing to wait for
                self._done.set()
        try:
            self.abandoned = not self._wait_until(time.monotonic() + grace)
        except KeyboardInterrupt:
            self.abandoned = not self._done.is_set()

    def result(self) -> None:
        """Re-raise what the loop raised, if anything (not for an abandoned loop)."""
        if self.error is not None and not self.abandoned:
            raise self.error
