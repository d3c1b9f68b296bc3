"""``pptc export-container``: the scenario's closed loop as one FMU, through fmpy's container FMU.

fmpy (``fmpy.container_fmu``) packs the component FMUs into ``resources/`` and adds its own
binary, which instantiates them and steps them with a fixed internal step. The container
exposes, as an FMI 2.0 co-simulation FMU:

- every output of every component as an output ``instance.variable``;
- every parameter the scenario sets as a parameter ``instance.parameter`` (start value = the
  scenario's value), mapped onto the component.

By default the components are the variants built with the scenario's values as their own
defaults (:mod:`pptc.export.archive_fmus`), so a component runs the scenario even where the
container's parameters do not reach it (extracted from the container and run alone).

The internal step is the scenario's communication step. After each step the container passes
the values along the connections in their order (x to the controller, then v to the plant), which
honours the controller's direct feedthrough: its result is that of ``pptc run`` (Gauss-Seidel),
to the bit (``tests/test_dropin.py``).

fmpy's container binary takes any communication step that is a whole multiple of its internal one,
the multiple free to change from one fmi2DoStep to the next (it makes that many internal steps), and
answers any other step with fmi2Error ("must be an even multiple of fixedStepSize"). The model
description says so as far as FMI 2.0 can: ``canHandleVariableCommunicationStepSize`` true (fmpy
writes nothing, i.e. false, and the Compliance Checker warns that the step cannot change), the
internal step as the DefaultExperiment's ``stepSize``.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from ..config.scenario import Scenario
from ..master.modeldesc import load_model_description
from .archive_fmus import archive_fmus
from .values import value_text

__all__ = ["export_container"]


def export_container(scenario: Scenario, paths: dict, target: Path, defaults: str = "scenario", warn=None) -> Path:
    """Write the container FMU; returns its path. ``defaults`` and ``warn``: which FMUs go inside,
    as for :func:`pptc.export.ssp.export_ssp` (:func:`pptc.export.archive_fmus.archive_fmus`)."""
    with archive_fmus(scenario, paths, defaults, warn) as fmus:
        return _write_container(scenario, fmus, Path(target), warn)


def _write_container(scenario: Scenario, paths: dict, target: Path, warn=None) -> Path:
    from fmpy.container_fmu.cli import create_container_fmu
    from fmpy.container_fmu.config import Component, Configuration, Connection
    from fmpy.model_description import CoSimulation, DefaultExperiment, ModelDescription, ModelVariable, Unknown

    components, variables = {}, {}
    for inst in scenario.instances:
        md = load_model_description(paths[inst.name])
        components[inst.name] = Component(name=inst.name, filename=Path(paths[inst.name]), modelDescription=md)
        variables[inst.name] = {v.name: v for v in md.modelVariables}
    container_vars = [ModelVariable(type="Real", variability="continuous", causality="independent", name="time")]
    mappings = {}
    for inst in scenario.instances:
        for name, value in inst.parameters.items():
            v = variables[inst.name][name]
            cv = ModelVariable(type=_container_type(v), variability="fixed", causality="parameter", initial="exact",
                               name=f"{inst.name}.{name}", start=value_text(v, value),
                               description=v.description)
            container_vars.append(cv)
            mappings[cv] = [(components[inst.name], v)]
    for inst in scenario.instances:
        for v in variables[inst.name].values():
            if v.causality == "output":
                cv = ModelVariable(type=_container_type(v), variability=v.variability, causality="output",
                                   initial="calculated", name=f"{inst.name}.{v.name}", description=v.description)
                container_vars.append(cv)
                mappings[cv] = [(components[inst.name], v)]
    connections = []
    for src, dst in scenario.connections:
        si, _, sv = src.partition(".")
        di, _, dv = dst.partition(".")
        connections.append(Connection(components[si], [variables[si][sv]], components[di], [variables[di][dv]]))
    md = ModelDescription(
        fmiVersion="2.0", modelName=f"{scenario.name}_container", instantiationToken="",
        description=f"{scenario.description or scenario.name} (container of {len(components)} FMUs)",
        defaultExperiment=DefaultExperiment(startTime=repr(scenario.start), stopTime=repr(scenario.stop),
                                            stepSize=repr(scenario.step)),
        coSimulation=CoSimulation(fixedInternalStepSize=scenario.step, canHandleVariableCommunicationStepSize=True),
        modelVariables=container_vars)
    outputs = [v for v in container_vars if v.causality == "output"]
    md.outputs = [Unknown(index=container_vars.index(v) + 1, variable=v) for v in outputs]
    md.initialUnknowns = [Unknown(index=container_vars.index(v) + 1, variable=v) for v in outputs]
    config = Configuration(parallelDoStep=False, modelDescription=md, components=list(components.values()),
                           connections=connections, variableMappings=mappings)
    work = Path(tempfile.mkdtemp(prefix="pptc_container_"))
    try:
        tmp = work / "container.fmu"
        (work / "unzipped").mkdir()            # fmpy removes and re-creates it
        create_container_fmu(config, work / "unzipped", tmp)
        _finish_archive(tmp, target.name, warn)
        shutil.move(str(tmp), target)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return target


def _finish_archive(fmu: Path, name: str, warn=None) -> None:
    """Three repairs of fmpy 0.3.32's container archive, rewritten in place.

    - It writes FMI 2 type names ("Real") for connections into container.json, which its container
      binary rejects (it expects "Float64", "Int32"): rewritten.
    - It zips the folder into an archive inside that same folder, so the archive holds a stray,
      truncated copy of itself (``Container.zip``, no central directory): left out.
    - Its binary answers fmi2SetDebugLogging with fmi2Error: made to answer fmi2OK
      (:mod:`pptc.export.container_logging`), the Linux x86-64 binary fmpy 0.3.32 ships; the others
      are left, which ``warn`` hears about (``name``: the container's file name).
    """
    import json
    import zipfile

    from ..fmubuild.unload_hook import rewrite_members
    from .container_logging import answer_debug_logging

    with zipfile.ZipFile(fmu) as z:
        binaries = {i.filename: z.read(i) for i in z.infolist() if i.filename.startswith("binaries/")
                    and not i.filename.endswith("/")}
    answered = answer_debug_logging(binaries, name, warn)
    names = {"Real": "Float64", "Integer": "Int32", "Enumeration": "Int32"}

    def repaired(member: str, data: bytes):
        if member == "Container.zip":
            return None
        if member == "resources/container.json":
            config = json.loads(data)
            for c in config["connections"]:
                c["variableType"] = names.get(c["variableType"], c["variableType"])
            return json.dumps(config, indent=1).encode()
        return answered.get(member, data)

    rewrite_members(fmu, repaired)


def _container_type(variable) -> str:
    """The container's type of a component variable: an Enumeration is an Integer there (FMI 2.0
    sets and gets enumerations through the Integer functions; the container declares no types)."""
    return "Integer" if variable.type == "Enumeration" else variable.type
