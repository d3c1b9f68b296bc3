"""``pptc run``: co-simulate a scenario and write results, summary and figures.

Exit codes: 0 ok (also ``terminated``: an FMU asked to end the simulation early, the last row
recorded at its fmi2LastSuccessfulTime); 2 bad input (scenario, options, output folder, or a parameter
value an FMU refuses at initialization); 3 the prescribed bound was violated;
4 an FMU failed otherwise; 130 interrupted (SIGINT or SIGTERM: the run stops at the
next communication point, keeps its rows and frees the FMUs). Whatever was computed is kept: ``results.csv`` is written
as the run goes and ``summary.json`` is always written (atomically).

What a row of ``results.csv`` holds (one row per recorded communication point
t_k = start + k h):

- Gauss-Seidel: the values after the exchange at t_k - x(t_k), v_k computed from
  them, aleph after its jump to v_k, e1(t_k).
- Jacobi: each FMU's outputs at t_k as left by the step to t_k, computed from the
  inputs it received at t_{k-1}: x(t_k), v computed from x(t_{k-1}) (at time t_k, with
  the weights of t_k), aleph for the v it held over the last step; inputs as set at t_k.
"""

from __future__ import annotations

import csv
import json
import math
import operator
import os
import signal
import sys
import time
from array import array
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .build import build_all, build_description, default_fmu_dir, fmu_path
from .master import CoSimulation, ConfigurationError, Connection, Experiment, FmuCallError, FmuLog, InstanceSpec, System
from .master.fmu import load_model_description, start_time_problem
from .metrics import LoopMetrics
from .provenance import write_provenance
from .rowformat import row_writer
from .scenario import Scenario

__all__ = ["run_scenario", "prepare_run", "PreparedRun", "RunOutcome", "EXIT_CODES", "EXIT_USAGE", "choose_out_dir"]

EXIT_CODES = {"ok": 0, "terminated": 0, "bound_violated": 3, "error": 4, "interrupted": 130}
EXIT_USAGE = 2          # bad input, including parameter values an FMU refuses at initialization
INIT_CALLS = ("fmi2Instantiate", "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode",
              "fmi3InstantiateCoSimulation", "fmi3EnterInitializationMode", "fmi3ExitInitializationMode")
RESULT_FILES = ("results.csv", "summary.json")


class OutputError(ValueError):
    """The output folder cannot be used."""


@dataclass
class RunOutcome:
    status: str
    exit_code: int
    out_dir: Path
    summary: dict = field(default_factory=dict)


def choose_out_dir(scenario: Scenario, out: str | None, force: bool) -> Path:
    """The run folder: ``--out`` (refused if it holds a run, unless ``force``) or a new
    ``runs/<name>`` (``runs/<name>-2``, ``-3`` ... when taken). Checked writable now."""
    if out:
        path = Path(out)
        if path.exists() and not path.is_dir():
            raise OutputError(f"--out {path}: exists and is not a folder")
        taken = path.is_dir() and any((path / f).exists() for f in RESULT_FILES)
        if taken and not force:
            raise OutputError(f"--out {path}: already holds a run; use --force to replace it, or another folder")
        if taken:
            for f in list(path.glob("*.png")) + [path / f for f in RESULT_FILES]:
                f.unlink(missing_ok=True)
    else:
        base = Path("runs") / scenario.name
        path, n = base, 2
        while path.exists() and any(path.iterdir()):
            path, n = base.with_name(f"{scenario.name}-{n}"), n + 1
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".pptc-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise OutputError(f"cannot write to the output folder {path}: {exc.strerror or exc}") from None
    return path


def _write_json_atomic(path: Path, data: dict) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=2, allow_nan=False, default=_json_default) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def _json_default(value):
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serializable: {value!r}")


def _finite_or_none(value):
    return value if isinstance(value, (int, float)) and math.isfinite(value) else None


def resolve_fmus(scenario: Scenario, log=print) -> dict[str, Path]:
    """FMU file per instance; built-in FMUs and plant descriptions are built (or found up to date) in fmus/.

    Raises
    ------
    pptc.master.ConfigurationError
        For a mistake in a plant description (``where`` names the instance's ``fmu`` key).
    """
    from plant import DescriptionError

    builtins = sorted({i.builtin for i in scenario.instances if i.builtin})
    if builtins:
        build_all(default_fmu_dir(), names=builtins, log=log)
    paths = {}
    for inst in scenario.instances:
        if inst.description is not None:
            try:
                paths[inst.name] = build_description(inst.description, default_fmu_dir(), log=log)
            except DescriptionError as exc:
                raise ConfigurationError(str(exc), f"instances.{inst.name}.fmu") from None
        else:
            paths[inst.name] = fmu_path(inst.builtin) if inst.builtin else inst.fmu_path
    return paths


