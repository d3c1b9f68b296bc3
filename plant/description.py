"""Plant description files: a strict-feedback plant (eq. 1) with its hysteresis (eq. 2), as TOML data.

The format (every key but ``f`` optional)::

    name = "MyPlant4"                       # model identifier and FMU file name
    description = "..."
    f = ["0", "0.1*sin(x2)", "-a*x3", "0.5*cos(x1) - x4"]     # f_1..f_n; n = len(f)
    tau = ["0", "0", "0", "0.1*sin(t)"]     # disturbances tau_i(t), default "0"
    x0 = [0, 0, 0, 0]                       # initial state, default zeros
    max_substep = 2.5e-4                    # longest RK4 substep inside a step, s (default 1e-3)
    [parameters]                            # named constants, each a tunable FMU parameter
    a = 1.5
    [hysteresis]                            # eq. 2; defaults hbar 1, iota 3.1635, Lambda 0.345
    hbar = 1.0
    iota = 3.1635
    Lambda = 0.345
    aleph0 = 0.0

The plant is x_i' = x_{i+1} + f_i + tau_i (i < n), x_n' = aleph + f_n + tau_n,
y = x1. f_i may use x1..x_i for i < n (the strict-feedback form; f_n may use every
state) and the parameters; tau_i may use ``t`` and the parameters. Every mistake is a
:class:`DescriptionError` naming the file, the key (with its index) and the offending
name with the closest valid one. The expressions' whitelist is in
:mod:`pptc.plant.expressions`.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from .codegen import advance_source, make_rhs, rhs_source
from .expressions import FUNCTIONS, CONSTANTS, Expression, ExpressionError, closest, parse_expression
from .hysteresis import HysteresisParameters

__all__ = ["DescriptionError", "PlantDescription", "load_description", "parse_description",
           "RESERVED_NAMES", "MAX_ORDER", "MAX_FILE_BYTES"]

MAX_ORDER = 32
"""Largest plant order accepted (the controller FMUs go to n = 8)."""

MAX_FILE_BYTES = 1 << 20
"""Largest description file read, in bytes."""

DEFAULT_MAX_SUBSTEP = 1e-3
"""RK4 substep when the description gives none: one substep per 1 ms communication step."""

KEYS = ("name", "description", "f", "tau", "x0", "max_substep", "parameters", "hysteresis")
HYSTERESIS_KEYS = ("hbar", "iota", "Lambda", "aleph0")
_IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,63}\Z")
_PARAMETER = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,63}\Z")

RESERVED_NAMES = frozenset({"t", "aleph", "v", "y", "max_substep", *HYSTERESIS_KEYS, "v0", *FUNCTIONS, *CONSTANTS})
"""Names a ``[parameters]`` entry cannot take (besides ``x<i>`` and ``x<i>_0``): they are
variables, functions or FMU parameters of their own."""


class DescriptionError(ValueError):
    """A mistake in a plant description: ``file: key: problem``."""

    def __init__(self, source: str, where: str, problem: str) -> None:
        self.source, self.where, self.problem = source, where, problem
        super().__init__(f"{source}: {where + ': ' if where else ''}{problem}")


def _finite(source, where, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise DescriptionError(source, where, f"must be a number, got {value!r}")
    try:
        number = float(value)
    except OverflowError:
        raise DescriptionError(source, where, "is too large") from None
    if not math.isfinite(number):
        raise DescriptionError(source, where, f"must be finite, got {value!r}")
    return number


@dataclass(frozen=True)
class PlantDescription:
    """A checked plant description.

    Attributes
    ----------
    name : str
        Model identifier (an identifier of at most 64 characters).
    f, tau : tuple of str
        The expressions as written (``tau`` padded with ``"0"``).
    x0 : tuple of float
    max_substep : float
    parameters : dict
        Name -> default value, in file order.
    hysteresis : dict
        hbar, iota, Lambda, aleph0.
    """

    name: str
    description: str
    f: tuple[str, ...]
    tau: tuple[str, ...]
    x0: tuple[float, ...]
    max_substep: float
    parameters: dict = field(default_factory=dict)
    hysteresis: dict = field(default_factory=dict)
    source: str = "<description>"

    @property
    def order(self) -> int:
        return len(self.f)

    @property
    def title(self) -> str:
        return self.description or f"strict-feedback plant {self.name}, order {self.order}"

    def to_data(self) -> dict:
        """The description as TOML/JSON-ready data (what :func:`parse_description` reads)."""
        return {"name": self.name, "description": self.description, "f": list(self.f), "tau": list(self.tau),
                "x0": list(self.x0), "max_substep": self.max_substep, "parameters": dict(self.parameters),
                "hysteresis": dict(self.hysteresis)}

    def rhs_source(self) -> str:
        """Python source of the generated right-hand side (see :mod:`pptc.plant.codegen`)."""
        return self._source

    def make_rhs(self, parameter_values: dict | None = None):
        """``rhs(t, x, aleph)`` with the parameters bound (defaults, updated by ``parameter_values``)."""
        return make_rhs(self._source, self._values(parameter_values))

    def make_advance(self, parameter_values: dict | None = None):
        """``advance(t0, x, aleph, h, substeps)``: RK4 over one step with the right-hand side written in
        (:func:`pptc.plant.codegen.advance_source`; bit-identical to :func:`pptc.plant.integrate.rk4_advance`)."""
        return make_rhs(self._advance_source, self._values(parameter_values))

    def _values(self, parameter_values):
        values = dict(self.parameters)
        for key, value in (parameter_values or {}).items():
            if key not in values:
                raise ValueError(f"plant {self.name} has no parameter {key!r}")
            values[key] = float(value)
        for key, value in values.items():
            if not math.isfinite(value):
                raise ValueError(f"parameter {key} must be finite, got {value}")
        return [values[p] for p in self.parameters]


def parse_description(data, source: str = "<description>") -> PlantDescription:
    """Check description data (as read from TOML) and return a :class:`PlantDescription`.

    Raises
    ------
    DescriptionError
    """
    if not isinstance(data, dict):
        raise DescriptionError(source, "", f"must be a table, got {type(data).__name__}")
    _known(source, "", data, KEYS)
    name = data.get("name", Path(source).stem if source != "<description>" else None)
    if not isinstance(name, str) or not _IDENTIFIER.match(name):
        raise DescriptionError(source, "name", f"must be an identifier (a letter, then letters, digits or _; at "
                                               f"most 64 characters), got {name!r}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise DescriptionError(source, "description", "must be a string")
    f_raw, tau_raw = _right_hand_sides(source, data)
    n = len(f_raw)
    states = {f"x{i}" for i in range(1, n + 1)}
    parameters = _parameters(source, data.get("parameters", {}))
    f = _expressions(source, "f", f_raw, lambda i: states | set(parameters))
    _strict_feedback(source, f, states)
    tau = _expressions(source, "tau", tau_raw, lambda i: set(parameters) | {"t"})
    x0_raw = data.get("x0", [0.0] * n)
    if not isinstance(x0_raw, list) or len(x0_raw) != n:
        raise DescriptionError(source, "x0", f"must be an array of {n} numbers (one per state)")
    x0 = tuple(_finite(source, f"x0[{i}]", v) for i, v in enumerate(x0_raw))
    max_substep = _finite(source, "max_substep", data.get("max_substep", DEFAULT_MAX_SUBSTEP))
    if not max_substep > 0:
        raise DescriptionError(source, "max_substep", f"must be > 0, got {max_substep}")
    desc = PlantDescription(name, description, tuple(e.text for e in f), tuple(e.text for e in tau), x0,
                            max_substep, parameters, _hysteresis(source, data.get("hysteresis", {})), source)
    _attach_code(source, desc, f, tau, list(parameters))
    return desc


def _known(source, where, table: dict, allowed) -> None:
    """Every key of ``table`` is one of ``allowed`` (else: the closest one named)."""
    for key in table:
        if key not in allowed:
            near = closest(key, allowed)
            raise DescriptionError(source, f"{where}.{key}" if where else key, "unknown key" +
                                   (f"; did you mean {near!r}?" if near else "") + f" (allowed: {', '.join(allowed)})")


def _right_hand_sides(source, data) -> tuple[list, list]:
    """The raw ``f`` (required, 1..MAX_ORDER entries) and ``tau`` (padded with "0" to the same length)."""
    if "f" not in data:
        raise DescriptionError(source, "f", "is required (the list f_1..f_n; n = its length)")
    f_raw = data["f"]
    if not isinstance(f_raw, list) or not f_raw:
        raise DescriptionError(source, "f", "must be a non-empty array of expressions, one per state")
    n = len(f_raw)
    if n > MAX_ORDER:
        raise DescriptionError(source, "f", f"has {n} entries; at most {MAX_ORDER}")
    tau_raw = data.get("tau", ["0"] * n)
    if not isinstance(tau_raw, list) or len(tau_raw) > n:
        raise DescriptionError(source, "tau", f"must be an array of at most {n} expressions (one per state)")
    return f_raw, list(tau_raw) + ["0"] * (n - len(tau_raw))


def _parameters(source, params_raw) -> dict:
    if not isinstance(params_raw, dict):
        raise DescriptionError(source, "parameters", "must be a table of name = number")
    parameters = {}
    for key, value in params_raw.items():
        where = f"parameters.{key}"
        if not _PARAMETER.match(key):
            raise DescriptionError(source, where, "a parameter name must be a letter, then letters, digits or _ "
                                                  "(at most 64 characters)")
        if key in RESERVED_NAMES or re.fullmatch(r"x\d+(_0)?", key):
            raise DescriptionError(source, where, f"{key!r} is reserved (a state, time, function, constant or "
                                                  f"hysteresis parameter); choose another name")
        parameters[key] = _finite(source, where, value)
    return parameters


def _expressions(source, key, raw, allowed_for) -> list:
    """Each expression of ``raw`` parsed with the names ``allowed_for(i)``."""
    out = []
    for i, text in enumerate(raw):
        try:
            out.append(parse_expression(text, allowed_for(i)))
        except ExpressionError as exc:
            raise DescriptionError(source, f"{key}[{i}] ({key}_{i + 1})", str(exc)) from None
    return out


def _strict_feedback(source, f: list, states: set) -> None:
    """f_i may depend on x1..x_i only (eq. 1); f_n on every state."""
    for i, expr in enumerate(f[:-1]):
        beyond = sorted((expr.names & states) - {f"x{j}" for j in range(1, i + 2)}, key=lambda s: int(s[1:]))
        if beyond:
            raise DescriptionError(source, f"f[{i}] (f_{i + 1})",
                                   f"uses {', '.join(beyond)}: f_{i + 1} may depend on x1..x{i + 1} only "
                                   f"(strict-feedback form, eq. 1)")


def _hysteresis(source, hyst_raw) -> dict:
    """The ``[hysteresis]`` table over the defaults, checked as :class:`HysteresisParameters` checks it."""
    if not isinstance(hyst_raw, dict):
        raise DescriptionError(source, "hysteresis", "must be a table")
    _known(source, "hysteresis", hyst_raw, HYSTERESIS_KEYS)
    defaults = HysteresisParameters()
    hysteresis = {"hbar": defaults.hbar, "iota": defaults.iota, "Lambda": defaults.Lambda, "aleph0": 0.0}
    for key, value in hyst_raw.items():
        hysteresis[key] = _finite(source, f"hysteresis.{key}", value)
    try:
        HysteresisParameters(hysteresis["hbar"], hysteresis["iota"], hysteresis["Lambda"])
    except ValueError as exc:
        raise DescriptionError(source, "hysteresis", str(exc)) from None
    return hysteresis


def _attach_code(source, desc: PlantDescription, f, tau, parameters: list) -> None:
    """The generated right-hand side and RK4 step, compiled once here (too deep an expression fails now)."""
    try:
        source_code = rhs_source(f, tau, parameters)
        advance_code = advance_source(f, tau, parameters)
        compile(source_code, "<plant description>", "exec")
        compile(advance_code, "<plant description>", "exec")
    except (SyntaxError, RecursionError, MemoryError):
        raise DescriptionError(source, "f", "the expressions are too deeply nested to compile") from None
    object.__setattr__(desc, "_source", source_code)
    object.__setattr__(desc, "_advance_source", advance_code)


def load_description(path) -> PlantDescription:
    """Read and check a description file (at most :data:`MAX_FILE_BYTES`, UTF-8, TOML).

    Raises
    ------
    DescriptionError
    """
    path = Path(path)
    source = str(path)
    try:
        if not path.exists():
            raise DescriptionError(source, "", "no such file")
        if not path.is_file():
            raise DescriptionError(source, "", "is not a regular file")
        with open(path, "rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise DescriptionError(source, "", f"cannot read: {exc.strerror or exc}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise DescriptionError(source, "", f"is larger than {MAX_FILE_BYTES} bytes")
    try:
        text = raw.decode("utf-8-sig")
        data = tomllib.loads(text)
    except UnicodeDecodeError:
        raise DescriptionError(source, "", "is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise DescriptionError(source, "", f"not valid TOML: {exc}") from None
    except RecursionError:
        raise DescriptionError(source, "", "is nested too deeply") from None
    return parse_description(data, source)
