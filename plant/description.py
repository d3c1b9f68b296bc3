"""Plant description files: a strict-feedback plant (eq. 1) with its hysteresis (eq. 2), as TOML data.

The format (every key but ``f`` optional)::

    name = "MyPlant4"                       # model identifier and FMU file name
    description = "..."
    f = ["0", "0.1*sin(x2)", "-a*x3", "0.5*cos(x1) - x4"]     # f_1..f_n; n = len(f)
    g = ["1", "1 + 0.5*cos(x1)", "1", "2 + sin(x2)"]          # input gains g_1..g_n, default "1"
    tau = ["0", "0", "0", "0.1*sin(t)"]     # disturbances tau_i(t), default "0"
    x0 = [0, 0, 0, 0]                       # initial state, default zeros
    max_substep = 2.5e-4                    # longest RK4 substep inside a step, s (default 1e-3)
    v_min = -10.0                           # actuator limits on v (each optional; none by default)
    v_max = 10.0
    v_rate_max = 200.0                      # per second
    [parameters]                            # named constants, each a tunable FMU parameter
    a = 1.5
    [units]                                 # optional unit strings of x1..xn, v, aleph, y, parameters
    x1 = "rad"
    [hysteresis]                            # eq. 2; defaults hbar 1, iota 3.1635, Lambda 0.345
    hbar = 1.0
    iota = 3.1635
    Lambda = 0.345
    aleph0 = 0.0

The plant is x_i' = f_i + g_i x_{i+1} + tau_i (i < n), x_n' = f_n + g_n aleph + tau_n,
y = x1, with aleph the hysteresis output for the applied command (v after the actuator limits,
:mod:`pptc.plant.limits`). f_i and g_i may use x1..x_i for i < n (the strict-feedback form; f_n
and g_n may use every state) and the parameters, g_i also ``t``; tau_i may use ``t`` and the
parameters (:mod:`pptc.plant.rows`). Every mistake is a :class:`DescriptionError` naming the
file, the key (with its index) and the offending name with the closest valid one. The
expressions' whitelist is in :mod:`pptc.plant.expressions`, the units' rules in
:mod:`pptc.plant.units`.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from .codeform import scalar_source
from .codegen import advance_form, gains_source, make_rhs, rhs_source
from .expressions import FUNCTIONS, CONSTANTS
from .fields import DescriptionError, finite, known
from .hysteresis import HysteresisParameters
from .limits import LIMIT_KEYS, check_limits
from .rows import MAX_ORDER, check_start_gains, expressions, is_unit_gain, right_hand_sides, strict_feedback
from .units import check_units, variable_units

__all__ = ["DescriptionError", "PlantDescription", "load_description", "parse_description",
           "RESERVED_NAMES", "MAX_ORDER", "MAX_FILE_BYTES"]

MAX_FILE_BYTES = 1 << 20
"""Largest description file read, in bytes."""

DEFAULT_MAX_SUBSTEP = 1e-3
"""RK4 substep when the description gives none: one substep per 1 ms communication step."""

KEYS = ("name", "description", "f", "g", "tau", "x0", "max_substep", *LIMIT_KEYS, "parameters", "units", "hysteresis")
HYSTERESIS_KEYS = ("hbar", "iota", "Lambda", "aleph0")
_IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,63}\Z")
_PARAMETER = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,63}\Z")

RESERVED_NAMES = frozenset({"t", "time", "aleph", "v", "y", "max_substep", *HYSTERESIS_KEYS, "v0", *LIMIT_KEYS, "v_applied",
                            *FUNCTIONS, *CONSTANTS})
"""Names a ``[parameters]`` entry cannot take (besides ``x<i>`` and ``x<i>_0``): they are
variables, functions or FMU parameters of their own (``time``: the FMI 3.0 FMU's independent
variable)."""


@dataclass(frozen=True)
class PlantDescription:
    """A checked plant description.

    Attributes
    ----------
    name : str
        Model identifier (an identifier of at most 64 characters).
    f, tau, g : tuple of str
        The expressions as written (``tau`` padded with ``"0"``, ``g`` with ``"1"``).
    x0 : tuple of float
    max_substep : float
    parameters : dict
        Name -> default value, in file order.
    hysteresis : dict
        hbar, iota, Lambda, aleph0.
    limits : dict
        The actuator limits given (some of ``v_min``, ``v_max``, ``v_rate_max``), in that order.
    units : dict
        The ``[units]`` table as given (:mod:`pptc.plant.units`; empty without one);
        :meth:`variable_units` gives every FMU variable's.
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
    g: tuple[str, ...] = ()
    limits: dict = field(default_factory=dict)
    units: dict = field(default_factory=dict)

    @property
    def order(self) -> int:
        return len(self.f)

    @property
    def title(self) -> str:
        return self.description or f"strict-feedback plant {self.name}, order {self.order}"

    @property
    def has_gains(self) -> bool:
        """True if some input gain g_i is not the number 1 (the plant is then checked for controllability
        at run time, :mod:`pptc.plant.gains`)."""
        return self._gains_source is not None      # type: ignore[attr-defined]  # set by _attach_code

    def to_data(self) -> dict:
        """The description as TOML/JSON-ready data (what :func:`parse_description` reads). The keys of
        gains, limits and units only when given, so a description without them has today's data."""
        data = {"name": self.name, "description": self.description, "f": list(self.f), "tau": list(self.tau),
                "x0": list(self.x0), "max_substep": self.max_substep, "parameters": dict(self.parameters),
                "hysteresis": dict(self.hysteresis)}
        if self.has_gains:
            data["g"] = list(self.g)
        data.update(self.limits)
        if self.units:
            data["units"] = dict(self.units)
        return data

    def variable_units(self) -> dict:
        """Unit of each plant FMU variable that has one from ``[units]`` (:func:`pptc.plant.units.variable_units`)."""
        return variable_units(self.units, self.order)

    def rhs_source(self) -> str:
        """Python source of the generated right-hand side (see :mod:`pptc.plant.codegen`)."""
        return self._source      # type: ignore[attr-defined]  # set by _attach_code

    def make_rhs(self, parameter_values: dict | None = None):
        """``rhs(t, x, aleph)`` with the parameters bound (defaults, updated by ``parameter_values``)."""
        return make_rhs(self._source, self._values(parameter_values))      # type: ignore[attr-defined]  # set by _attach_code

    def make_advance(self, parameter_values: dict | None = None, gain_signs=None):
        """``advance(t0, x, aleph, h, substeps)``: RK4 over one step with the right-hand side written in
        (:func:`pptc.plant.codegen.advance_source`; bit-identical to :func:`pptc.plant.integrate.rk4_advance`).
        With input gains, ``gain_signs`` (n signs, those at the start) are required: each substep
        checks the gains against them."""
        values = self._values(parameter_values)
        if self.has_gains:
            if gain_signs is None or len(gain_signs) != self.order:
                raise ValueError(f"plant {self.name} has input gains: make_advance needs their {self.order} signs")
            values += [float(s) for s in gain_signs]
        return make_rhs(self._advance_source, values)      # type: ignore[attr-defined]  # set by _attach_code

    @property
    def step_form(self):
        """The RK4 step as a :class:`~pptc.plant.codeform.Form` (:func:`pptc.plant.codegen.advance_form`):
        what the FMU's step is printed from, and what the batch engine prints over points. With input
        gains, its constants are the parameters and then the gains' signs at the start."""
        return self._advance_form      # type: ignore[attr-defined]  # set by _attach_code

    def make_gains(self, parameter_values: dict | None = None):
        """``gains(t, x) -> [g_1, ..., g_n]`` with the parameters bound, or None without input gains."""
        if not self.has_gains:
            return None
        return make_rhs(self._gains_source, self._values(parameter_values))      # type: ignore[attr-defined]  # set by _attach_code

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
    known(source, "", data, KEYS)
    name = data.get("name", Path(source).stem if source != "<description>" else None)
    if not isinstance(name, str) or not _IDENTIFIER.match(name):
        raise DescriptionError(source, "name", f"must be an identifier (a letter, then letters, digits or _; at "
                                               f"most 64 characters), got {name!r}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise DescriptionError(source, "description", "must be a string")
    f_raw, tau_raw, g_raw = right_hand_sides(source, data)
    n = len(f_raw)
    parameters = _parameters(source, data.get("parameters", {}))
    f, tau, g = _rows(source, f_raw, tau_raw, g_raw, parameters)
    x0_raw = data.get("x0", [0.0] * n)
    if not isinstance(x0_raw, list) or len(x0_raw) != n:
        raise DescriptionError(source, "x0", f"must be an array of {n} numbers (one per state)")
    x0 = tuple(finite(source, f"x0[{i}]", v) for i, v in enumerate(x0_raw))
    max_substep = finite(source, "max_substep", data.get("max_substep", DEFAULT_MAX_SUBSTEP))
    if not max_substep > 0:
        raise DescriptionError(source, "max_substep", f"must be > 0, got {max_substep}")
    limits = _limits(source, data)
    units = check_units(source, data.get("units", {}), n, list(parameters))
    desc = PlantDescription(name, description, tuple(e.text for e in f), tuple(e.text for e in tau), x0,
                            max_substep, parameters, _hysteresis(source, data.get("hysteresis", {})), source,
                            tuple(e.text for e in g), limits, units)
    _attach_code(source, desc, f, tau, g, list(parameters))
    if desc.has_gains:
        check_start_gains(source, desc.make_gains(), 0.0, x0)
    return desc


def _rows(source, f_raw, tau_raw, g_raw, parameters) -> tuple[list, list, list]:
    """The checked f, tau and g expressions (:mod:`pptc.plant.rows`)."""
    states = {f"x{i}" for i in range(1, len(f_raw) + 1)}
    f = expressions(source, "f", f_raw, lambda i: states | set(parameters))
    strict_feedback(source, "f", f, states)
    g = expressions(source, "g", g_raw, lambda i: states | set(parameters) | {"t"})
    strict_feedback(source, "g", g, states)
    tau = expressions(source, "tau", tau_raw, lambda i: set(parameters) | {"t"})
    return f, tau, g


def _limits(source, data) -> dict:
    """The actuator limits given (:mod:`pptc.plant.limits`), checked as at initialization."""
    limits = {key: finite(source, key, data[key]) for key in LIMIT_KEYS if key in data}
    try:
        check_limits(limits)
    except ValueError as exc:
        key = next((k for k in reversed(LIMIT_KEYS) if f"actuator limit {k} " in str(exc)), "")
        raise DescriptionError(source, key, str(exc).removeprefix(f"actuator limit {key} ")) from None
    return limits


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
            raise DescriptionError(source, where, f"{key!r} is reserved (a state, time, function, constant, "
                                                  f"hysteresis parameter or actuator limit); choose another name")
        parameters[key] = finite(source, where, value)
    return parameters


def _hysteresis(source, hyst_raw) -> dict:
    """The ``[hysteresis]`` table over the defaults, checked as :class:`HysteresisParameters` checks it."""
    if not isinstance(hyst_raw, dict):
        raise DescriptionError(source, "hysteresis", "must be a table")
    known(source, "hysteresis", hyst_raw, HYSTERESIS_KEYS)
    defaults = HysteresisParameters()
    hysteresis = {"hbar": defaults.hbar, "iota": defaults.iota, "Lambda": defaults.Lambda, "aleph0": 0.0}
    for key, value in hyst_raw.items():
        hysteresis[key] = finite(source, f"hysteresis.{key}", value)
    try:
        HysteresisParameters(hysteresis["hbar"], hysteresis["iota"], hysteresis["Lambda"])
    except ValueError as exc:
        raise DescriptionError(source, "hysteresis", str(exc)) from None
    return hysteresis


def _attach_code(source, desc: PlantDescription, f, tau, g, parameters: list) -> None:
    """The generated right-hand side, RK4 step and (with input gains) gains, compiled once here (too deep
    an expression fails now). g_i all 1: the code of a plant without gains, to the character."""
    gains = None if all(is_unit_gain(e) for e in g) else g
    try:
        step = advance_form(f, tau, parameters, gains)
        codes = [rhs_source(f, tau, parameters, gains), scalar_source(step),
                 None if gains is None else gains_source(g, parameters)]
        for code in codes:
            if code is not None:
                compile(code, "<plant description>", "exec")
    except (SyntaxError, RecursionError, MemoryError):
        raise DescriptionError(source, "f", "the expressions are too deeply nested to compile") from None
    for attr, code in zip(("_source", "_advance_source", "_gains_source"), codes):
        object.__setattr__(desc, attr, code)
    object.__setattr__(desc, "_advance_form", step)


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
