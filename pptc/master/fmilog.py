"""Collect what FMUs log through the FMI 2.0 logger callback."""

from __future__ import annotations

from dataclasses import dataclass

from fmpy import calloc, free
from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                       fmi2CallbackLoggerTYPE)

__all__ = ["FmuLog", "LogRecord", "STATUS_NAMES"]

STATUS_NAMES = ("ok", "warning", "discard", "error", "fatal", "pending")
"""fmi2Status values by index."""


@dataclass(frozen=True)
class LogRecord:
    """One message an FMU logged."""

    instance: str
    status: int
    category: str
    message: str

    @property
    def status_name(self) -> str:
        return STATUS_NAMES[self.status] if 0 <= self.status < len(STATUS_NAMES) else str(self.status)

    def __str__(self) -> str:
        return f"[{self.status_name}] {self.instance}: {self.message}"


def _text(value) -> str:
    if value is None:
        return ""
    return value.decode("utf-8", "replace") if isinstance(value, bytes) else str(value)


class FmuLog:
    """A logger callback for ``fmi2Instantiate`` that keeps every message.

    Parameters
    ----------
    echo : callable, optional
        Called with each :class:`LogRecord` as it arrives (e.g. ``print``).

    Examples
    --------
    >>> log = FmuLog()
    >>> callbacks = log.callbacks()     # pass to FMU2Slave.instantiate(callbacks=...)
    >>> log.records
    []
    """

    def __init__(self, echo=None) -> None:
        self.records: list[LogRecord] = []
        self.echo = echo
        self._callbacks = None

    def _log(self, env, instance, status, category, message) -> None:
        rec = LogRecord(_text(instance), int(status), _text(category), _text(message))
        self.records.append(rec)
        if self.echo is not None:
            self.echo(rec)

    def callbacks(self) -> fmi2CallbackFunctions:
        """The callback structure; this object keeps it (and its C thunks) alive."""
        if self._callbacks is None:
            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(self._log)
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            self._callbacks = cb
        return self._callbacks

    def errors(self, instance: str | None = None) -> list[LogRecord]:
        """Messages at status error or fatal (optionally of one instance)."""
        return [r for r in self.records if r.status >= 3 and (instance is None or r.instance == instance)]