def _record_list(scenario: Scenario, paths: dict) -> list[str]:
    if scenario.record is not None:
        record = list(scenario.record)
    else:
        record = []
        for inst in scenario.instances:
            md = load_model_description(paths[inst.name])
            record += [f"{inst.name}.{v.name}" for v in md.modelVariables if v.causality == "output"]
    for loop in scenario.analysis:
        for value in loop.signals.values():
            for name in value if isinstance(value, list) else [value]:
                if name not in record:
                    record.append(name)
    return record


@dataclass
class PreparedRun:
    """A scenario checked against its FMUs, ready to run (nothing written yet)."""

    scenario: Scenario
    paths: dict
    record: list
    sim: CoSimulation
    log: FmuLog


def prepare_run(scenario: Scenario, log=print) -> PreparedRun:
    """Build missing built-in FMUs and validate the scenario against the model descriptions.

    Raises
    ------
    pptc.master.ConfigurationError
        Naming the scenario key at fault in ``where``.
    """
    paths = resolve_fmus(scenario, log)
    record = _record_list(scenario, paths)
    system = System(
        instances=tuple(InstanceSpec(i.name, paths[i.name], i.parameters, i.start, i.no_feedthrough)
                        for i in scenario.instances),
        connections=tuple(Connection(a, b) for a, b in scenario.connections),
        record=tuple(record),
    )
    fmu_log = FmuLog()
    sim = CoSimulation(system, scenario.order, fmu_log)
    for inst in scenario.instances:     # pythonfmu3's FMI 3.0 FMUs start at t = 0 (pptc.master.fmu)
        problem = start_time_problem(inst.name, paths[inst.name], sim._descriptions[inst.name].md, scenario.start)
        if problem:
            raise ConfigurationError(problem, "experiment.start")
    return PreparedRun(scenario, paths, record, sim, fmu_log)


class _StopRequest:
    """SIGINT/SIGTERM during a run: remembered here and honoured at the next communication point.

    Raising from the signal handler instead would interrupt whatever Python code runs at that
    moment - possibly an FMU's own, which pythonfmu would turn into fmi2Fatal. A second
    signal while stopping raises KeyboardInterrupt.
    """

    def __init__(self):
        self.signal = None
        self._previous = {}

    def _handler(self, signum, frame):
        if self.signal is not None:
            raise KeyboardInterrupt
        self.signal = signal.Signals(signum).name

    def __enter__(self):
        import threading

        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc):
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        return False


