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
the instances are still terminated and freed (only freed after an error status,
neither after a fatal one, as FMI 2.0 allows) and their extracted folders removed, when the
``with`` block is left.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import ConfigurationError, FmuCallError
from .calls import call_code
from .fmilog import FmuLog
from .instances import FmuInstance, instance_class
from .modeldesc import load_model_description
from .schedule import Plan, fewer_reads, make_plan
from .system import ORDERS, Experiment, System, split_name
from .termination import FmuTerminated
from .validation import fmi_value, no_feedthrough, validate_system

__all__ = ["CoSimulation"]


class _Description:
    """Model description of one instance, before it is instantiated."""

    no_feedthrough: frozenset       # set by CoSimulation (pptc.master.validation.no_feedthrough)

    def __init__(self, name: str, path: Path):
        self.name, self.path = name, path
        self.md = load_model_description(path)
        self.variables = {v.name: v for v in self.md.modelVariables}

    variable = FmuInstance.variable


class CoSimulation:
    """A set of FMU instances co-simulated with a fixed step (context manager)."""

    def __init__(self, system: System, order: str = "gauss-seidel", log: FmuLog | None = None) -> None:
        if order not in ORDERS:
            raise ConfigurationError(f"unknown order {order!r}; choose one of {', '.join(ORDERS)}", key="order")
        self.system, self.order = system, order
        self.log = log or FmuLog()
        names = [s.name for s in system.instances]
        if len(set(names)) != len(names):
            raise ConfigurationError("two instances have the same name", key="instances")
        descriptions = {}
        for spec in system.instances:
            if not Path(spec.fmu).is_file():
                raise ConfigurationError(f"FMU file {spec.fmu} does not exist", key=f"instances.{spec.name}.fmu")
            descriptions[spec.name] = _Description(spec.name, Path(spec.fmu))
            descriptions[spec.name].no_feedthrough = no_feedthrough(spec, descriptions[spec.name])
        self.connections = validate_system(system, descriptions)
        record = [split_name(r) for r in system.record]
        self.plan = make_plan(descriptions, self.connections, record, order)
        self._init_plan = make_plan(descriptions, self.connections, record, "gauss-seidel") \
            if order == "gauss-seidel" else self.plan
        self._descriptions = descriptions
        self.instances: dict[str, FmuInstance] = {}
        self.values = [0.0] * self.plan.n_slots
        self.trace = [0, 0]
        """The call trace (:mod:`pptc.master.calls`): the code of the FMU call being made, and k. Any
        writable sequence of two integers (a memoryview of shared memory, to read it from outside)."""
        self.steps_done = 0
        self.termination: FmuTerminated | None = None
        self.values_after_failure: list | None = None     # set by run() when a call fails (_read_again)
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
            for index, spec in enumerate(self.system.instances):
                md = self._descriptions[spec.name].md       # FMI 2.0 or 3.0 (instances.instance_class)
                self.instances[spec.name] = instance_class(md)(spec.name, Path(spec.fmu), self.log, md,
                                                               trace=self.trace, index=index)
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

    def _compile(self, plan, no_set=None, into=None):
        """The plan as a list of ``(code, op)``: closures over prepared accessors (without writes to
        ``no_set``) and their call codes (:mod:`pptc.master.calls`); with ``into`` (a list like
        :attr:`values`), only the reads, into that list."""
        ops, vals = [], self.values if into is None else into
        position = {spec.name: i for i, spec in enumerate(self.system.instances)}
        stages = fewer_reads(plan.stages) if plan is self.plan and self.order == "gauss-seidel" else plan.stages
        for stage in stages:
            if stage.kind == "set" and (stage.instance == no_set or into is not None):
                continue
            inst = self.instances[stage.instance]
            accessors = inst.access(stage.kind, stage.variables)
            # accessors are per type, in first-seen order; split the slots the same way
            by_type: dict[str, list[int]] = {}
            for var, slot in zip(stage.variables, stage.slots):
                by_type.setdefault(inst.variables[var].type, []).append(slot)
            for acc, slots in zip(accessors, by_type.values()):
                ops.append((call_code(position[stage.instance], acc.name), self._op(stage.kind, acc, slots, vals)))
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
        trace = self.trace
        try:
            for code, op in self._compile(self._init_plan):
                trace[0] = code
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
        steps = [(call_code(inst.index, inst.DO_STEP), inst.stepper(h)) for inst in insts]
        vals, trace = self.values, self.trace
        self.steps_done = 0
        self.termination = None
        for inst in insts:
            inst.mark_log()
        t, k = t0, 0
        try:
            for k in range(n + 1):
                t = t0 + k * h
                trace[1] = k
                for code, op in ops:
                    trace[0] = code
                    op()
                trace[0] = 0
                if observer is not None and observer(k, t, vals):
                    break
                if k == n:
                    break
                for code, step in steps:
                    trace[0] = code
                    step(t)
                self.steps_done = k + 1
        except FmuTerminated as stop:
            self._terminated(stop, insts, k, t, h, observer)
        except FmuCallError as exc:
            self.values_after_failure = self._read_again()
            raise exc.at_time(t) from None
        return self.steps_done

    def _read_again(self) -> list:
        """Every output read once more after a failed call of the loop, into a copy of :attr:`values`.

        What the failing FMU reports about its failure (a status output, the offending sample) is
        then known in both orders: under Jacobi the outputs of t_k were read before the inputs of t_k
        were written, so a failure that those inputs cause in the step is not in :attr:`values`.
        FMI allows the get functions after a discard or an error status, not after a fatal one: an
        instance that is fatal, or whose read fails, keeps the values read before.
        """
        vals = list(self.values)
        live = {name: inst for name, inst in self.instances.items() if not inst.fatal}
        plan = Plan([s for s in self.plan.stages if s.instance in live], self.plan.slots, self.plan.n_slots)
        for code, op in self._compile(plan, into=vals):
            self.trace[0] = code
            try:
                op()
            except FmuCallError:
                continue
        return vals

    def _terminated(self, stop: FmuTerminated, insts, k, t, h, observer) -> None:
        """The rest of the step in which ``stop.instance`` asked to terminate, and the last row."""
        try:
            after = [inst.name for inst in insts].index(stop.instance) + 1
            for inst in insts[after:]:
                inst.trace_call(inst.DO_STEP)
                inst.do_step(t, h)
            self.steps_done = k + 1
            self.termination = stop
            for code, op in self._compile(self.plan, no_set=stop.instance):
                self.trace[0] = code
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
