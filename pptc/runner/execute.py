"""``pptc run``: co-simulate a scenario and write results, summary and figures.

Exit codes (:data:`pptc.errors.EXIT_CODES`): 0 ok (also ``terminated``: an FMU asked to end the
simulation early, the last row recorded at its fmi2LastSuccessfulTime); 2 bad input (scenario,
options, output folder, or a parameter value an FMU refuses at initialization); 3 the prescribed
bound was violated; 4 an FMU failed otherwise (or a connected variable became NaN or infinite);
5 results.csv or summary.json could not be written; 6 the run's time limit was reached;
130 interrupted (SIGINT or SIGTERM: the run stops at the next communication point, keeps its
rows and frees the FMUs; an FMU that does not return within :data:`GRACE_S` seconds is left
and the process ends with the rows and the summary written). Whatever was computed is kept:
``results.csv`` is written as the run goes (:mod:`pptc.results.writer`) and ``summary.json`` is always
written, atomically, when the disk allows (:mod:`pptc.results.summary`).

What a row of ``results.csv`` holds (one row per recorded communication point
t_k = start + k h):

- Gauss-Seidel: the values after the exchange at t_k - x(t_k), v_k computed from
  them, aleph after its jump to v_k, e1(t_k).
- Jacobi: each FMU's outputs at t_k as left by the step to t_k, computed from the
  inputs it received at t_{k-1}: x(t_k), v computed from x(t_{k-1}) (at time t_k, with
  the weights of t_k), aleph for the v it held over the last step; inputs as set at t_k.

Memory does not grow with the horizon: rows go to disk as they are computed and the metrics
are streamed (:mod:`pptc.results.metrics`); the columns the figures and the spectrum of v need are kept by
the writer up to a budget (:data:`pptc.results.writer.KEEP_VALUES`), past which they are read back from
results.csv after the run.
"""

from __future__ import annotations

import math
import operator
import os
import shutil
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..build import build_builtin, build_description
from ..config.scenario import Scenario
from ..errors import ConfigurationError, FmuCallError, OutputError, ResultsWriteError
from ..master import CoSimulation, Connection, Experiment, FmuLog, InstanceSpec, System
from ..master.archive import clean_stale_extractions, finish_removals
from ..master.fmu import load_model_description, start_time_problem
from ..results.metrics import LoopMetrics
from ..results.provenance import write_provenance
from ..results.summary import RunSummary, text_summary as _text_summary
from ..results.writer import ResultsWriter, read_columns

__all__ = ["run_scenario", "prepare_run", "PreparedRun", "RunOutcome", "choose_out_dir", "release", "GRACE_S",
           "resolve_fmus"]

INIT_CALLS = ("fmi2Instantiate", "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode",
              "fmi3InstantiateCoSimulation", "fmi3EnterInitializationMode", "fmi3ExitInitializationMode")
RESULT_FILES = ("results.csv", "summary.json")
GRACE_S = 3.0
"""After SIGINT, SIGTERM or the time limit: seconds an FMU call may take before the run is ended
without it (rows flushed, summary written, extracted folders removed)."""

_LOCKS: dict = {}


@dataclass
class RunOutcome:
    status: str
    exit_code: int
    out_dir: Path
    summary: dict = field(default_factory=dict)


# -- the run folder ---------------------------------------------------------------------------
def _lock(path: Path) -> bool:
    """Take the folder's lock (flock on the folder itself, released when the process ends)."""
    import fcntl

    fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return False
    _LOCKS[str(path.resolve())] = fd
    return True


def release(path: Path) -> None:
    """Release the lock of a run folder taken by :func:`choose_out_dir`."""
    fd = _LOCKS.pop(str(Path(path).resolve()), None)
    if fd is not None:
        os.close(fd)


def _check_links(path: Path) -> None:
    for f in list(RESULT_FILES) + [p.name for p in path.glob("*.png")]:
        if (path / f).is_symlink():
            raise OutputError(f"--out {path}: {f} is a symbolic link; refusing to write through it "
                              f"(remove it, or use --force to replace the link itself)")