def run_scenario(scenario: Scenario, out_dir: Path, quiet: bool = False, progress: bool | None = None,
                 figures: bool = True, echo=print, prepared: PreparedRun | None = None) -> RunOutcome:
    """Co-simulate ``scenario`` into ``out_dir`` (see the module docstring)."""
    if prepared is None:
        prepared = prepare_run(scenario, (lambda *_: None) if quiet else echo)
    drawer = _figure_process() if figures else None     # imports matplotlib while the run goes on
    sim, record, paths, log = prepared.sim, prepared.record, prepared.paths, prepared.log
    experiment = Experiment(scenario.start, scenario.stop, scenario.step)
    rec_slots = [sim.slot(r) for r in record]
    pick = operator.itemgetter(*rec_slots) if len(rec_slots) > 1 else (lambda v, s=rec_slots[0]: (v[s],))
    # String columns go to results.csv only; the numeric ones are also kept for metrics and figures
    numeric = [i for i, r in enumerate(record) if sim.variable_type(r) != "String"]
    keep = (lambda row: row) if len(numeric) == len(record) else \
        (lambda row, get=operator.itemgetter(0, *[i + 1 for i in numeric]): get(row))
    loops = [LoopMetrics(a.label, {k: sim.slot(v) for k, v in a.signals.items() if isinstance(v, str)},
                         scenario.step) for a in scenario.analysis]
    after_run = _metrics_after_run(scenario, sim)
    updates = [] if after_run else [m.update for m in loops]
    dec = scenario.decimation
    n_steps = experiment.steps
    buffer = array("d")
    last = {"t": None, "k": -1}
    stop = _StopRequest()

    show = (not quiet) and (sys.stderr.isatty() if progress is None else progress)
    bar = None
    if show:
        from tqdm import tqdm

        bar = tqdm(total=n_steps, unit="step", unit_scale=True, desc=scenario.name, leave=False, mininterval=0.3)

    # csv module semantics: a field is quoted when it holds a comma, a quote or a line break;
    # floats are written with repr (the shortest form that reads back exactly)
    results = open(out_dir / "results.csv", "w", encoding="utf-8", newline="")
    csv.writer(results, lineterminator="\n").writerow(["time"] + record)
    rows = row_writer(results, len(numeric) == len(record), len(record) + 1)    # csv's bytes, in chunks
    write = rows.writerow

    def observer(k, t, vals):
        for update in updates:
            update(vals)
        last["t"], last["k"] = t, k
        if k % dec == 0 or k == n_steps or sim.termination is not None:
            row = (t,) + pick(vals)
            buffer.extend(keep(row))
            write(row)
        if k % 500 == 0:
            if bar is not None:
                bar.n = k
                bar.refresh()
            rows.flush()
        return stop.signal is not None

    status, message, failure = "ok", "", None
    wall0 = time.perf_counter()
    try:
        with stop:
            try:
                with sim:                   # instances are terminated and freed when this block is left
                    sim.initialize(experiment)
                    write_provenance(out_dir, scenario, sim)    # scenario as run, parameters, versions
                    sim.run(experiment, observer)
            except FmuCallError as exc:
                failure = exc
                status, message = "error", str(exc)
                if _bound_violated(sim, scenario):
                    status = "bound_violated"
            except KeyboardInterrupt:
                stop.signal = stop.signal or "SIGINT"
        if sim.termination is not None and failure is None:
            status, message = "terminated", str(sim.termination)
        elif stop.signal is not None and failure is None:
            t_now = last["t"]
            status = "interrupted"
            message = f"{stop.signal} at t = {t_now:.9g} s" if t_now is not None else f"{stop.signal}"
    finally:
        wall = time.perf_counter() - wall0
        try:
            rows.flush()
        finally:
            results.close()
        if bar is not None:
            bar.close()

    width = len(numeric) + 1
    data = np.frombuffer(buffer, dtype=float).reshape(-1, width) if len(buffer) else np.empty((0, width))
    columns = {"time": data[:, 0], **{record[i]: data[:, j + 1] for j, i in enumerate(numeric)}}
    if after_run:
        for loop, spec in zip(loops, scenario.analysis):
            loop.update_columns({key: columns[spec.signals[key]] for key in METRIC_SIGNALS
                                 if isinstance(spec.signals.get(key), str)})
    t_end = last["t"]
    duration = (t_end - scenario.start) if t_end is not None else 0.0
    step_recorded = scenario.step * dec
    loop_summaries = {}
    for loop, spec in zip(loops, scenario.analysis):
        v = columns.get(spec.signals.get("v"))
        s = loop.summary(duration, v, step_recorded, spec.min_frequency_hz)
        s["violation_time"] = t_end if status == "bound_violated" and _loop_violated(sim, spec) else None
        loop_summaries[loop.label] = {k: _finite_or_none(val) if k != "violation_time" else val
                                      for k, val in s.items()}
    first = next(iter(loop_summaries.values()), {})
    at_init = failure is not None and (failure.function in INIT_CALLS or not sim.initialized)
    summary = {
        "scenario": scenario.name,
        "source": str(scenario.source),
        "status": status,
        "message": message,
        "t_end": t_end,
        "steps": sim.steps_done,
        "wall_s": wall,
        "max_bound_ratio": first.get("max_bound_ratio"),
        "rms_e1_last_10s": first.get("rms_e1_last_10s"),
        "max_abs_v": first.get("max_abs_v"),
        "max_abs_aleph": first.get("max_abs_aleph"),
        "violation_time": next((s["violation_time"] for s in loop_summaries.values() if s["violation_time"]), None),
        "v_total_variation_per_s": first.get("v_total_variation_per_s"),
        "v_dominant_frequency_hz": first.get("v_dominant_frequency_hz"),
        "loops": loop_summaries,
        "experiment": {"start": scenario.start, "stop": scenario.stop, "step": scenario.step, "order": scenario.order,
                       "decimation": dec},
        "failed_instance": failure.instance if failure else None,
        "failed_call": failure.function if failure else None,
        "failed_at_initialization": at_init,
        "fmu_messages": [str(r) for r in log.errors()],
        "fmus": {name: str(p) for name, p in paths.items()},
        "results": "results.csv",
        "rows": int(data.shape[0]),
        "figures": [],
    }
    _write_json_atomic(out_dir / "summary.json", summary)
    if figures and data.shape[0] > 1 and status != "interrupted":
        try:
            written = _figures(out_dir, columns, scenario, summary["violation_time"], drawer)
            summary["figures"] = [p.name for p in written]
        except Exception as exc:  # noqa: BLE001 - figures are a by-product; the results stand
            summary["figures_error"] = f"{type(exc).__name__}: {exc}"
        _write_json_atomic(out_dir / "summary.json", summary)
    if drawer is not None:
        drawer.close()
    code = EXIT_CODES[status] if not at_init else EXIT_USAGE
    return RunOutcome(status, code, out_dir, summary)


