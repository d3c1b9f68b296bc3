"""Scenario files: TOML data describing a co-simulation, validated as written.

A scenario (see ``scenarios/example1.toml``)::

    name = "example1"                  # optional; the file name by default
    description = "..."                # optional

    [experiment]
    start = 0.0                        # s, default 0
    stop = 50.0                        # s
    step = 1e-3                        # communication step, s
    order = "gauss-seidel"             # or "jacobi"
    fmi = 2                            # optional: 3 runs the built-in FMUs and plant descriptions
                                       # as FMI 3.0 (pythonfmu3)

    [instances.plant]
    fmu = "PptcPlantExample1"          # a built-in FMU (built on demand), the name of an FMU in the
                                       # FMU folder ("MyProfile": MyProfile.fmu), or a path to an
                                       # .fmu, relative to this file; "fmi3/PptcPlantExample1": the
                                       # FMI 3.0 version, whatever experiment.fmi says
    parameters = { iota = 3.1635 }     # optional: values of causality-parameter variables
    start = {}                         # optional: start values of inputs and of variables with
                                       # initial exact or approx (FMI 2.0), e.g. initial states
    no_feedthrough = true              # optional: these outputs (true: all) do not depend directly on
                                       # the inputs, for an FMU that declares no dependencies
    unconnected = ["yr_in"]            # optional: inputs left unconnected on purpose (true: all); any
                                       # other input neither connected nor given a start value warns

    [instances.myplant]
    fmu = "plants/myplant.toml"        # a plant description, relative to this file (built on demand)

    [[connections]]
    from = "plant.x1"                  # instance.output
    to = "controller.x1"               # instance.input

    [output]
    record = ["plant.x1", ...]         # optional; all outputs of all instances by default
    decimation = 1                     # optional; record every n-th communication point

    [[analysis]]                       # optional: the loops the summary and the figures describe
    label = "MTN"
    e1 = "controller.e1"               # and yr, y, omega, band_lower, band_upper, bound_ratio,
    v = "controller.v"                 # v, aleph, status, states = [...], theta_norms = [...]

Unknown keys are errors. Every error is a :class:`ScenarioError` naming the
file, the key path and the problem, with the closest valid name where one
exists.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

from ..errors import ScenarioError
from ..master.xmltext import first_bad_string
from ..names import hint as _hint
from . import tomlfile

__all__ = ["Scenario", "Analysis", "InstanceEntry", "load_scenario", "parse_scenario", "stem_name", "ANALYSIS_KEYS",
           "FMI3_PREFIX"]

ANALYSIS_SCALARS = ("yr", "y", "e1", "omega", "band_lower", "band_upper", "bound_ratio", "v", "aleph", "status",
                    "v_applied")
ANALYSIS_LISTS = ("states", "theta_norms")
ANALYSIS_KEYS = ("label", "min_frequency_hz") + ANALYSIS_SCALARS + ANALYSIS_LISTS


@dataclass(frozen=True)
class Analysis:
    """Which recorded variables form one control loop, for metrics and figures."""

    label: str
    signals: dict                       # analysis key -> "instance.variable" (lists for states/theta_norms)
    min_frequency_hz: float = 0.5
    limits: dict = field(default_factory=dict)      # the actuator's v_min, v_max, v_rate_max (pptc.runner.prepare)

    def get(self, key: str):
        return self.signals.get(key)


@dataclass(frozen=True)
class InstanceEntry:
    """One instance: what its ``fmu`` names (one of ``builtin``, ``description``, ``fmu_path``,
    ``named``) and the values set before initialization."""

    name: str
    fmu: str                            # as written
    fmu_path: Path | None = None        # an FMU file, resolved
    builtin: str | None = None          # a built-in FMU's name (built on demand)
    parameters: dict = field(default_factory=dict)
    start: dict = field(default_factory=dict)
    description: Path | None = None     # a plant description file (built on demand)
    no_feedthrough: tuple | bool = ()   # outputs stated free of direct feedthrough (True: all)
    fmi: int = 2                        # the FMI version to build a built-in FMU or a description as
    named: str | None = None            # an FMU of the FMU folder, by name (found when the run is prepared)
    unconnected: tuple | bool = ()      # inputs declared unconnected on purpose (True: all)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario."""

    source: Path
    name: str
    description: str
    start: float
    stop: float
    step: float
    order: str
    instances: tuple[InstanceEntry, ...]
    connections: tuple[tuple[str, str], ...]
    record: tuple[str, ...] | None      # None: all outputs
    decimation: int
    analysis: tuple[Analysis, ...]
    fmi: int = 2                        # FMI version of the built-in FMUs and plant descriptions
    set_from: dict = field(default_factory=dict)
    """``instances.<i>.parameters.<p>`` -> the option that set it (``--set controller.k1=50``), so
    that a mistake in it is reported as that option's, not the file's."""

    def with_parameters(self, values: dict, label: str = "--set", texts=None) -> "Scenario":
        """A copy with ``{"instance.parameter": value}`` added to the instances' parameters.

        Unknown instances are refused here; unknown parameters when the FMUs are checked, both
        reported as the mistake of the option that set them: ``texts`` maps a name to the option
        as written (default ``f"{label} {name}={value}"``).
        """
        names = [i.name for i in self.instances]
        changed = {i.name: dict(i.parameters) for i in self.instances}
        set_from = dict(self.set_from)
        for qualified, value in values.items():
            origin = (texts or {}).get(qualified) or f"{label} {qualified}={value!r}"
            try:
                _qualified(label, qualified, qualified, names)
                if not isinstance(value, bool):
                    if not isinstance(value, (int, float)):
                        raise ScenarioError(f"must be a finite number or a boolean, got {value!r}", label, qualified)
                    tomlfile.number(label, qualified, value)
            except ScenarioError as exc:
                raise ScenarioError(exc.problem, None, origin) from None
            inst, _, var = qualified.partition(".")
            changed[inst][var] = value
            set_from[f"instances.{inst}.parameters.{var}"] = origin
        return replace(self, instances=tuple(replace(i, parameters=changed[i.name]) for i in self.instances),
                       set_from=set_from)

    def with_overrides(self, step=None, stop=None, order=None, label="command line", decimation=None,
                       decimation_key="--decimation") -> "Scenario":
        """A copy with command-line overrides, validated after they are applied."""
        changed = replace(self, step=self.step if step is None else step, stop=self.stop if stop is None else stop,
                          order=self.order if order is None else order,
                          decimation=self.decimation if decimation is None else
                          tomlfile.check_decimation(label, decimation_key, decimation))
        _check_experiment(label, changed.start, changed.stop, changed.step, changed.order,
                          {"step": "--step", "stop": "--stop", "order": "--order", "start": "experiment.start"})
        return changed