def choose_out_dir(scenario: Scenario, out: str | None, force: bool) -> Path:
    """The run folder: ``--out`` (refused if it holds a run, unless ``force``) or a new
    ``runs/<name>`` (``runs/<name>-2``, ``-3`` ... when taken). Checked writable now, and
    locked: one run writes a folder at a time (the lock lasts until :func:`release` or the
    process ends)."""
    try:
        if out:
            path = Path(out)
            if path.exists() and not path.is_dir():
                raise OutputError(f"--out {path}: exists and is not a folder")
            path.mkdir(parents=True, exist_ok=True)
            if not _lock(path):
                raise OutputError(f"--out {path}: another pptc run is writing there now")
            taken = any(os.path.lexists(path / f) for f in RESULT_FILES)
            if taken and not force:
                release(path)
                raise OutputError(f"--out {path}: already holds a run; use --force to replace it, or another folder")
            if not force:
                _check_links(path)
            if taken or force:
                for f in list(path.glob("*.png")) + [path / f for f in RESULT_FILES]:
                    f.unlink(missing_ok=True)
        else:
            base = Path("runs") / scenario.name
            path, n = base, 2
            while True:
                if not (path.exists() and any(path.iterdir())):
                    path.mkdir(parents=True, exist_ok=True)
                    if _lock(path):
                        if not any(path.iterdir()):
                            break
                        release(path)
                path, n = base.with_name(f"{scenario.name}-{n}"), n + 1
        probe = path / f".pptc-write-test.{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise OutputError(f"cannot write to the output folder {out or path}: {exc.strerror or exc}") from None
    return path


# -- preparing --------------------------------------------------------------------------------
def resolve_fmus(scenario: Scenario, log=print) -> dict[str, Path]:
    """FMU file per instance; built-in FMUs and plant descriptions are built (or found up to date) in fmus/.

    Raises
    ------
    pptc.errors.ConfigurationError
        For a mistake in a plant description (``where`` names the instance's ``fmu`` key).
    """
    from ..errors import BuildError

    paths, built = {}, {}
    for inst in scenario.instances:
        if inst.builtin:
            key = (inst.builtin, inst.fmi)
            if key not in built:
                built[key] = build_builtin(inst.builtin, inst.fmi, log)
            paths[inst.name] = built[key]
        elif inst.description is not None:
            try:
                paths[inst.name] = build_description(inst.description, log=log, fmi=inst.fmi)
            except BuildError as exc:
                raise ConfigurationError(str(exc), f"instances.{inst.name}.fmu") from None
        else:
            paths[inst.name] = inst.fmu_path
    return paths