METRIC_SIGNALS = ("e1", "bound_ratio", "v", "aleph")


def _metrics_after_run(scenario: Scenario, sim: CoSimulation) -> bool:
    """Every step recorded and the metrics' signals Real: the metrics are computed after the run from
    the recorded columns (:meth:`LoopMetrics.update_columns`, the same values), not at every step."""
    return scenario.decimation == 1 and all(
        sim.variable_type(a.signals[key]) == "Real" for a in scenario.analysis for key in METRIC_SIGNALS
        if isinstance(a.signals.get(key), str))


def _figure_process():
    from .figures import FigureProcess

    return FigureProcess()


def _figures(out_dir, columns, scenario, violation_time, drawer=None):
    from .figures import write_figures

    if drawer is not None:
        return drawer.draw(out_dir, columns, scenario.analysis, violation_time)
    return write_figures(out_dir, columns, scenario.analysis, violation_time)


def _loop_violated(sim: CoSimulation, spec) -> bool:
    name = spec.signals.get("status")
    if name is None:
        return False
    value = sim.values[sim.slot(name)]
    return value == 1


def _bound_violated(sim: CoSimulation, scenario: Scenario) -> bool:
    """A failed step counts as a bound violation when a loop's status output says 1."""
    return any(_loop_violated(sim, spec) for spec in scenario.analysis)


def text_summary(outcome: RunOutcome) -> str:
    """A one-screen summary of a run."""
    s = outcome.summary
    e = s["experiment"]
    lines = [f"pptc run {s['scenario']}: {s['status']}"
             f"  ({s['steps']} steps, t = {e['start']:g}..{s['t_end'] if s['t_end'] is not None else e['start']:g} s,"
             f" h = {e['step']:g}, {e['order']}, {s['wall_s']:.2f} s)"]
    if s["message"]:
        lines.append(f"  {s['message']}")

    def fmt(v, spec):
        return "-" if v is None else format(v, spec)

    window = min(10.0, (s["t_end"] if s["t_end"] is not None else e["start"]) - e["start"])   # the RMS window
    for label, m in s["loops"].items():
        lines.append(f"  {label}: max |e1|/edge {fmt(m['max_bound_ratio'], '.3f')}, RMS e1 last {window:.4g} s "
                     f"{fmt(m['rms_e1_last_10s'], '.3g')}, max |v| {fmt(m['max_abs_v'], '.4g')}, max |aleph| "
                     f"{fmt(m['max_abs_aleph'], '.4g')}")
        freq = m["v_dominant_frequency_hz"]
        lines.append(f"  {' ' * len(label)}  v: total variation {fmt(m['v_total_variation_per_s'], '.4g')} /s, "
                     + ("no dominant frequency" if freq is None else f"dominant frequency {freq:.3g} Hz")
                     + (f"; bound violated at t = {m['violation_time']:.9g} s" if m["violation_time"] else ""))
    lines.append(f"  written to {outcome.out_dir}/: results.csv ({s['rows']} rows), summary.json"
                 + (f", {len(s['figures'])} figures" if s["figures"] else ""))
    return "\n".join(lines)
