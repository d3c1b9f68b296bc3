"""Checking a system against its FMUs' model descriptions: connections, parameters, start values.

Every problem is a :class:`pptc.errors.ConfigurationError` naming the scenario key at fault
(``connections[2].to``, ``instances.plant.parameters.iota`` ...).
"""

from __future__ import annotations

from pathlib import Path

from ..errors import ConfigurationError
from ..names import hint as closest_hint
from .system import System, split_name

__all__ = ["validate_system", "fmi_value", "settable_before_initialization", "no_feedthrough", "declared_range",
           "range_problem", "study_value_problem"]


def _qualified(name: str, where: str):
    try:
        return split_name(name)
    except ConfigurationError as exc:
        raise exc.at(key=where)


def validate_system(system: System, descriptions: dict) -> list:
    """Check connections and start values against the model descriptions.

    Parameters
    ----------
    descriptions : dict
        instance name -> object with ``variables`` (name -> fmpy ModelVariable).

    Returns
    -------
    list of ((src_inst, src_var), (dst_inst, dst_var))

    Raises
    ------
    ConfigurationError
        Naming the item at fault in ``where`` (``connections[i].from`` ...).
    """
    pairs = _connections(system, descriptions)
    for spec in system.instances:
        _values(spec, descriptions)
    for i, name in enumerate(system.record):
        _lookup(descriptions, name, f"output.record[{i}]")
    return pairs


def _lookup(descriptions: dict, name: str, where: str):
    """(instance, variable, its description) of ``instance.variable``; a ConfigurationError at ``where``."""
    inst, var = _qualified(name, where)
    if inst not in descriptions:
        hint = closest_hint(inst, list(descriptions))
        raise ConfigurationError(f"unknown instance {inst!r} in {name!r}{hint}", key=where)
    try:
        return inst, var, descriptions[inst].variable(var)
    except ConfigurationError as exc:
        raise exc.at(key=where)


def _connections(system: System, descriptions: dict) -> list:
    """The connections as ((src_inst, src_var), (dst_inst, dst_var)): output to input, of one type,
    one source for each input."""
    pairs: list = []
    fed: dict = {}
    for i, c in enumerate(system.connections):
        si, sv, src = _lookup(descriptions, c.source, f"connections[{i}].from")
        di, dv, dst = _lookup(descriptions, c.target, f"connections[{i}].to")
        if src.causality != "output":
            raise ConfigurationError(f"{c.source} is not an output (causality {src.causality}); a connection "
                                     f"goes from an output to an input", key=f"connections[{i}].from")
        if dst.causality != "input":
            raise ConfigurationError(f"{c.target} is not an input (causality {dst.causality}); a connection "
                                     f"goes from an output to an input", key=f"connections[{i}].to")
        if src.type != dst.type:
            raise ConfigurationError(f"{c.source} ({src.type}) and {c.target} ({dst.type}) have different types",
                                     key=f"connections[{i}]")
        if src.type == "Enumeration" and _enum_name(src) != _enum_name(dst):
            raise ConfigurationError(f"{c.source} (Enumeration {_enum_name(src)}) and {c.target} (Enumeration "
                                     f"{_enum_name(dst)}) are enumerations of different types", key=f"connections[{i}]")
        if (di, dv) in fed:
            raise ConfigurationError(f"{c.target} has two sources: {fed[(di, dv)]} and {c.source}",
                                     key=f"connections[{i}].to")
        fed[(di, dv)] = c.source
        pairs.append(((si, sv), (di, dv)))
    return pairs


