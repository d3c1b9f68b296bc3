"""``pptc export-ssp``: a scenario as an SSP 1.0 archive (SystemStructure.ssd + resources/*.fmu).

What goes in:

- one ``ssd:Component`` per instance, ``source="resources/<FMU file>"`` (each FMU file once;
  an instance given parameters: the variant ``<FMU>_<8 hex digits>.fmu`` built with them);
- ``ssd:Connectors`` for every connected variable (kind input/output, type from the model
  description);
- ``ssd:Connections`` between components only (no system-level ports: libcosim and Ecos reject
  those);
- the scenario's parameters as an inline ``ssv:ParameterSet`` per component (SSP 1.0
  ParameterBindings), all named ``scenario``; by default also as the defaults of the FMUs
  themselves (:mod:`pptc.export.archive_fmus`), for the hosts that apply no parameter set;
- ``ssd:DefaultExperiment`` with start and stop time, and the communication step in the
  annotation that libcosim's ``ssp_parser`` reads: type ``com.opensimulationplatform``,
  ``osp:Algorithm`` / ``osp:FixedStepAlgorithm baseStepSize`` (libcosim matches the prefixes
  ``ssd:``, ``ssc:`` and ``osp:`` literally, so the archive uses exactly those);
- a generic ``com.pptc-fmu`` annotation on the system (step size and master order) for other tools.

SSP 1.0 has no standard element for the step: libcosimpy's ``from_ssp_file`` takes it from the
OSP annotation when no step is passed; ecospy and ``ecos`` still need it passed (``-ss``).
"""

from __future__ import annotations

from typing import Any
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from ..config.scenario import Scenario
from ..errors import ConfigurationError
from ..master.modeldesc import load_model_description
from ..master.xmltext import check_tree, xml_problem
from .archive_fmus import archive_fmus
from .values import value_text

__all__ = ["export_ssp", "build_ssd", "PARAMETER_SET"]

PARAMETER_SET = "scenario"
"""Name of every component's parameter set: Ecos applies sets by name (``init(parameter_set=...)``,
``ecos simulate --parameterSet``); libcosim applies the inline sets as they are."""

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
PPTC = "https://pptc-fmu/ssp-annotations"
for prefix, uri in (("ssd", SSD), ("ssc", SSC), ("ssv", SSV), ("osp", OSP), ("pptc", PPTC)):
    ET.register_namespace(prefix, uri)


def _q(ns, tag):
    return f"{{{ns}}}{tag}"


def _parameter_value(variable, value) -> tuple[str, str]:
    """``(ssv element, value text)`` of a parameter. An Enumeration goes as ssv:Integer with the
    item's value (FMI sets enumerations through fmi2SetInteger; libcosim 0.0.6 aborts on
    ssv:Enumeration)."""
    return ("Integer" if variable.type == "Enumeration" else variable.type), value_text(variable, value)


def _xml_text(text: str, where: str) -> str:
    """``text`` if XML 1.0 can hold it (:func:`pptc.master.xmltext.xml_problem`); else a one-line
    :class:`ConfigurationError` naming ``where``."""
    problem = xml_problem(text)
    if problem is not None:
        raise ConfigurationError(problem, key=where)
    return text