# -- validation helpers (shared with pptc.config.study: pptc.config.tomlfile) ----------------------------------
_table = tomlfile.table
_number = tomlfile.number
_string = tomlfile.string
_qualified = tomlfile.qualified
_check_experiment = tomlfile.check_experiment


def _is_table(source, where, value):
    return tomlfile.table(source, where, value)


#: an instance name: it heads CSV columns (instance.variable) and FMU log lines
_INSTANCE = re.compile(r"[A-Za-z_][A-Za-z0-9_-]*\Z")


def _values(source, where, value):
    """Parameter or start values: numbers (Real, Integer, Enumeration values), booleans, strings
    (String, Enumeration item names); whether each fits its variable is checked against the FMU."""
    _is_table(source, where, value)
    out = {}
    for key, v in value.items():
        if isinstance(v, (bool, int, float, str)):
            if isinstance(v, float) and not math.isfinite(v):
                raise ScenarioError(f"must be finite, got {v}", source, f"{where}.{key}")
            if isinstance(v, int) and not isinstance(v, bool) and not -2**63 <= v < 2**63:
                raise ScenarioError("an integer this large fits no FMI variable", source, f"{where}.{key}")
            if isinstance(v, str) and len(v) > 65536:
                raise ScenarioError("a string longer than 65536 characters", source, f"{where}.{key}")
            out[key] = v
        else:
            raise ScenarioError(f"must be a number, a boolean or a string, got {v!r}", source, f"{where}.{key}")
    return out


def _names_or_all(source, where, value, what="output"):
    """``no_feedthrough`` and ``unconnected``: true, false, or an array of variable names."""
    if value is True or value is False:
        return bool(value)
    if not isinstance(value, (list, tuple)):
        raise ScenarioError(f"must be true, false or an array of {what} names, got {value!r}", source, where)
    names = tuple(_string(source, f"{where}[{i}]", v) for i, v in enumerate(value))
    twice = next((n for i, n in enumerate(names) if n in names[:i]), None)
    if twice is not None:
        raise ScenarioError(f"{twice!r} is listed twice", source, where)
    return names


# -- loading ---------------------------------------------------------------------------------
def load_scenario(path, builtin_fmus=()) -> Scenario:
    """Read and validate a scenario file.

    Parameters
    ----------
    path : path-like
    builtin_fmus : iterable of str
        Names accepted as built-in FMUs (:data:`pptc.fmubuild.BUILTIN_NAMES`).

    Raises
    ------
    pptc.errors.ScenarioError
    """
    path = Path(path)
    data = tomlfile.read_toml(path)
    return parse_scenario(data, path, builtin_fmus)