def _record_list(scenario: Scenario, paths: dict) -> tuple[list[str], dict]:
    """The recorded variables, and for each one not listed in ``output.record`` the scenario key
    that asked for it (``analysis[0].e1`` ...), for error messages."""
    origin = {}
    if scenario.record is not None:
        record = list(scenario.record)
    else:
        record = []
        for inst in scenario.instances:
            md = load_model_description(paths[inst.name])
            record += [f"{inst.name}.{v.name}" for v in md.modelVariables if v.causality == "output"]
    for i, loop in enumerate(scenario.analysis):
        for key, value in loop.signals.items():
            names = value if isinstance(value, list) else [value]
            for j, name in enumerate(names):
                if name not in record:
                    origin[len(record)] = f"analysis[{i}].{key}" + (f"[{j}]" if isinstance(value, list) else "")
                    record.append(name)
    return record, origin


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
    pptc.errors.ConfigurationError
        Naming the scenario file and the key at fault.
    """
    try:
        return _prepare(scenario, log)
    except ConfigurationError as exc:
        raise exc.at(file=scenario.source)


def _prepare(scenario: Scenario, log) -> PreparedRun:
    paths = resolve_fmus(scenario, log)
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
    for inst in scenario.instances:     # pythonfmu3's FMI 3.0 FMUs start at t = 0 (pptc.master.fmu)
        problem = start_time_problem(inst.name, paths[inst.name], sim.model_description(inst.name), scenario.start)
        if problem:
            raise ConfigurationError(problem, "experiment.start")
    return PreparedRun(scenario, paths, record, sim, fmu_log)


# -- stopping ---------------------------------------------------------------------------------
class _Stop:
    """SIGINT/SIGTERM and the time limit during a run.

    During the loop a signal is seen by a thread of its own, through the interpreter's wakeup fd
    (``signal.set_wakeup_fd``): the C-level handler writes the signal's number there in whatever
    thread the kernel delivers it to, at once, even while the main thread sleeps or spins inside
    an FMU (where no Python-level handler would run). The first signal asks the loop to stop at
    the next communication point; if the loop has not stopped within ``grace`` seconds (an FMU
    that hangs), or at a second signal, ``hard_stop`` is called from a thread: it writes what it
    can and ends the process. After the loop (figures), a signal interrupts the main thread
    (KeyboardInterrupt).
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, grace: float, time_limit: float | None, hard_stop):
        self.grace, self.time_limit, self.hard_stop = grace, time_limit, hard_stop
        self.reason = None              # "SIGINT", "SIGTERM", "time limit"
        self.status = None              # "interrupted", "timed_out"
        self.in_loop = True
        self.claim = threading.Lock()   # the one who ends the run: the main thread or hard_stop
        self._done = threading.Event()       # the run has ended: no hard stop any more
        self._closing = threading.Event()    # the signal thread ends
        self._threads = []
        self._wake = None               # (reader, writer) sockets of the wakeup fd
        self._old_wakeup = -1
        self._previous = {}

    @property
    def requested(self) -> bool:
        return self.reason is not None

    def request(self, reason: str, status: str) -> None:
        if self.reason is not None:
            if status == "interrupted":       # a second signal: stop now
                self._spawn(self._hard)
            return
        self.reason, self.status = reason, status
        if not self.in_loop and status == "interrupted":
            import _thread

            _thread.interrupt_main()
        timer = threading.Timer(self.grace, self._hard)
        timer.daemon = True
        timer.start()
        self._threads.append(timer)

    def _spawn(self, target):
        t = threading.Thread(target=target, daemon=True)
        t.start()

    def _hard(self):
        if self._done.is_set() or not self.claim.acquire(blocking=False):
            return
        self.hard_stop(self)

    def _wait(self):
        reader = self._wake[0]
        wanted = {int(sig): sig.name for sig in self.SIGNALS}
        while not self._closing.is_set():
            try:
                data = reader.recv(64)
            except (TimeoutError, BlockingIOError, InterruptedError):
                continue
            except OSError:
                return
            for number in data:
                if number in wanted and self.in_loop:       # after the loop the handler raises
                    self.request(wanted[number], "interrupted")

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            import socket

            for sig in self.SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handler)
            reader, writer = socket.socketpair()
            reader.settimeout(0.1)
            writer.setblocking(False)
            self._wake = (reader, writer)
            self._old_wakeup = signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)
            self._spawn(self._wait)
        if self.time_limit is not None:
            timer = threading.Timer(self.time_limit, self.request, ("time limit", "timed_out"))
            timer.daemon = True
            timer.start()
            self._threads.append(timer)
        return self

    def done(self) -> None:
        """The main thread ends the run itself (blocks while a hard stop is under way)."""
        self.claim.acquire()
        self._done.set()
        for t in self._threads:
            if isinstance(t, threading.Timer):
                t.cancel()

    def __exit__(self, *exc):
        self._done.set()
        self._closing.set()
        for t in self._threads:
            if isinstance(t, threading.Timer):
                t.cancel()
        if self._wake is not None:
            signal.set_wakeup_fd(self._old_wakeup)
            for sock in self._wake:
                sock.close()
            self._wake = None
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        return False

    def _handler(self, signum, frame):
        if not self.in_loop:            # figures: no FMU code runs, stop at once
            self.reason, self.status = self.reason or signal.Signals(signum).name, "interrupted"
            raise KeyboardInterrupt
        if self._wake is None:          # not the main thread's loop: no wakeup thread sees it
            self.request(signal.Signals(signum).name, "interrupted")


