"""The fixed-step co-simulation master: lifecycle and step loop.

Usage::

    with CoSimulation(system, order="gauss-seidel") as sim:
        sim.initialize(experiment)
        sim.run(experiment, observer)

``observer(k, t, values)`` is called at every communication point t_k after the
exchange (see :mod:`pptc.master.schedule` for what the values are in each
order); ``values[sim.slot("inst.var")]`` is the current value of a connected or
recorded variable. The observer may return True to stop the run.

Time is ``start + k * step`` from the integer step counter k. On any failure
the instances are still terminated and freed (except after a fatal status, when
FMI 2.0 forbids further calls) and their extracted folders removed, when the
``with`` block is left.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import ConfigurationError, FmuCallError
from .fmilog import FmuLog
from .instances import FmuInstance, instance_class
from .modeldesc import load_model_description
from .names import hint as closest_hint
from .schedule import Stage, make_plan
from .system import ORDERS, Experiment, System, split_name
from .termination import FmuTerminated

__all__ = ["CoSimulation", "validate_system", "fmi_value", "settable_before_initialization"]


def _qualified(name: str, where: str):
    try:
        return split_name(name)
    except ValueError as exc:
        raise ConfigurationError(str(exc), where) from None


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

    def lookup(name, where):
        inst, var = _qualified(name, where)
        if inst not in descriptions:
            hint = closest_hint(inst, list(descriptions))
            raise ConfigurationError(f"unknown instance {inst!r} in {name!r}{hint}", where)
        try:
            return inst, var, descriptions[inst].variable(var)
        except ConfigurationError as exc:
            raise ConfigurationError(str(exc), where) from None

    pairs, fed = [], {}
    for i, c in enumerate(system.connections):
        si, sv, src = lookup(c.source, f"connections[{i}].from")
        di, dv, dst = lookup(c.target, f"connections[{i}].to")
        if src.causality != "output":
            raise ConfigurationError(f"{c.source} is not an output (causality {src.causality}); a connection "
                                     f"goes from an output to an input", f"connections[{i}].from")
        if dst.causality != "input":
            raise ConfigurationError(f"{c.target} is not an input (causality {dst.causality}); a connection "
                                     f"goes from an output to an input", f"connections[{i}].to")
        if src.type != dst.type:
            raise ConfigurationError(f"{c.source} ({src.type}) and {c.target} ({dst.type}) have different types",
                                     f"connections[{i}]")
        if src.type == "Enumeration" and _enum_name(src) != _enum_name(dst):
            raise ConfigurationError(f"{c.source} (Enumeration {_enum_name(src)}) and {c.target} (Enumeration "
                                     f"{_enum_name(dst)}) are enumerations of different types", f"connections[{i}]")
        if (di, dv) in fed:
            raise ConfigurationError(f"{c.target} has two sources: {fed[(di, dv)]} and {c.source}",
                                     f"connections[{i}].to")
        fed[(di, dv)] = c.source
        pairs.append(((si, sv), (di, dv)))
    for spec in system.instances:
        d = descriptions[spec.name]
        for table, values in (("parameters", spec.parameters), ("start", spec.start)):
            for name, value in values.items():
                where = f"instances.{spec.name}.{table}.{name}"
                v = d.variable(name) if name in d.variables else None
                if v is None and table == "parameters":
                    raise ConfigurationError(_unknown_parameter(spec, d, name), where)
                if v is None:
                    lookup(f"{spec.name}.{name}", where)
                elif table == "parameters" and v.causality != "parameter":
                    raise ConfigurationError(f"{spec.name}.{name} is not a parameter (causality {v.causality})",
                                             where)
                elif table == "start" and v.causality == "parameter":
                    raise ConfigurationError(f"{spec.name}.{name} is a parameter; set it under parameters", where)
                elif table == "start" and not settable_before_initialization(v):
                    raise ConfigurationError(f"{spec.name}.{name} cannot be given a start value (causality "
                                             f"{v.causality}, variability {v.variability}, initial {v.initial}): "
                                             f"FMI 2.0 lets a master set inputs and variables with initial exact or "
                                             f"approx, not constant", where)
                _check_value_type(f"{spec.name}.{name}", v, value, where)
    for i, name in enumerate(system.record):
        lookup(name, f"output.record[{i}]")
    return pairs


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
        raise ConfigurationError(f"{name} is of type {kind}, which cannot be set", where)
    if not ok:
        raise ConfigurationError(f"{name} is {kind}; {value!r} ({type(value).__name__}) does not fit", where)
    if kind == "Integer" and not -2**31 <= value < 2**31:
        raise ConfigurationError(f"{name}: {value} does not fit a 32-bit Integer", where)
    if kind == "String" and "\0" in value:
        raise ConfigurationError(f"{name}: a String cannot contain a NUL character", where)
    if kind == "Enumeration":
        items = _enum_items(variable)
        if (value not in items) if isinstance(value, str) else (items and value not in items.values()):
            listed = ", ".join(f"{k} = {v}" for k, v in items.items())
            raise ConfigurationError(f"{name} is an Enumeration of {_enum_name(variable)}; {value!r} is not one of "
                                     f"its items ({listed})", where)


def fmi_value(variable, value):
    """The value as the FMI call takes it (an Enumeration item's name becomes its value)."""
    if variable.type == "Enumeration" and isinstance(value, str):
        return _enum_items(variable)[value]
    return value


def _no_feedthrough(spec, desc) -> frozenset:
    """The outputs of ``spec`` stated in the scenario to have no direct feedthrough."""
    outputs = [v.name for v in desc.md.modelVariables if v.causality == "output"]
    if spec.no_feedthrough is True:
        return frozenset(outputs)
    for i, name in enumerate(spec.no_feedthrough or ()):
        if name not in outputs:
            raise ConfigurationError(f"{name!r} is not an output of {Path(spec.fmu).name}{closest_hint(name, outputs)}",
                                     f"instances.{spec.name}.no_feedthrough[{i}]")
    return frozenset(spec.no_feedthrough or ())


def _fewer_reads(stages: list) -> list:
    """Gauss-Seidel stages with fewer calls: a read that feeds no input at this point (a recorded
    output, like the weight norms, read early only because it has no direct feedthrough) joins
    the instance's last read. Its value is the same there: the inputs written in between are
    ones it does not depend on (otherwise its stage would come after them)."""
    fed = {slot for st in stages if st.kind == "set" for slot in st.slots}
    last = {st.instance: i for i, st in enumerate(stages) if st.kind == "get"}
    out = [Stage(st.kind, st.instance, list(st.variables), list(st.slots)) for st in stages]
    for i, st in enumerate(out):
        if st.kind != "get" or last[st.instance] == i:
            continue
        moved = [j for j, slot in enumerate(st.slots) if slot not in fed]
        target = out[last[st.instance]]
        target.variables += [st.variables[j] for j in moved]
        target.slots += [st.slots[j] for j in moved]
        st.variables = [v for j, v in enumerate(st.variables) if j not in moved]
        st.slots = [s for j, s in enumerate(st.slots) if j not in moved]
    return [st for st in out if st.variables]


class _Description:
    """Model description of one instance, before it is instantiated."""

    def __init__(self, name: str, path: Path):
        self.name, self.path = name, path
        self.md = load_model_description(path)
        self.variables = {v.name: v for v in self.md.modelVariables}

    variable = FmuInstance.variable


class CoSimulation:
    """A set of FMU instances co-simulated with a fixed step (context manager)."""

    def __init__(self, system: System, order: str = "gauss-seidel", log: FmuLog | None = None) -> None:
        if order not in ORDERS:
            raise ConfigurationError(f"unknown order {order!r}; choose one of {', '.join(ORDERS)}", "order")
        self.system, self.order = system, order
        self.log = log or FmuLog()
        names = [s.name for s in system.instances]
        if len(set(names)) != len(names):
            raise ConfigurationError("two instances have the same name", "instances")
        descriptions = {}
        for spec in system.instances:
            if not Path(spec.fmu).is_file():
                raise ConfigurationError(f"FMU file {spec.fmu} does not exist", f"instances.{spec.name}.fmu")
            descriptions[spec.name] = _Description(spec.name, Path(spec.fmu))
            descriptions[spec.name].no_feedthrough = _no_feedthrough(spec, descriptions[spec.name])
        self.connections = validate_system(system, descriptions)
        record = [split_name(r) for r in system.record]
        self.plan = make_plan(descriptions, self.connections, record, order)
        self._init_plan = make_plan(descriptions, self.connections, record, "gauss-seidel") \
            if order == "gauss-seidel" else self.plan
        self._descriptions = descriptions
        self.instances: dict[str, FmuInstance] = {}
        self.values = [0.0] * self.plan.n_slots
        self.steps_done = 0
        self.termination: FmuTerminated | None = None
        self.initialized = False

    def model_description(self, instance: str):
        """The (fmpy) model description of ``instance``."""
        return self._descriptions[instance].md

    def slot(self, qualified: str) -> int:
        """Index in the observer's ``values`` of a connected or recorded variable."""
        return self.plan.slots[split_name(qualified)]

    def variable_type(self, qualified: str) -> str:
        """FMI type of a variable (``Real``, ``Integer``, ``Boolean``, ``String``, ``Enumeration``).

        In the observer's ``values`` Real is float, Integer, Boolean (0/1) and Enumeration are
        int, String is str."""
        inst, var = split_name(qualified)
        return self._descriptions[inst].variables[var].type

    # -- lifecycle ------------------------------------------------------------------------
    def __enter__(self):
        try:
            for spec in self.system.instances:
                md = self._descriptions[spec.name].md       # FMI 2.0 or 3.0 (instances.instance_class)
                self.instances[spec.name] = instance_class(md)(spec.name, Path(spec.fmu), self.log, md)
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def close(self) -> list[str]:
        """Terminate and free every instance, remove extracted folders; returns problems met."""
        problems = []
        for inst in self.instances.values():
            problems += inst.close()
        self.instances = {}
        return problems

    def _compile(self, plan, no_set=None):
        """The plan as a list of closures over prepared accessors (without writes to ``no_set``)."""
        ops, vals = [], self.values
        stages = _fewer_reads(plan.stages) if plan is self.plan and self.order == "gauss-seidel" else plan.stages
        for stage in stages:
            if stage.kind == "set" and stage.instance == no_set:
                continue
            inst = self.instances[stage.instance]
            accessors = inst.access(stage.kind, stage.variables)
            # accessors are per type, in first-seen order; split the slots the same way
            by_type: dict[str, list[int]] = {}
            for var, slot in zip(stage.variables, stage.slots):
                by_type.setdefault(inst.variables[var].type, []).append(slot)
            for acc, slots in zip(accessors, by_type.values()):
                ops.append(self._op(stage.kind, acc, slots, vals))
        return ops

    @staticmethod
    def _op(kind, acc, slots, vals):
        """The accessor's read into ``vals[slots]`` or write from them (a function of no arguments)."""
        return acc.reader(vals, slots) if kind == "get" else acc.writer(vals, slots)

    def initialize(self, experiment: Experiment) -> None:
        """setupExperiment, initialization mode with parameters, start values and one exchange."""
        experiment.validate()
        for spec in self.system.instances:
            inst = self.instances[spec.name]
            inst.setup(experiment.start, experiment.stop)
            values = {name: fmi_value(inst.variables[name], value)
                      for name, value in {**spec.parameters, **spec.start}.items()}
            # initial approx may only be set before initialization mode (FMI 2.0, state Instantiated)
            early = {n: v for n, v in values.items() if inst.variables[n].initial == "approx"}
            self._set_values(inst, early)
            inst.enter_initialization()
            self._set_values(inst, {n: v for n, v in values.items() if n not in early})
        try:
            for op in self._compile(self._init_plan):
                op()
        except FmuCallError as exc:
            raise exc.at_time(experiment.start) from None
        for inst in self.instances.values():
            inst.exit_initialization()
        self.initialized = True

    @staticmethod
    def _set_values(inst, values: dict) -> None:
        """Set parameters or start values; a refusal names the variables."""
        if not values:
            return
        try:
            inst.set_values(values)
        except FmuCallError as exc:
            raise exc.at_time(exc.time, f"{exc.function} ({', '.join(values)})") from None

    def run(self, experiment: Experiment, observer=None) -> int:
        """Step from start to stop; returns the number of steps done.

        An FMU that asks to end the simulation (fmi2DoStep returns fmi2Discard and
        fmi2GetBooleanStatus(fmi2Terminated) is true) ends the run normally: the other instances
        still complete that step, the outputs are read once more (no input is written to the
        FMU that stopped: FMI 2.0 allows it only reads then) and the observer gets a last call
        with ``t`` = that FMU's fmi2LastSuccessfulTime, as fmpy records it. ``termination``
        then holds the :class:`FmuTerminated`.

        Raises
        ------
        FmuCallError
            With the communication point of the failed call; ``steps_done`` says how far it got.
        """
        ops = self._compile(self.plan)
        insts = list(self.instances.values())
        t0, h, n = experiment.start, experiment.step, experiment.steps
        steps = [inst.stepper(h) for inst in insts]
        vals = self.values
        self.steps_done = 0
        self.termination = None
        for inst in insts:
            inst.mark_log()
        t, k = t0, 0
        try:
            for k in range(n + 1):
                t = t0 + k * h
                for op in ops:
                    op()
                if observer is not None and observer(k, t, vals):
                    break
                if k == n:
                    break
                for step in steps:
                    step(t)
                self.steps_done = k + 1
        except FmuTerminated as stop:
            self._terminated(stop, insts, k, t, h, observer)
        except FmuCallError as exc:
            raise exc.at_time(t) from None
        return self.steps_done

    def _terminated(self, stop: FmuTerminated, insts, k, t, h, observer) -> None:
        """The rest of the step in which ``stop.instance`` asked to terminate, and the last row."""
        try:
            after = [inst.name for inst in insts].index(stop.instance) + 1
            for inst in insts[after:]:
                inst.do_step(t, h)
            self.steps_done = k + 1
            self.termination = stop
            for op in self._compile(self.plan, no_set=stop.instance):
                op()
        except FmuCallError as exc:
            raise exc.at_time(t) from None
        if observer is not None:
            observer(k + 1, stop.last_successful_time, self.values)

    def get(self, qualified: str):
        """Read one variable now (e.g. after a failure); None if the instance cannot be called."""
        inst_name, var = split_name(qualified)
        inst = self.instances.get(inst_name)
        if inst is None or inst.fatal:
            return None
        (acc,) = inst.access("get", [var])
        return acc.get()[0]
