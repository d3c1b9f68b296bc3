"""One set of helpers for the project's TOML files (scenarios, studies): reading and validating.

Every problem is a :class:`ScenarioError` (``file: key.path: problem``), reported by the command
line in one line with exit code 2. Reading checks what the path is before opening it (a FIFO or
a device would block or never end), reads at most :data:`MAX_FILE_BYTES`, accepts a UTF-8 byte
order mark, and turns a TOML nesting too deep for the parser into a one-line error.
"""

from __future__ import annotations

import math
import os
import re
import stat
import tomllib
from pathlib import Path

from ..errors import ScenarioError
from ..names import hint as _hint
from ..master.system import ORDERS, experiment_problem

__all__ = ["read_toml", "read_data_file", "table", "number", "numbers", "string", "positive_int",
           "boolean", "plain_name", "qualified", "check_experiment", "check_decimation", "ORDERS",
           "MAX_FILE_BYTES", "short"]

MAX_FILE_BYTES = 4 << 20
"""4 MiB: a scenario or study is a few kB; anything larger is not one."""

_PLAIN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.+-]*\Z")


def read_data_file(path, source: str | None = None, limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes; anything else is a ScenarioError."""
    path = Path(path)
    source = str(path) if source is None else source
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise ScenarioError("no such file", source, "") from None
    except OSError as exc:
        raise ScenarioError(f"cannot read: {exc.strerror or exc}", source, "") from None
    if stat.S_ISDIR(st.st_mode):
        raise ScenarioError("is a directory, not a file", source, "")
    if not stat.S_ISREG(st.st_mode):
        raise ScenarioError("is not a regular file (a FIFO, socket or device)", source, "")
    if st.st_size > limit:
        raise ScenarioError(f"is {st.st_size} bytes, more than the limit of {limit}", source, "")
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        try:
            with os.fdopen(fd, "rb") as f:
                fd = None      # type: ignore[assignment]  # the file object owns it now
                data = f.read(limit + 1)
        finally:
            if fd is not None:
                os.close(fd)
    except OSError as exc:
        raise ScenarioError(f"cannot read: {exc.strerror or exc}", source, "") from None
    if len(data) > limit:
        raise ScenarioError(f"is larger than the limit of {limit} bytes", source, "")
    return data


def read_toml(path, source: str | None = None) -> dict:
    """Read a TOML file (see the module docstring)."""
    source = str(path) if source is None else source
    data = read_data_file(path, source)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"not UTF-8 text (byte {exc.start}): not a TOML file", source, "") from None
    if "\0" in text:
        raise ScenarioError("contains a NUL character: not a TOML file", source, "")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"not valid TOML: {exc}", source, "") from None
    except RecursionError:
        raise ScenarioError("not valid TOML here: arrays or tables nested too deeply", source, "") from None


def _depth_ok(value, depth=0, limit=32) -> bool:
    if depth > limit:
        return False
    if isinstance(value, dict):
        return all(_depth_ok(v, depth + 1, limit) for v in value.values())
    if isinstance(value, list):
        return all(_depth_ok(v, depth + 1, limit) for v in value)
    return True


def unknown(source, where, key, allowed):
    hint = _hint(key, list(allowed), f"; allowed: {', '.join(allowed)}")
    raise ScenarioError(f"unknown key{hint}", source, f"{where}.{key}" if where else key)


def table(source, where, value, allowed=None, required=()):
    """A table with only ``allowed`` keys (any when None) and every ``required`` one."""
    if not isinstance(value, dict):
        raise ScenarioError(f"must be a table, got {type(value).__name__}", source, where)
    if where == "" and not _depth_ok(value):
        raise ScenarioError("arrays or tables nested more than 32 deep", source, "")
    if allowed is not None:
        for key in value:
            if key not in allowed:
                unknown(source, where, key, allowed)
    for key in required:
        if key not in value:
            raise ScenarioError("is required", source, f"{where}.{key}" if where else key)
    return value


def number(source, where, value):
    """A finite number, as float (an integer too large for a float is refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"must be a finite number, got {short(value)}", source, where)
    try:
        out = float(value)
    except OverflowError:
        raise ScenarioError(f"must be a finite number, got an integer of {len(str(value))} "
                            f"digits", source, where) from None
    if not math.isfinite(out):
        raise ScenarioError(f"must be a finite number, got {value!r}", source, where)
    return out


def numbers(source, where, value, keys: dict) -> dict:
    """A table of finite numbers (``[criteria]``, ``[find_max_step]``), each as float.

    Parameters
    ----------
    source : str
        The file, for error messages.
    where : str
        The table's name in the file.
    value : dict
        The table as read from TOML.
    keys : dict
        Each key the table may have -> its default, or None for a key left out when not given.

    Returns
    -------
    dict
        Key -> float in ``keys``' order: the keys given and those with a default.

    Raises
    ------
    ScenarioError
        Not a table, an unknown key (with the closest valid one), or a value that is not a finite number.
    """
    table(source, where, value, tuple(keys))
    return {key: number(source, f"{where}.{key}", value.get(key, default)) for key, default in keys.items()
            if key in value or default is not None}


def positive_int(source, where, value, limit=None):
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ScenarioError(f"must be a positive integer, got {short(value)}", source, where)
    if limit is not None and value > limit:
        raise ScenarioError(f"must be at most {limit}, got {short(value)}", source, where)
    return value


def check_decimation(source, where, value):
    """``output.decimation``, ``run.decimation`` and ``--decimation``: a positive integer."""
    return positive_int(source, where, value, limit=2**62)


def boolean(source, where, value):
    if not isinstance(value, bool):
        raise ScenarioError(f"must be true or false, got {short(value)}", source, where)
    return value


def string(source, where, value):
    if not isinstance(value, str) or not value:
        raise ScenarioError(f"must be a non-empty string, got {short(value)}", source, where)
    return value


def plain_name(source, where, value, what="name"):
    """A name used as a file or folder name: letters, digits, ``_ . + -``, not starting with
    ``.`` or ``-``, at most 100 characters (no path separators, no ``..``)."""
    string(source, where, value)
    if len(value) > 100 or not _PLAIN.match(value):
        raise ScenarioError(f"{short(value)} is not a plain {what}: use letters, digits and "
                            f"_ . + - (not first), at most 100 characters; it names a folder", source, where)
    return value


def qualified(source, where, value, instances):
    string(source, where, value)
    inst, sep, var = value.partition(".")
    if not sep or not inst or not var:
        raise ScenarioError(f"{short(value)} is not of the form instance.variable", source, where)
    if inst not in instances:
        hint = _hint(inst, list(instances), f"; instances: {', '.join(instances)}")
        raise ScenarioError(f"unknown instance {short(inst)}{hint}", source, where)
    return value


MAX_STEPS = 10 ** 10
"""Most communication steps of a run (about 4.6 days at 40 us a step: Example 1 runs at 36 us)."""

MAX_WINDOW_VALUES = 2 ** 27
"""Most values of e1^2 the RMS window of a run's last 10 s holds (:class:`pptc.results.metrics.LoopMetrics`:
min(10 s / step, steps + 1) of them, 8 bytes each): 1 GiB."""


def work_problem(start: float, stop: float, step: float) -> str | None:
    """Why a run from ``start`` to ``stop`` at ``step`` (a valid experiment) is more than a run may be
    (:data:`MAX_STEPS`, :data:`MAX_WINDOW_VALUES`), or None."""
    steps = (stop - start) / step
    if steps > MAX_STEPS:
        return (f"{steps:.3g} steps of {step!r} s over stop - start = {stop - start!r} s: "
                f"at most {MAX_STEPS:.0e} steps a run")
    window = min(10.0 / step, steps + 1)
    if window > MAX_WINDOW_VALUES:
        return (f"{step!r} s keeps {window:.3g} values of e1^2 for the RMS of the last 10 s "
                f"({8 * window / 2 ** 30:.3g} GiB): at most {MAX_WINDOW_VALUES} (a step of at least "
                f"{10.0 / MAX_WINDOW_VALUES:.2g} s, or a shorter run)")
    return None


def check_experiment(source, start, stop, step, order, names):
    """start, stop, step and order of a fixed-step experiment; ``names`` maps each to its key."""
    for key, value in (("start", start), ("stop", stop), ("step", step)):
        number(source, names[key], value)
    if not math.isfinite(stop - start):
        raise ScenarioError(f"the horizon stop - start = {stop} - {start} overflows", source, names["stop"])
    problem = experiment_problem(start, stop, step)
    if problem is not None:
        raise ScenarioError(problem[1], source, names[problem[0]])
    too_much = work_problem(start, stop, step)
    if too_much is not None:
        raise ScenarioError(too_much, source, names["step"])
    if order not in ORDERS:
        hint = _hint(str(order), ORDERS)
        raise ScenarioError(f"must be one of {', '.join(ORDERS)}, got {short(order)}{hint}", source, names["order"])


def short(value, limit=60) -> str:
    """``repr`` cut to ``limit`` characters (a 400-digit number or a long string stays one line)."""
    try:
        text = repr(value)
    except ValueError:          # int too large to convert
        return f"an integer of more than {limit} digits"
    text = " ".join(text.split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


MAX_TIME_LIMIT_S = 1e9
"""Longest time limit taken, in seconds (about 31 years): the waits that enforce a limit take at
most ``threading.TIMEOUT_MAX`` (about 9.2e9 s on Linux); beyond, Python raises OverflowError."""


def time_limit_problem(value) -> str | None:
    """Why ``value`` is not a time limit (a number of seconds in (0, :data:`MAX_TIME_LIMIT_S`]), or None."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"must be a number of seconds, got {value!r}"
    if not (value > 0 and math.isfinite(value)):
        return f"must be a positive number of seconds, got {value!r}"
    if value > MAX_TIME_LIMIT_S:
        return f"must be at most {MAX_TIME_LIMIT_S:g} seconds, got {value!r}"
    return None

