"""Provenance of a run: what was run, with what, by whom, so that two runs can be told apart.

:func:`write_provenance` writes two files into the run folder, once the FMUs are initialized:

- ``scenario.toml`` - the scenario as run: the command line's (or :func:`pptc.run`'s) overrides
  and ``--set`` values applied, FMU files and plant descriptions as absolute paths, built-in
  FMUs by name. ``pptc run RUN_DIR/scenario.toml`` repeats the run (same ``results.csv``, byte for
  byte, as long as the FMUs are the same: compare their SHA-256).
- ``provenance.json`` - ``command`` (the command line, or the Python call), ``cwd``, ``created``
  (UTC), ``versions`` (pptc, Python, fmpy, pythonfmu, numpy; the platform), ``fmus`` (per
  instance: path, SHA-256, model name, GUID, generation tool), ``parameters`` (per instance: every
  variable of causality parameter or calculatedParameter with the value read from the FMU after
  initialization), ``units`` (per recorded variable, as its FMU declares it) and ``analysis``
  (the loops, for ``pptc plot`` and ``pptc compare``).
"""

from __future__ import annotations

import datetime
import functools
import hashlib
import json
import math
import os
import platform
import sys
from pathlib import Path

from .files import write_file

__all__ = ["write_provenance", "scenario_toml", "toml_value", "toml_key", "versions", "sha256", "PROVENANCE_FILES"]

PROVENANCE_FILES = ("scenario.toml", "provenance.json")


def sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def versions(fresh: bool = False) -> dict:
    """Versions of pptc, Python and the libraries a run depends on (a new dict each call).

    Parameters
    ----------
    fresh : bool
        Look them up again; by default they are looked up once per process.

    Returns
    -------
    dict
        ``pptc``, ``python``, ``fmpy``, ``pythonfmu``, ``numpy`` (None for a library not installed),
        ``platform`` and ``python_executable``.
    """
    return dict(_versions.__wrapped__() if fresh else _versions())


@functools.lru_cache(maxsize=1)
def _versions() -> dict:
    """:func:`versions`, looked up once per process (a run asks twice). Each
    library's own ``__version__`` (they are imported for the run anyway); ``importlib.metadata``
    only for one that has none: it scans every installed distribution."""
    import importlib

    def version(dist):
        try:
            module = importlib.import_module(dist)
            # not the copy an FMU bundles (pythonfmu ships itself in resources/ and its binary may
            # have imported that one): the installed distribution's version
            if "pptc-fmu-" not in str(getattr(module, "__file__", "")):
                return str(module.__version__)
        except (ImportError, AttributeError):
            pass
        from importlib import metadata

        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return None

    from ..version import __version__

    return {"pptc": __version__, "python": platform.python_version(), "fmpy": version("fmpy"),
            "pythonfmu": version("pythonfmu"), "numpy": version("numpy"),
            "platform": platform.platform(), "python_executable": sys.executable}


# -- TOML ------------------------------------------------------------------------------------
def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)          # the shortest form that reads back exactly
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)    # JSON string escapes are valid TOML basic strings
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"cannot write {value!r} as TOML")


def _toml_key(key: str) -> str:
    bare = key and all(c.isalnum() or c in "_-" for c in key) and key.isascii()
    return key if bare else json.dumps(key)


def _comment_text(text: str) -> str:
    """``text`` for a TOML comment line: as it is, or as a quoted string with its escapes when it
    holds a line break or another control character (a path with a newline must not end the comment)."""
    if any(ord(c) < 0x20 or ord(c) == 0x7F for c in text):
        return json.dumps(text, ensure_ascii=False)
    return text


def toml_value(value) -> str:
    """``value`` (a number, string, boolean, list or table) as a TOML value that reads back exactly."""
    return _toml_value(value)


def toml_key(key: str) -> str:
    """``key`` as a TOML key: bare when it can be, else quoted."""
    return _toml_key(key)


