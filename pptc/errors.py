"""The errors of pptc: one tree, each error saying where (file, key) and with which exit code.

::

    PptcError                    anything pptc reports in one line
    +-- InputError               bad input or an unusable folder; nothing was run         exit 2
    |   +-- ScenarioError        a scenario or study file (file, key path)
    |   +-- ConfigurationError   the scenario against its FMUs (key: connections[2].to ...)
    |   |   +-- UnsafeFmuError   an FMU archive refused before extraction (file)
    |   +-- BuildError           a plant description or reference table that cannot be built
    |   +-- OutputError          a run, study or FMU folder that cannot be used
    |   +-- RunFolderError       a run folder that cannot be read, plotted or compared
    +-- FmuCallError             an FMU returned discard, error or fatal during a run     exit 4
    +-- StudyFailedError         every point of a study failed (none gave a result)       exit 4
    +-- ResultsWriteError        results.csv or summary.json could not be written         exit 5
    +-- UnsupportedEnvironmentError  not Linux x86-64, or a binary pptc does not know     exit 7

Every class takes the problem, the file and the key in that order, ``(problem, file=None,
key=None)``: ``ScenarioError(problem, source, where)``, ``ConfigurationError(problem, key=where)``
(the file filled in later with :meth:`PptcError.at`), ``UnsupportedEnvironmentError(problem, binary)``;
only :class:`FmuCallError` takes the failed call instead (instance, function, status, time, messages).

:data:`EXIT_CODES` maps a run's status to the exit code of ``pptc run``; the command line maps
an error to its exit code through :attr:`PptcError.exit_code` and nowhere else. The models
(:mod:`pptc.plant`, :mod:`pptc.controller`, :mod:`pptc.reference`) ship inside FMUs without the
rest of pptc, so they raise their own ``ValueError`` subclasses; :mod:`pptc.fmubuild` turns those
into :class:`BuildError` where it reads a description or a table.

:class:`RunInterrupted` is not a :class:`PptcError`: it is the ``KeyboardInterrupt`` that
:func:`pptc.run` raises after Ctrl-C, once the rows are flushed and the summary is written
(``exc.result`` holds what was computed).
"""

from __future__ import annotations

__all__ = ["PptcError", "InputError", "ScenarioError", "ConfigurationError", "UnsafeFmuError", "BuildError",
           "OutputError", "RunFolderError", "FmuCallError", "StudyFailedError", "ResultsWriteError",
           "UnsupportedEnvironmentError", "RunInterrupted", "EXIT_CODES",
           "EXIT_OK", "EXIT_USAGE", "EXIT_BOUND_VIOLATED", "EXIT_FMU_FAILED", "EXIT_WRITE_FAILED",
           "EXIT_TIMED_OUT", "EXIT_ENVIRONMENT", "EXIT_INTERRUPTED", "exit_codes_help", "check_platform"]

EXIT_OK = 0
EXIT_USAGE = 2
"""Bad input (scenario, study, options, folders, a parameter an FMU refuses at initialization)."""
EXIT_BOUND_VIOLATED = 3
EXIT_FMU_FAILED = 4
EXIT_WRITE_FAILED = 5
EXIT_TIMED_OUT = 6
EXIT_ENVIRONMENT = 7
"""The environment is not supported: the system (pptc runs on Linux x86-64 only) or the native binary
of an installed pythonfmu or pythonfmu3 that pptc does not know how to patch
(:class:`UnsupportedEnvironmentError`); nothing was run or built."""
EXIT_INTERRUPTED = 130

EXIT_CODES = {"ok": EXIT_OK, "terminated": EXIT_OK, "bound_violated": EXIT_BOUND_VIOLATED,
              "error": EXIT_FMU_FAILED, "write_failed": EXIT_WRITE_FAILED, "timed_out": EXIT_TIMED_OUT,
              "interrupted": EXIT_INTERRUPTED}
"""Exit code of ``pptc run`` per status of a run (``terminated``: an FMU asked to end the simulation)."""


def exit_codes_help() -> str:
    """The exit codes, for the command line's help texts (one place, all of them)."""
    return (f"Exit codes: {EXIT_OK} ok, {EXIT_USAGE} bad input, {EXIT_BOUND_VIOLATED} bound violated, "
            f"{EXIT_FMU_FAILED} FMU failure, {EXIT_WRITE_FAILED} results could not be written, {EXIT_TIMED_OUT} "
            f"time limit reached, {EXIT_ENVIRONMENT} environment not supported, {EXIT_INTERRUPTED} interrupted.")


def _one_line(text) -> str:
    return " ".join(str(text).split())


class PptcError(Exception):
    """A problem reported in one line: ``file: key: problem`` (the parts that are known).

    Parameters
    ----------
    problem : str
        What is wrong.
    file : str or path-like, optional
        The file at fault (a scenario, a study, a plant description, an FMU, a folder).
    key : str, optional
        Where in it (``instances.plant.parameters.iota``, ``--step`` ...).
    """

    exit_code = EXIT_USAGE

    def __init__(self, problem: str, file=None, key: str | None = None) -> None:
        self.problem = str(problem)
        self.file = None if file is None else str(file)
        self.key = None if key is None or key == "" else str(key)
        super().__init__(self.problem)

    def at(self, file=None, key: str | None = None) -> "PptcError":
        """Fill in the file and the key where they are not known yet; returns the error itself
        (``raise exc.at(file=scenario.source)``: no new exception wraps it)."""
        if self.file is None and file is not None:
            self.file = str(file)
        if self.key is None and key:
            self.key = str(key)
        return self

    def __str__(self) -> str:
        key = None if self.key is None else self.key if self.key.isprintable() else repr(self.key)[1:-1]
        return ": ".join([part for part in (self.file, key) if part] + [_one_line(self.problem)])

    def __reduce__(self):
        return _rebuild, (type(self), self.__dict__)