def stem_name(path: Path) -> str:
    """The default name, from the file name: characters that are not plain mapped to ``_``."""
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", path.stem)[:100].lstrip(".-") or "scenario"


def _check_file(source, where, what, path: Path) -> None:
    """A path named in a scenario must be a regular file."""
    try:
        is_dir, exists = path.is_dir(), path.exists()
    except OSError as exc:
        raise ScenarioError(f"{what} {path}: {exc.strerror or exc}", source, where) from None
    if is_dir:
        raise ScenarioError(f"{what} {path} is a directory, not a file", source, where)
    if not exists:
        raise ScenarioError(f"{what} {path} does not exist", source, where)
    if not path.is_file():
        raise ScenarioError(f"{what} {path} is not a regular file", source, where)


def parse_scenario(data: dict, path: Path, builtin_fmus=()) -> Scenario:
    """Validate scenario data already read from ``path``."""
    source = str(path)
    _table(source, "", data, ("name", "description", "experiment", "instances", "connections", "output", "analysis"),
           required=("experiment", "instances"))
    bad = first_bad_string(data)        # any key or string may reach a modelDescription, an SSD or an SSV
    if bad is not None:
        raise ScenarioError(bad[1], source, bad[0])
    name = tomlfile.plain_name(source, "name", data["name"]) if "name" in data else stem_name(path)
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError("must be a string", source, "description")
    start, stop, step, order, fmi = _experiment(source, data["experiment"])
    instances = _instances(source, path, data["instances"], tuple(builtin_fmus), fmi)
    names = [i.name for i in instances]
    connections = _connections(source, data.get("connections", []), names)
    record, decimation = _output(source, data.get("output", {}), names)
    analysis = _analysis_loops(source, data.get("analysis", []), names, name)
    if record == () and not any(a.signals for a in analysis):
        raise ScenarioError("is empty and no analysis loop names a signal: the run would record nothing; list "
                            "instance.variable names, or leave record out to record every output", source,
                            "output.record")
    return Scenario(path, name, description, start, stop, step, order, instances, connections, record, decimation,
                    analysis, fmi)


def _experiment(source, value) -> tuple:
    """``[experiment]``: (start, stop, step, order, fmi)."""
    exp = _table(source, "experiment", value, ("start", "stop", "step", "order", "fmi"), ("stop", "step"))
    start = _number(source, "experiment.start", exp.get("start", 0.0))
    stop = _number(source, "experiment.stop", exp["stop"])
    step = _number(source, "experiment.step", exp["step"])
    order = exp.get("order", "gauss-seidel")
    _check_experiment(source, start, stop, step, order,
                      {k: f"experiment.{k}" for k in ("start", "stop", "step", "order")})
    fmi = exp.get("fmi", 2)
    if isinstance(fmi, bool) or fmi not in (2, 3):
        raise ScenarioError(f"must be 2 or 3 (the FMI version of the built-in FMUs), "
                            f"got {fmi!r}", source, "experiment.fmi")
    return start, stop, step, order, fmi


FMI3_PREFIX = "fmi3/"
"""``fmu = "fmi3/<built-in name>"``: the FMI 3.0 version of that built-in FMU, whatever ``experiment.fmi`` says."""


#: a name that may be an FMU of the FMU folder (``NAME.fmu`` there): no path, no suffix
_FMU_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_+-]*\Z")


def _fmu_entry(source, where, path: Path, fmu: str, builtin_fmus: tuple, fmi: int) -> dict:
    """What an instance's ``fmu`` names: a built-in FMU, a plant description, an FMU file, or an
    FMU of the FMU folder by name (whether it is there is checked when the run is prepared:
    :func:`pptc.runner.resolve_fmus`)."""
    if fmu in builtin_fmus:
        return {"builtin": fmu, "fmi": fmi}
    bare = fmu[len(FMI3_PREFIX):] if fmu.startswith(FMI3_PREFIX) else None
    if bare in builtin_fmus:
        return {"builtin": bare, "fmi": 3}
    if bare is not None and _FMU_NAME.match(bare):
        return {"named": bare, "fmi": 3}
    if _FMU_NAME.match(fmu):
        return {"named": fmu, "fmi": fmi}
    if fmu.endswith(".toml"):
        description = (path.parent / fmu).resolve()
        _check_file(source, where, "plant description", description)
        return {"description": description, "fmi": fmi}
    if fmu.endswith(".fmu") or "/" in fmu or "\\" in fmu:
        fmu_path = (path.parent / fmu).resolve()
        _check_file(source, where, "FMU file", fmu_path)
        return {"fmu_path": fmu_path}
    hint = _hint(fmu, builtin_fmus, f"; built-in FMUs: {', '.join(builtin_fmus)}")
    raise ScenarioError(f"{fmu!r} is neither a built-in FMU, the name of an FMU in the FMU folder "
                        f"(letters, digits, _ + -) nor a path to an .fmu file{hint}", source, where)