def _values(spec, descriptions: dict) -> None:
    """An instance's parameters and start values: each a variable of the right kind and type."""
    d = descriptions[spec.name]
    for table, values in (("parameters", spec.parameters), ("start", spec.start)):
        for name, value in values.items():
            where = f"instances.{spec.name}.{table}.{name}"
            v = d.variable(name) if name in d.variables else None
            if v is None and table == "parameters":
                raise ConfigurationError(_unknown_parameter(spec, d, name), key=where)
            if v is None:
                _lookup(descriptions, f"{spec.name}.{name}", where)
            elif table == "parameters" and v.causality != "parameter":
                raise ConfigurationError(f"{spec.name}.{name} is not a parameter (causality {v.causality})", key=where)
            elif table == "start" and v.causality == "parameter":
                raise ConfigurationError(f"{spec.name}.{name} is a parameter; set it under parameters", key=where)
            elif table == "start" and not settable_before_initialization(v):
                raise ConfigurationError(f"{spec.name}.{name} cannot be given a start value (causality "
                                         f"{v.causality}, variability {v.variability}, initial {v.initial}): "
                                         f"FMI 2.0 lets a master set inputs and variables with initial exact or "
                                         f"approx, not constant", key=where)
            _check_value_type(f"{spec.name}.{name}", v, value, where)


def _unknown_parameter(spec, desc, name) -> str:
    """'has no parameter' with the closest parameter (never an output) and where to list them."""
    params = [v.name for v in desc.md.modelVariables if v.causality == "parameter"]
    return (f"{Path(spec.fmu).name} has no parameter {name!r}{closest_hint(name, params)} (list them with: "
            f"pptc inspect {spec.fmu} --causality parameter)")


def settable_before_initialization(variable) -> bool:
    """What FMI 2.0 lets a master set before fmi2ExitInitializationMode: inputs, and variables that
    are not constant and have initial exact or approx (parameters among them)."""
    return variable.causality == "input" or (variable.variability != "constant"
                                             and variable.initial in ("exact", "approx"))


def _enum_name(variable) -> str | None:
    return getattr(variable.declaredType, "name", None)


def _enum_items(variable) -> dict:
    """Item name -> value of an Enumeration variable's declared type."""
    items = getattr(variable.declaredType, "items", None) or []
    return {item.name: int(item.value) for item in items}


def _check_value_type(name, variable, value, where):
    """A value that fits the variable's type: Real takes numbers, Integer integers, Boolean
    booleans, String strings, Enumeration an item's name or value."""
    kind = variable.type
    ok = {"Real": isinstance(value, (int, float)) and not isinstance(value, bool),
          "Integer": isinstance(value, int) and not isinstance(value, bool),
          "Boolean": isinstance(value, bool),
          "String": isinstance(value, str),
          "Enumeration": isinstance(value, (int, str)) and not isinstance(value, bool)}.get(kind)
    if ok is None:
        raise ConfigurationError(f"{name} is of type {kind}, which cannot be set", key=where)
    if not ok:
        raise ConfigurationError(f"{name} is {kind}; {value!r} ({type(value).__name__}) does not fit", key=where)
    if kind == "Integer" and not -2**31 <= value < 2**31:
        raise ConfigurationError(f"{name}: {value} does not fit a 32-bit Integer", key=where)
    problem = range_problem(variable, value)
    if problem is not None:
        raise ConfigurationError(f"{name}: {problem}", key=where)
    if kind == "String" and "\0" in value:
        raise ConfigurationError(f"{name}: a String cannot contain a NUL character", key=where)
    if kind == "Enumeration":
        items = _enum_items(variable)
        if (value not in items) if isinstance(value, str) else (items and value not in items.values()):
            listed = ", ".join(f"{k} = {v}" for k, v in items.items())
            raise ConfigurationError(f"{name} is an Enumeration of {_enum_name(variable)}; {value!r} is not one of "
                                     f"its items ({listed})", key=where)


def fmi_value(variable, value):
    """The value as the FMI call takes it (an Enumeration item's name becomes its value)."""
    if variable.type == "Enumeration" and isinstance(value, str):
        return _enum_items(variable)[value]
    return value


def no_feedthrough(spec, desc) -> frozenset:
    """The outputs of ``spec`` stated in the scenario to have no direct feedthrough."""
    outputs = [v.name for v in desc.md.modelVariables if v.causality == "output"]
    if spec.no_feedthrough is True:
        return frozenset(outputs)
    for i, name in enumerate(spec.no_feedthrough or ()):
        if name not in outputs:
            raise ConfigurationError(f"{name!r} is not an output of {Path(spec.fmu).name}{closest_hint(name, outputs)}",
                                     key=f"instances.{spec.name}.no_feedthrough[{i}]")
    return frozenset(spec.no_feedthrough or ())