def _rebuild(cls, state):
    error = cls.__new__(cls)
    Exception.__init__(error, state.get("problem", ""))
    error.__dict__.update(state)
    return error


class InputError(PptcError, ValueError):
    """Bad input (a file, an option, a folder): nothing was run (exit code 2)."""


class ScenarioError(InputError):
    """A problem in a scenario or study file: ``ScenarioError(problem, source, where)``."""

    @property
    def source(self) -> str | None:
        return self.file

    @property
    def where(self) -> str | None:
        return self.key


class ConfigurationError(InputError):
    """The system is inconsistent with its FMUs (unknown variable, bad connection ...);
    ``ConfigurationError(problem, key=where)``, the file filled in by whoever knows it (:meth:`at`)."""

    @property
    def where(self) -> str:
        return self.key or ""


class UnsafeFmuError(ConfigurationError):
    """An FMU archive refused before anything was extracted (its path is in the message)."""


class BuildError(InputError):
    """A plant description, reference table or FMU name that cannot be built."""


class OutputError(InputError):
    """A run, study or FMU folder that cannot be used (not writable, taken, a link ...)."""


class RunFolderError(InputError):
    """A run folder that cannot be read, plotted or compared."""


class FmuCallError(PptcError):
    """An FMI function returned discard, error or fatal (exit code 4).

    Attributes
    ----------
    instance : str
    function : str
        e.g. ``fmi2DoStep``.
    status : int
        fmi2Status (2 discard, 3 error, 4 fatal).
    time : float or None
        Communication point of the failed call.
    messages : list of str
        What the instance logged at level error or above just before.
    """

    exit_code = EXIT_FMU_FAILED
    STATUS = {1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}

    def __init__(self, instance: str, function: str, status: int, time: float | None, messages) -> None:
        self.instance, self.function, self.status, self.time = instance, function, status, time
        self.messages = list(messages)
        when = "" if time is None else f" at t = {time:.9g} s"
        reason = f": {self.reason}" if self.messages else " (the FMU logged no reason)"
        super().__init__(f"{instance}: {function} returned {self.status_name}{when}{reason}")

    def at_time(self, time: float | None, function: str | None = None) -> "FmuCallError":
        """The same failure at communication point ``time`` (and named ``function``)."""
        return FmuCallError(self.instance, function or self.function, self.status, time, self.messages)

    @property
    def reason(self) -> str:
        """The FMU's own last message (pythonfmu's generic fatal notice only if there is nothing else)."""
        own = [m for m in self.messages if not m.startswith("Fatal py exception encountered")]
        return _one_line((own or self.messages)[-1]) if self.messages else ""

    @property
    def status_name(self) -> str:
        return self.STATUS.get(self.status, str(self.status))


class StudyFailedError(PptcError):
    """Every point of a study (or every step of a scan) failed: error, timed_out or write_failed,
    none with a result (exit code 4); raised once the table is written."""

    exit_code = EXIT_FMU_FAILED


class ResultsWriteError(PptcError, OSError):
    """results.csv or summary.json could not be written (exit code 5)."""

    exit_code = EXIT_WRITE_FAILED


class UnsupportedEnvironmentError(PptcError):
    """This system, or the native binary of an installed package, is not one pptc supports (exit
    code 7): not a mistake in the input, and nothing the input can change. ``file`` names the binary
    at fault, when there is one; the problem names the package, its version and the command that
    fixes it (``pip install pythonfmu==0.7.0``)."""

    exit_code = EXIT_ENVIRONMENT


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`pptc.run`: raised once the rows are flushed and the summary says
    ``interrupted``; ``result`` is the :class:`pptc.results.RunResult` of what was computed."""

    def __init__(self, result) -> None:
        super().__init__(f"interrupted at t = {result.summary.get('t_end')} s")
        self.result = result


def check_platform(name: str | None = None, system: str | None = None, machine: str | None = None) -> None:
    """Raise :class:`UnsupportedEnvironmentError` unless this is Linux on x86-64, in one line.

    pptc needs a POSIX system (``fcntl`` locks, ``/proc``, POSIX signals), and builds its FMUs with
    pythonfmu and pythonfmu3, whose wheels carry native binaries for Linux x86-64 and Windows x86-64
    only (no macOS, no ARM): Linux x86-64 is where both hold.

    Parameters
    ----------
    name, system, machine : str, optional
        ``os.name``, ``platform.system()`` and ``platform.machine()`` (the running system's by default).

    Raises
    ------
    UnsupportedEnvironmentError
        Naming the system found.
    """
    import os
    import platform

    name = os.name if name is None else name
    system = platform.system() if system is None else system
    machine = platform.machine() if machine is None else machine
    if name == "posix" and system == "Linux" and machine.lower() in ("x86_64", "amd64"):
        return
    found = " ".join(part for part in (system, machine) if part) or "an unknown system"
    if name != "posix":
        found += f" (os.name {name!r}, not POSIX)"
    raise UnsupportedEnvironmentError(f"pptc-fmu runs on Linux x86-64 only, not on {found}: it needs POSIX (fcntl "
                                      f"locks, /proc, signals), and pythonfmu and pythonfmu3, which build its FMUs, "
                                      f"ship binaries for Linux x86-64 and Windows x86-64 only")