# -- the run ----------------------------------------------------------------------------------
class _Loop:
    """The observer of the co-simulation: metrics, rows, non-finite checks, stop requests."""

    def __init__(self, prepared: PreparedRun, writer: ResultsWriter, stop: _Stop, n_steps: int, bar):
        scenario, sim, record = prepared.scenario, prepared.sim, prepared.record
        self.writer, self.stop, self.bar, self.sim = writer, stop, bar, sim
        rec_slots = self.pick_slots = [sim.slot(r) for r in record]
        self.pick = operator.itemgetter(*rec_slots) if len(rec_slots) > 1 else (lambda v, s=rec_slots[0]: (v[s],))
        self.real = [i for i, r in enumerate(record) if sim.variable_type(r) == "Real"]
        self.record = record
        self.loops = [LoopMetrics(a.label, {k: sim.slot(v) for k, v in a.signals.items() if isinstance(v, str)},
                                  scenario.step, n_steps=n_steps) for a in scenario.analysis]
        self.updates = [m.update for m in self.loops]
        connected = sorted({src for src, _ in sim.connections})
        self.connected = [(f"{i}.{v}", sim.plan.slots[(i, v)]) for i, v in connected
                          if sim.variable_type(f"{i}.{v}") == "Real"]
        self.connected_slots = [s for _, s in self.connected]
        slots = self.connected_slots
        # one C-level sum per step: NaN or inf anywhere makes it non-finite (then each value is checked)
        self.connected_values = (operator.itemgetter(*slots) if len(slots) > 1 else
                                 (lambda v, s=slots[0]: (v[s],))) if slots else None
        self.all_numbers = all(sim.variable_type(r) in ("Real", "Integer", "Boolean", "Enumeration") for r in record)
        self.dec, self.n_steps = scenario.decimation, n_steps
        self.t, self.k = None, -1
        self.non_finite: dict = {}
        self.bad_connection = None        # (variable, value, t)
        self.write_error = None

    def __call__(self, k, t, vals):
        for update in self.updates:
            update(vals)
        self.t, self.k = t, k
        stop = self.stop.reason is not None
        if self.connected_values is not None:
            total = sum(self.connected_values(vals))
            if total - total != 0.0 and self._connected_check(vals, t):
                stop = True
        try:
            if k % self.dec == 0 or k == self.n_steps or self.sim.termination is not None or stop:
                row = (t,) + self.pick(vals)
                if self.all_numbers:
                    total = sum(row)
                else:
                    total = 0.0
                    for i in self.real:
                        total += row[i + 1]
                if total - total != 0.0:
                    self._flag(row, t)
                self.writer.add(row)
            elif k & 63 == 0:
                self.writer.poll()
        except ResultsWriteError as exc:
            self.write_error = exc
            return True
        if k % 500 == 0 and self.bar is not None:
            self._progress(k)
        return stop

    def _progress(self, k) -> None:
        self.bar.n = k
        self.bar.refresh()

    def every_row(self, k, t, vals):
        """:meth:`__call__` when every point is a row of numbers that holds every connected
        variable (Example 1's case): one sum checks the row and the connections, and the checks
        that follow a non-finite sum are the same."""
        for update in self.updates:
            update(vals)
        self.t, self.k = t, k
        stop = self.stop.reason is not None
        row = (t,) + self.pick(vals)
        total = sum(row)
        if total - total != 0.0:
            if self.connected_values is not None and self._connected_check(vals, t):
                stop = True
            self._flag(row, t)
        try:
            self.writer.add(row)
        except ResultsWriteError as exc:
            self.write_error = exc
            return True
        if k % 500 == 0 and self.bar is not None:
            self._progress(k)
        return stop

    @property
    def observer(self):
        """The observer for the master: :meth:`every_row` where it applies, else :meth:`__call__`."""
        recorded = set(self.pick_slots)
        if self.dec == 1 and self.all_numbers and all(s in recorded for s in self.connected_slots):
            return self.every_row
        return self

    def _connected_check(self, vals, t) -> bool:
        for name, s in self.connected:
            if not math.isfinite(vals[s]):
                self.bad_connection = (name, vals[s], t)
                return True
        return False

    def _flag(self, row, t):
        for i in self.real:
            value = row[i + 1]
            if not math.isfinite(value) and self.record[i] not in self.non_finite:
                self.non_finite[self.record[i]] = t


