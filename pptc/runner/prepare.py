"""A scenario made ready to run: its FMUs built (or found up to date) and checked against it."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from ..fmubuild import BUILTIN_NAMES, build_builtin, build_description, fmu_folder, unpatched_warning
from ..config.scenario import Scenario
from ..errors import BuildError, ConfigurationError
from ..master import CoSimulation, Connection, FmuLog, InstanceSpec, System
from ..master.modeldesc import load_model_description
from ..names import hint
from . import checks
from .rerun import changed_fmu_warnings

__all__ = ["PreparedRun", "prepare_run", "resolve_fmus", "REASON_OUTPUT"]

REASON_OUTPUT = ("error_message", "String")
"""Name and type of the output in which the project's FMUs say why they failed: the run's message
(summary.json) already holds its reason, so it is not recorded by default. The run side's own
statement of the convention: the FMU side's (``pptc.fmus.core.ERROR_MESSAGE``) ships inside the
FMUs, and the run imports nothing of it (``tests/test_fmu_contents.py`` checks that the two agree)."""


def resolve_fmus(scenario: Scenario, log=print) -> dict[str, Path]:
    """FMU file per instance; built-in FMUs and plant descriptions are built (or found up to date) in
    the FMU folder, FMUs named by name are looked up there (``NAME.fmu``; FMI 3.0: its ``fmi3/``).
    An FMU built from the sources as they are is used whatever pythonfmu built it: it carries its
    own binary, so a run needs none of the builder's (``same_tool=False``).

    Raises
    ------
    pptc.errors.ConfigurationError
        For a mistake in a plant description, or a name with no FMU in the folder (``where``
        names the instance's ``fmu`` key; the scenario file is named).
    """
    paths: dict[str, Path] = {}
    built: dict = {}
    unpatched: dict[int, list] = {2: [], 3: []}      # one warning for the binaries the builds ship unpatched
    for inst in scenario.instances:
        if inst.builtin:
            key = (inst.builtin, inst.fmi)
            if key not in built:
                built[key] = build_builtin(inst.builtin, inst.fmi, log, same_tool=False, unpatched=unpatched[inst.fmi])
            paths[inst.name] = built[key]
        elif inst.description is not None:
            try:
                paths[inst.name] = build_description(inst.description, log=log, fmi=inst.fmi, same_tool=False,
                                                     unpatched=unpatched[inst.fmi])
            except BuildError as exc:
                raise ConfigurationError(str(exc), key=f"instances.{inst.name}.fmu") from None
        elif inst.named is not None:
            paths[inst.name] = _named_fmu(scenario, inst)
        else:
            assert inst.fmu_path is not None        # neither built-in, nor a description, nor named: a file
            paths[inst.name] = inst.fmu_path
    for fmi, said in unpatched.items():
        if said:
            log(unpatched_warning(said, fmi))
    return paths


def _named_fmu(scenario: Scenario, inst) -> Path:
    """The FMU ``NAME.fmu`` of the FMU folder that ``fmu = "NAME"`` names (``pptc build --reference-table
    ... --name NAME`` put it there, or a description's build did)."""
    folder = fmu_folder(None, inst.fmi)
    path = folder / f"{inst.named}.fmu"
    if path.is_file():
        return path
    try:
        present = sorted(p.stem for p in folder.glob("*.fmu") if p.stem not in BUILTIN_NAMES)
    except OSError:
        present = []
    listed = f"; FMUs there: {', '.join(present)}" if present else ""
    raise ConfigurationError(f"{inst.fmu!r} is neither a built-in FMU nor an FMU in the FMU folder {folder} (no "
                             f"{path.name}){hint(inst.named, list(BUILTIN_NAMES) + present)}{listed}; built-in FMUs: "
                             f"{', '.join(BUILTIN_NAMES)}", scenario.source, f"instances.{inst.name}.fmu")


def _record_list(scenario: Scenario, paths: dict) -> tuple[list[str], dict]:
    """The recorded variables, and for each one not listed in ``output.record`` the scenario key
    that asked for it (``analysis[0].e1`` ...), for error messages. The default is every output but
    the project's FMUs' ``error_message`` (its reason is the run's message in summary.json)."""
    origin = {}
    if scenario.record is not None:
        record = list(scenario.record)
    else:
        record = []
        for inst in scenario.instances:
            md = load_model_description(paths[inst.name])
            record += [f"{inst.name}.{v.name}" for v in md.modelVariables
                       if v.causality == "output" and (v.name, v.type) != REASON_OUTPUT]
    for i, loop in enumerate(scenario.analysis):
        for key, value in loop.signals.items():
            names = value if isinstance(value, list) else [value]
            for j, name in enumerate(names):
                if name not in record:
                    origin[len(record)] = f"analysis[{i}].{key}" + (f"[{j}]" if isinstance(value, list) else "")
                    record.append(name)
    if not record:
        raise ConfigurationError("nothing to record: the instances have no outputs and output.record names no "
                                 "variable", key="output.record")
    return record, origin


@dataclass
class PreparedRun:
    """A scenario checked against its FMUs, ready to run (nothing written yet): ``warnings``, one
    line each, for summary.json and the start of the run; ``hint`` is added to the message of a
    violated run (:mod:`pptc.runner.checks`)."""

    scenario: Scenario
    paths: dict
    record: list
    sim: CoSimulation
    log: FmuLog
    warnings: list = field(default_factory=list)
    hint: str | None = None


def prepare_run(scenario: Scenario, log=print) -> PreparedRun:
    """Build missing built-in FMUs and validate the scenario against the model descriptions.

    Raises
    ------
    pptc.errors.ConfigurationError
        Naming the scenario file and the key at fault, or the ``--set`` option that set a
        parameter the FMU refuses (``--set controller.k_1=50: ...``, no file).
    """
    try:
        return _prepare(scenario, log)
    except ConfigurationError as exc:
        origin = scenario.set_from.get(exc.key) if exc.file is None else None
        if origin is not None:
            exc.key = origin
            raise
        raise exc.at(file=scenario.source)


ACTUATOR_LIMITS = ("v_min", "v_max", "v_rate_max")
"""The plant FMU parameters of its actuator limits (pptc.plant.limits)."""


def with_actuator(scenario: Scenario, paths: dict) -> Scenario:
    """The scenario with each analysis loop's actuator: where the instance of its ``aleph`` has an output
    ``v_applied`` (a plant with actuator limits) and the loop names none, ``v_applied`` is that output;
    ``limits`` are the instance's v_min, v_max, v_rate_max (its parameters, else their start values)."""
    loops = []
    for loop in scenario.analysis:
        aleph = loop.get("aleph")
        name = aleph.split(".", 1)[0] if isinstance(aleph, str) else None
        inst = next((i for i in scenario.instances if i.name == name), None)
        if inst is None:
            loops.append(loop)
            continue
        variables = {v.name: v for v in load_model_description(paths[inst.name]).modelVariables}
        signals = dict(loop.signals)
        if "v_applied" in variables and "v_applied" not in signals:
            signals["v_applied"] = f"{inst.name}.v_applied"
        limits = {}
        for key in ACTUATOR_LIMITS:
            value = inst.parameters.get(key, variables[key].start if key in variables else None)
            if isinstance(value, (int, float, str)) and not isinstance(value, bool):
                try:
                    limits[key] = float(value)
                except ValueError:
                    pass
        loops.append(replace(loop, signals=signals, limits=limits))
    return replace(scenario, analysis=tuple(loops))


def _prepare(scenario: Scenario, log) -> PreparedRun:
    paths = resolve_fmus(scenario, log)
    scenario = with_actuator(scenario, paths)
    record, origin = _record_list(scenario, paths)
    system = System(
        instances=tuple(InstanceSpec(i.name, paths[i.name], i.parameters, i.start, i.no_feedthrough)
                        for i in scenario.instances),
        connections=tuple(Connection(a, b) for a, b in scenario.connections),
        record=tuple(record),
    )
    fmu_log = FmuLog()
    try:
        sim = CoSimulation(system, scenario.order, fmu_log)
    except ConfigurationError as exc:
        where = exc.where or ""
        if where.startswith("output.record[") and where.endswith("]"):
            index = where[len("output.record["):-1]
            if index.isdigit() and int(index) in origin:
                exc.key = origin[int(index)]
        raise
    for inst in scenario.instances:     # pythonfmu3's unpatched FMI 3.0 FMUs start at t = 0 (pptc.fmubuild.start_time)
        problem = checks.start_time_problem(inst.name, paths[inst.name], sim.model_description(inst.name),
                                            scenario.start)
        if problem:
            raise ConfigurationError(problem, key="experiment.start")
    roles = checks.project_fmus(scenario, paths)
    checks.check_controller_orders(scenario, sim, roles)
    checks.check_unconnected_declared(scenario, sim)
    checks.check_step_work(scenario, sim, roles)
    warnings = checks.unconnected_warnings(scenario, sim, roles) + changed_fmu_warnings(scenario, paths)
    return PreparedRun(scenario, paths, record, sim, fmu_log, warnings, checks.prefilter_hint(scenario, sim, roles))