def declared_range(variable) -> tuple[float | None, float | None]:
    """The ``min`` and ``max`` a Real or Integer variable declares in its modelDescription (or its
    declared type does), as numbers; None where it declares none."""
    out = []
    for attr in ("min", "max"):
        raw = getattr(variable, attr, None)
        if raw is None and variable.declaredType is not None:
            raw = getattr(variable.declaredType, attr, None)
        try:
            out.append(None if raw is None else float(raw))
        except (TypeError, ValueError):
            out.append(None)
    return out[0], out[1]


def range_problem(variable, value) -> str | None:
    """Why a number is outside the range ``variable`` declares (FMI's ``min`` and ``max``, both
    inclusive), or None. Not a number, or a variable of another type than Real or Integer: None."""
    if variable.type not in ("Real", "Integer") or isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    low, high = declared_range(variable)
    if low is not None and not value >= low:
        return f"{value!r} is below the minimum {low!r} its FMU declares{_strict(low)}"
    if high is not None and not value <= high:
        return f"{value!r} is above the maximum {high!r} its FMU declares"
    return None


def _strict(low: float) -> str:
    """The reading of a minimum that is the smallest positive double: the parameter must be > 0."""
    return " (it must be > 0)" if 0.0 < low <= 5e-324 else ""


def _study_values(study, nominal):
    """(parameter, key, value, drawn) of every value a study's points give a parameter, without
    drawing the points: ``[run.parameters]``, each grid value (times the nominal value on a relative
    axis), a Monte Carlo axis's bounds (``drawn``: its draws are reals). A relative factor <= 0
    comes as (parameter, key, None, problem)."""
    for parameter, value in study.parameters.items():
        yield parameter, f"run.parameters.{parameter}", value, False
    for block in study.blocks:
        for axis in block.axes:
            named = [p for p in axis.parameters if p != "step"]
            given = (list(enumerate(axis.values)) if block.kind == "sweep"
                     else [("low", axis.low), ("high", axis.high)])
            for index, factor in given:
                key = f"{axis.where}.values[{index}]" if block.kind == "sweep" else f"{axis.where}.{index}"
                if axis.relative and named and not factor >= 0:
                    yield named[0], key, None, f"relative factors must be >= 0 (factors of the nominal value), " \
                                               f"got {factor!r}"
                    continue
                for parameter in named:
                    yield (parameter, key, factor * nominal(parameter) if axis.relative else factor,
                           block.kind != "sweep")


def study_value_problem(study, variables, nominal) -> tuple[str, str] | None:
    """``(key, problem)`` of the first value a study would give a parameter that the parameter
    cannot take, or None: checked once, before any point runs.

    Refused: a relative factor < 0; a value that does not fit the parameter's type (an Integer
    parameter given 2.5, or drawn by a Monte Carlo, whose draws are reals); a value outside the
    ``min``/``max`` the FMU declares (:func:`range_problem`).

    Parameters
    ----------
    study : pptc.config.study.Study
    variables : callable
        ``variables(instance)`` -> name -> fmpy ModelVariable of that instance's FMU.
    nominal : callable
        ``nominal(parameter)`` -> the nominal value of a relative axis's parameter.
    """
    for parameter, key, value, drawn in _study_values(study, nominal):
        if isinstance(drawn, str):
            return key, f"{parameter}: {drawn}"
        inst, _, var = parameter.partition(".")
        v = variables(inst).get(var)
        if v is None:
            continue
        if v.type in ("Integer", "Enumeration") and (drawn or not _integral(value)):
            what = ("a Monte Carlo axis draws real numbers" if drawn else f"{value!r} is not an integer"
                    if not float(value).is_integer() else f"{value!r} is a real number, not an integer")
            return key, f"{parameter} is {v.type}: {what}"
        problem = range_problem(v, value)
        if problem is not None:
            return key, f"{parameter}: {problem}"
    return None


def _integral(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)