def run_scenario(scenario: Scenario, out_dir: Path, quiet: bool = False, progress: bool | None = None,
                 figures: bool = True, echo=print, prepared: PreparedRun | None = None,
                 time_limit: float | None = None, grace: float = GRACE_S, command=None) -> RunOutcome:
    """Co-simulate ``scenario`` into ``out_dir`` (see the module docstring)."""
    if prepared is None:
        prepared = prepare_run(scenario, (lambda *_: None) if quiet else echo)
    clean_stale_extractions()           # what runs that died left behind
    sim = prepared.sim
    experiment = Experiment(scenario.start, scenario.stop, scenario.step)
    n_steps = experiment.steps
    summary = RunSummary(scenario.name, str(scenario.source),
                         {"start": scenario.start, "stop": scenario.stop, "step": scenario.step,
                          "order": scenario.order, "decimation": scenario.decimation},
                         fmus={name: str(p) for name, p in prepared.paths.items()})
    if time_limit is not None:
        summary.extra["time_limit_s"] = time_limit
    numeric = all(sim.variable_type(r) != "String" for r in prepared.record)
    try:
        writer = ResultsWriter(out_dir, prepared.record, numeric=numeric, keep=_analysis_names(scenario))
    except ResultsWriteError as exc:
        summary.status, summary.message = "write_failed", str(exc)
        return _write_summary(summary, out_dir)
    drawer = _figure_process() if figures else None     # imports matplotlib while the run goes on

    show = (not quiet) and (sys.stderr.isatty() if progress is None else progress)
    bar = None
    if show:
        from tqdm import tqdm

        bar = tqdm(total=n_steps, unit="step", unit_scale=True, desc=scenario.name, leave=False, mininterval=0.3)

    wall0 = time.perf_counter()
    state = {}

    def hard_stop(stop):
        """An FMU did not return in time: write what there is and end the process."""
        loop = state["loop"]
        try:
            writer.flush()
        except ResultsWriteError:
            pass
        _finish(summary, loop, prepared, stop.status, time.perf_counter() - wall0, None, spectrum=False)
        summary.message += (f"; an FMU call did not return within {stop.grace:g} s: ended without terminating "
                            f"the instances")
        outcome = _write_summary(summary, out_dir)
        for inst in list(sim.instances.values()):
            shutil.rmtree(getattr(inst, "dir", ""), ignore_errors=True)
        finish_removals(timeout=2.0)    # earlier instances' folders (a study worker's earlier points)
        try:
            sys.stderr.write(f"pptc run {scenario.name}: {summary.status}: {summary.message}\n")
            sys.stderr.flush()
        except (OSError, ValueError):
            pass
        os._exit(outcome.exit_code)

    failure = None
    with _Stop(grace, time_limit, hard_stop) as stop:
        loop = state["loop"] = _Loop(prepared, writer, stop, n_steps, bar)
        writer.start_flushing()             # rows before a hung FMU call reach the file
        try:
            try:
                with sim:                   # instances are terminated and freed when this block is left
                    sim.initialize(experiment)
                    write_provenance(out_dir, scenario, sim, command)    # scenario as run, parameters, versions
                    sim.run(experiment, loop.observer)
            except FmuCallError as exc:
                failure = exc
            except KeyboardInterrupt:
                stop.reason, stop.status = stop.reason or "SIGINT", stop.status or "interrupted"
            stop.done()
            wall = time.perf_counter() - wall0
            writer.stop_flushing()
            try:
                writer.flush()
            except ResultsWriteError as exc:
                loop.write_error = exc
            if writer.error is not None and loop.write_error is None:
                loop.write_error = writer.error     # met by the flush thread after the last row
        finally:
            writer.stop_flushing()
            writer.close()
            if bar is not None:
                bar.close()
        stop.in_loop = False
        _finish(summary, loop, prepared, stop.status if stop.requested else None, wall, failure)
        outcome = _write_summary(summary, out_dir)
        if figures and summary.rows > 1 and summary.status not in ("interrupted", "write_failed", "timed_out") \
                and outcome.exit_code != 5:
            try:
                columns = _columns(writer, scenario, summary.rows)
                written = _figures(out_dir, columns, scenario, summary.as_dict()["violation_time"], drawer)
                summary.figures = [p.name for p in written]
            except KeyboardInterrupt:
                summary.status = "interrupted"
                summary.message = f"{stop.reason or 'SIGINT'} while the figures were drawn (the run itself " \
                                  f"ended {outcome.status} at t = {summary.t_end} s)"
            except Exception as exc:  # noqa: BLE001 - figures are a by-product; the results stand
                summary.extra["figures_error"] = f"{type(exc).__name__}: {exc}"
            outcome = _write_summary(summary, out_dir)
    if drawer is not None:
        drawer.close()
    return outcome