def scenario_toml(scenario) -> str:
    """The scenario as TOML that :func:`pptc.config.scenario.load_scenario` reads back to the same run."""
    lines = [f"# The scenario as run (overrides applied), written by pptc {versions()['pptc']}",
             f"# from {_comment_text(str(scenario.source))}",
             f"name = {_toml_value(scenario.name)}"]
    if scenario.description:
        lines.append(f"description = {_toml_value(scenario.description)}")
    lines += ["", "[experiment]", f"start = {_toml_value(float(scenario.start))}",
              f"stop = {_toml_value(float(scenario.stop))}", f"step = {_toml_value(float(scenario.step))}",
              f"order = {_toml_value(scenario.order)}"]
    if getattr(scenario, "fmi", 2) != 2:
        lines.append(f"fmi = {scenario.fmi}")
    for inst in scenario.instances:
        if inst.builtin:
            fmu = f"fmi3/{inst.builtin}" if inst.fmi == 3 else inst.builtin
        elif inst.description is not None:
            fmu = str(Path(inst.description).resolve())
        elif getattr(inst, "named", None):
            fmu = f"fmi3/{inst.named}" if inst.fmi == 3 else inst.named
        else:
            fmu = str(Path(inst.fmu_path).resolve())
        lines += ["", f"[instances.{_toml_key(inst.name)}]", f"fmu = {_toml_value(fmu)}"]
        if inst.parameters:
            lines.append(f"parameters = {_toml_value(dict(inst.parameters))}")
        if inst.start:
            lines.append(f"start = {_toml_value(dict(inst.start))}")
        if inst.no_feedthrough:
            nf = inst.no_feedthrough
            lines.append(f"no_feedthrough = {_toml_value(nf if isinstance(nf, bool) else list(nf))}")
        if getattr(inst, "unconnected", ()):
            nc = inst.unconnected
            lines.append(f"unconnected = {_toml_value(nc if isinstance(nc, bool) else list(nc))}")
    for a, b in scenario.connections:
        lines += ["", "[[connections]]", f"from = {_toml_value(a)}", f"to = {_toml_value(b)}"]
    lines += ["", "[output]"]
    if scenario.record is not None:
        lines.append(f"record = {_toml_value(list(scenario.record))}")
    lines.append(f"decimation = {scenario.decimation}")
    for loop in scenario.analysis:
        lines += ["", "[[analysis]]", f"label = {_toml_value(loop.label)}",
                  f"min_frequency_hz = {_toml_value(float(loop.min_frequency_hz))}"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in loop.signals.items()]
    return "\n".join(lines) + "\n"


# -- values read from the FMUs ---------------------------------------------------------------
def _json_value(value):
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    return value


def _parameters(sim) -> dict:
    """Per instance, every parameter and calculated parameter as the FMU reports it now."""
    out = {}
    for name, inst in sim.instances.items():
        names = [v.name for v in inst.md.modelVariables
                 if v.causality in ("parameter", "calculatedParameter") and v.type in
                 ("Real", "Integer", "Boolean", "String", "Enumeration")]
        by_type: dict[str, list[str]] = {}
        for n in names:
            by_type.setdefault(inst.variables[n].type, []).append(n)
        values = {}
        for typed in by_type.values():
            try:
                (acc,) = inst.access("get", typed)
                got = acc.get()
            except Exception as exc:  # noqa: BLE001 - provenance must not break the run; say what failed
                values.update({n: f"<not readable: {' '.join(str(exc).split())}>" for n in typed})
                continue
            for n, v in zip(typed, got):
                if inst.variables[n].type == "Boolean":
                    v = bool(v)
                values[n] = _json_value(v)
        out[name] = {n: values[n] for n in names}
    return out


def _units(sim) -> dict:
    units = {}
    for spec in sim.system.instances:
        md = sim.instances[spec.name].md if spec.name in sim.instances else None
        if md is None:
            continue
        for v in md.modelVariables:
            unit = getattr(v, "unit", None) or getattr(getattr(v, "declaredType", None), "unit", None)
            if unit:
                units[f"{spec.name}.{v.name}"] = unit
    return {r: units[r] for r in sim.system.record if r in units}


def write_provenance(out_dir, scenario, sim, command=None) -> None:
    """Write ``scenario.toml`` and ``provenance.json`` into ``out_dir`` (see the module docstring).

    Call with the co-simulation initialized (instances alive): the parameters are read from them.
    ``command``: what started the run (a command line as a list, or the Python call as a string;
    default ``sys.argv``)."""
    out_dir = Path(out_dir)
    fmus = {}
    for spec in sim.system.instances:
        md = sim.instances[spec.name].md if spec.name in sim.instances else None
        fmus[spec.name] = {"path": str(Path(spec.fmu).resolve()), "sha256": sha256(spec.fmu),
                           "model_name": getattr(md, "modelName", None), "guid": getattr(md, "guid", None),
                           "generation_tool": getattr(md, "generationTool", None)}
    command = command if command is not None else list(sys.argv)
    data = {
        "command": command,
        "cwd": os.getcwd(),
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "scenario": {"name": scenario.name, "source": str(scenario.source), "as_run": "scenario.toml"},
        "versions": versions(),
        "fmus": fmus,
        "parameters": _parameters(sim),
        "start_values": {i.name: dict(i.start) for i in scenario.instances if i.start},
        "units": _units(sim),
        "analysis": [{"label": a.label, "min_frequency_hz": a.min_frequency_hz, "signals": dict(a.signals)}
                     for a in scenario.analysis],
    }
    write_file(out_dir / "scenario.toml", scenario_toml(scenario))
    write_file(out_dir / "provenance.json", json.dumps(data, indent=1, allow_nan=False) + "\n")