def build_ssd(scenario: Scenario, paths: dict) -> tuple[ET.ElementTree, dict]:
    """The SystemStructure.ssd tree and ``{archive name: FMU path}``."""
    root = ET.Element(_q(SSD, "SystemStructureDescription"), {"name": scenario.name, "version": "1.0"})
    system = ET.SubElement(root, _q(SSD, "System"), {"name": scenario.name,
                                                     "description": scenario.description or scenario.name})
    elements = ET.SubElement(system, _q(SSD, "Elements"))
    resources: dict = {}
    variables: dict = {}
    inst: Any       # an instance's name in the first loop, its InstanceEntry in the second
    connected: dict[str, list[str]] = {i.name: [] for i in scenario.instances}
    for src, dst in scenario.connections:
        for q in (src, dst):
            inst, _, var = q.partition(".")
            if var not in connected[inst]:
                connected[inst].append(var)
    for inst in scenario.instances:
        path = Path(paths[inst.name])
        resources.setdefault(path.name, path)
        md = load_model_description(path)
        variables[inst.name] = {v.name: v for v in md.modelVariables}
        comp = ET.SubElement(elements, _q(SSD, "Component"), {"name": inst.name, "source": f"resources/{path.name}",
                                                             "type": "application/x-fmu-sharedlibrary"})
        connectors = ET.SubElement(comp, _q(SSD, "Connectors"))
        for var in connected[inst.name]:
            v = variables[inst.name][var]
            c = ET.SubElement(connectors, _q(SSD, "Connector"), {"name": var, "kind": v.causality})
            ET.SubElement(c, _q(SSC, v.type))
        if inst.parameters:
            bindings = ET.SubElement(comp, _q(SSD, "ParameterBindings"))
            binding = ET.SubElement(bindings, _q(SSD, "ParameterBinding"))
            values = ET.SubElement(binding, _q(SSD, "ParameterValues"))
            pset = ET.SubElement(values, _q(SSV, "ParameterSet"), {"version": "1.0", "name": PARAMETER_SET})
            params = ET.SubElement(pset, _q(SSV, "Parameters"))
            for name, value in inst.parameters.items():
                p = ET.SubElement(params, _q(SSV, "Parameter"), {"name": name})
                kind, text = _parameter_value(variables[inst.name][name], value)
                ET.SubElement(p, _q(SSV, kind), {"value": _xml_text(text, f"instances.{inst.name}.parameters.{name}")})
    conns = ET.SubElement(system, _q(SSD, "Connections"))
    for src, dst in scenario.connections:
        si, _, sv = src.partition(".")
        di, _, dv = dst.partition(".")
        ET.SubElement(conns, _q(SSD, "Connection"), {"startElement": si, "startConnector": sv,
                                                     "endElement": di, "endConnector": dv})
    # the SSP 1.0 schema puts Annotations last in a System
    annotations = ET.SubElement(system, _q(SSD, "Annotations"))
    generic = ET.SubElement(annotations, _q(SSC, "Annotation"), {"type": "com.pptc-fmu"})
    ET.SubElement(generic, _q(PPTC, "FixedStep"), {"stepSize": repr(scenario.step), "order": scenario.order})
    experiment = ET.SubElement(root, _q(SSD, "DefaultExperiment"), {"startTime": repr(scenario.start),
                                                                    "stopTime": repr(scenario.stop)})
    osp = ET.SubElement(ET.SubElement(experiment, _q(SSD, "Annotations")), _q(SSC, "Annotation"),
                        {"type": "com.opensimulationplatform"})
    ET.SubElement(ET.SubElement(osp, _q(OSP, "Algorithm")), _q(OSP, "FixedStepAlgorithm"),
                  {"baseStepSize": repr(scenario.step)})
    check_tree(root, "SystemStructure.ssd")        # every string of every field, whatever its source
    tree = ET.ElementTree(root)
    ET.indent(tree)
    return tree, resources


def export_ssp(scenario: Scenario, paths: dict, target: Path, defaults: str = "scenario", warn=None) -> Path:
    """Write the SSP archive; returns its path.

    ``defaults``: ``"scenario"`` ships each FMU the scenario gives parameters as a variant with those
    values as its defaults, ``"generic"`` the FMUs ``paths`` as they are
    (:func:`pptc.export.archive_fmus.archive_fmus`, which calls ``warn`` for an FMU it cannot
    rebuild); the parameter sets are in the SSD either way."""
    target = Path(target)
    with archive_fmus(scenario, paths, defaults, warn) as fmus:
        tree, resources = build_ssd(scenario, fmus)
        tmp = target.with_name(f".{target.name}.tmp")
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("SystemStructure.ssd", ET.tostring(tree.getroot(), encoding="utf-8", xml_declaration=True))  # type: ignore[arg-type]
            for name, path in resources.items():
                z.write(path, f"resources/{name}")
    tmp.replace(target)
    return target