def _finish(summary: RunSummary, loop: _Loop, prepared: PreparedRun, stopped: str | None, wall: float,
            failure: FmuCallError | None, spectrum: bool = True) -> None:
    """Fill the summary from the loop's state at the end of a run."""
    scenario, sim, log = prepared.scenario, prepared.sim, prepared.log
    status, message = "ok", ""
    if failure is not None:
        status, message = "error", str(failure)
        if _bound_violated(sim, scenario):
            status = "bound_violated"
    elif loop.write_error is not None:
        status, message = "write_failed", str(loop.write_error)
    elif loop.bad_connection is not None:
        name, value, t = loop.bad_connection
        status, message = "error", f"{name} is {value} at t = {t:.9g} s: a connected variable must be finite"
    elif sim.termination is not None:
        status, message = "terminated", str(sim.termination)
    elif stopped is not None:
        status = stopped
        what = loop.stop.reason
        message = f"{what} at t = {loop.t:.9g} s" if loop.t is not None else what
        if stopped == "timed_out":
            message = f"the time limit of {loop.stop.time_limit:g} s was reached at t = " \
                      f"{loop.t if loop.t is not None else scenario.start:.9g} s"
    t_end = loop.t
    duration = (t_end - scenario.start) if t_end is not None else 0.0
    columns = {}
    if spectrum and loop.writer.rows and any(a.signals.get("v") for a in scenario.analysis):
        try:
            columns, stride = _read_back(summary, loop.writer, [a.signals["v"] for a in scenario.analysis
                                                                if a.signals.get("v")])
        except OSError:
            columns, stride = {}, 1
    else:
        stride = 1
    for metrics, spec in zip(loop.loops, scenario.analysis):
        v = columns.get(spec.signals.get("v"))
        s = metrics.summary(duration, v, scenario.step * scenario.decimation * stride, spec.min_frequency_hz)
        s["violation_time"] = t_end if status == "bound_violated" and _loop_violated(sim, spec) else None
        summary.set_loop(metrics.label, s)
    summary.status, summary.message = status, message
    summary.t_end, summary.steps, summary.wall_s = t_end, sim.steps_done, wall
    summary.failed_instance = failure.instance if failure else (loop.bad_connection[0].partition(".")[0]
                                                                if loop.bad_connection else None)
    summary.failed_call = failure.function if failure else None
    summary.failed_at_initialization = failure is not None and (failure.function in INIT_CALLS or not sim.initialized)
    summary.fmu_messages = [str(r) for r in log.errors()]
    summary.rows = loop.writer.rows
    summary.non_finite = dict(loop.non_finite)


def _read_back(summary, writer: ResultsWriter, names):
    """Columns ``names`` of the run: kept by the writer, or read back from results.csv."""
    columns = writer.kept_columns(names)
    if columns is not None:
        return columns, 1
    columns, stride = read_columns(writer.path, names, writer.rows)
    if stride > 1:
        summary.extra["readback_stride"] = stride
    return columns, stride


def _write_summary(summary: RunSummary, out_dir: Path) -> RunOutcome:
    """summary.json; if it cannot be written, the run's status becomes write_failed."""
    try:
        summary.write(out_dir)
    except OSError as exc:
        summary.extra["write_error"] = f"cannot write {out_dir}/summary.json: {exc.strerror or exc}"
        code = 5
        return RunOutcome("write_failed", code, out_dir, summary.as_dict())
    return RunOutcome(summary.status, summary.exit_code, out_dir, summary.as_dict())


def _analysis_names(scenario: Scenario) -> list[str]:
    """The recorded variables the analysis loops name (what the figures and metrics read)."""
    names = []
    for a in scenario.analysis:
        for value in a.signals.values():
            names += value if isinstance(value, list) else [value] if isinstance(value, str) else []
    return list(dict.fromkeys(names))


def _columns(writer: ResultsWriter, scenario: Scenario, rows: int) -> dict:
    """The analysis columns for the figures: kept by the writer, or read back from results.csv."""
    names = _analysis_names(scenario)
    columns = writer.kept_columns(names)
    if columns is None:
        columns, _ = read_columns(writer.path, names, rows)
    return columns


def _figure_process():
    """The children that draw the figures (:class:`pptc.figures.FigureProcesses`), started now."""
    from ..figures.children import FigureProcesses, default_children

    return FigureProcesses(default_children())


def _figures(out_dir, columns, scenario, violation_time, drawer=None):
    from ..figures.run_figures import write_figures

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
    """A one-screen summary of a run (:meth:`pptc.summary.RunSummary.text`)."""
    return _text_summary(outcome.summary, outcome.out_dir)