def _instances(source, path: Path, value, builtin_fmus: tuple, fmi: int) -> tuple:
    insts = _is_table(source, "instances", value)
    if not insts:
        raise ScenarioError("needs at least one instance", source, "instances")
    instances = []
    for iname, spec in insts.items():
        where = f"instances.{iname}"
        if "." in iname:
            raise ScenarioError("an instance name cannot contain '.'", source, where)
        if not _INSTANCE.match(iname) or len(iname) > 100:
            raise ScenarioError(f"{tomlfile.short(iname)} is not a valid instance name: a letter or "
                                f"_, then letters, digits, _ or - (at most 100; it heads CSV columns)", source, where)
        _table(source, where, spec, ("fmu", "parameters", "start", "no_feedthrough", "unconnected"), ("fmu",))
        fmu = _string(source, f"{where}.fmu", spec["fmu"])
        instances.append(InstanceEntry(
            iname, fmu, parameters=_values(source, f"{where}.parameters", spec.get("parameters", {})),
            start=_values(source, f"{where}.start", spec.get("start", {})),
            no_feedthrough=_names_or_all(source, f"{where}.no_feedthrough", spec.get("no_feedthrough", ())),
            unconnected=_names_or_all(source, f"{where}.unconnected", spec.get("unconnected", ()), "input"),
            **_fmu_entry(source, f"{where}.fmu", path, fmu, builtin_fmus, fmi)))
    return tuple(instances)


def _connections(source, conns, names) -> tuple:
    if not isinstance(conns, list):
        raise ScenarioError("must be an array of tables {from, to}", source, "connections")
    connections = []
    for i, c in enumerate(conns):
        where = f"connections[{i}]"
        _table(source, where, c, ("from", "to"), ("from", "to"))
        connections.append((_qualified(source, f"{where}.from", c["from"], names),
                            _qualified(source, f"{where}.to", c["to"], names)))
    return tuple(connections)


def _output(source, value, names) -> tuple:
    """``[output]``: (record or None, decimation)."""
    out = _table(source, "output", value, ("record", "decimation"))
    record = out.get("record")
    if record is not None:
        if not isinstance(record, list):
            raise ScenarioError("must be an array of instance.variable names", source, "output.record")
        record = tuple(_qualified(source, f"output.record[{i}]", r, names) for i, r in enumerate(record))
        if len(set(record)) != len(record):
            dup = next(r for r in record if record.count(r) > 1)
            raise ScenarioError(f"{dup!r} is listed twice", source, "output.record")
    return record, tomlfile.check_decimation(source, "output.decimation", out.get("decimation", 1))


def _analysis_loops(source, an, names, default_label) -> tuple:
    if isinstance(an, dict):
        an = [an]
    if not isinstance(an, list):
        raise ScenarioError("must be an array of tables", source, "analysis")
    analysis = []
    for i, a in enumerate(an):
        where = f"analysis[{i}]"
        _table(source, where, a, ANALYSIS_KEYS)
        signals = {}
        for key in ANALYSIS_SCALARS:
            if key in a:
                signals[key] = _qualified(source, f"{where}.{key}", a[key], names)
        for key in ANALYSIS_LISTS:
            if key in a:
                if not isinstance(a[key], list):
                    raise ScenarioError("must be an array of instance.variable names", source, f"{where}.{key}")
                signals[key] = [_qualified(source, f"{where}.{key}[{j}]", s, names) for j, s in enumerate(a[key])]
        fmin = _number(source, f"{where}.min_frequency_hz", a.get("min_frequency_hz", 0.5))
        if fmin < 0:
            raise ScenarioError("must be >= 0", source, f"{where}.min_frequency_hz")
        label = _string(source, f"{where}.label", a.get("label", f"loop{i + 1}" if len(an) > 1 else default_label))
        analysis.append(Analysis(label, signals, fmin))
    labels = [a.label for a in analysis]
    if len(set(labels)) != len(labels):
        raise ScenarioError("two analysis entries have the same label", source, "analysis")
    return tuple(analysis)
