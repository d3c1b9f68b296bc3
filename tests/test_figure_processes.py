"""The figures drawn by two child processes (pptc.figures.FigureProcesses) are write_figures' own,
byte for byte, whatever happens to the children."""

import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from pptc.figures import children as figures
from pptc.build import VARIANTS
from pptc.figures.children import FigureProcess, FigureProcesses
from pptc.figures.run_figures import FIGURES, write_figures
from pptc.config.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
BUILTIN = [v.name for v in VARIANTS]


def _loops(n):
    """``n`` loops with every signal, and their columns (1001 rows)."""
    t = np.linspace(0.0, 8.0, 1001)
    columns, loops = {"time": t}, []
    for k in range(n):
        p, c = f"p{k}", f"c{k}"
        columns.update({f"{p}.x1": np.sin(t + k), f"{p}.x2": np.cos(2 * t), f"{p}.x3": np.sin(3 * t) * t,
                        f"{c}.yr": np.sin(t + k) + 0.01, f"{c}.e1": 0.1 * np.sin(7 * t) * np.exp(-t),
                        f"{c}.lo": -np.exp(-t) - 0.05, f"{c}.hi": np.exp(-t) + 0.05, f"{c}.v": np.cos(3 * t + k),
                        f"{p}.aleph": np.tanh(np.cos(3 * t + k)), f"{c}.n1": t, f"{c}.n2": np.sqrt(t)})
        loops.append(SimpleNamespace(label=f"L{k}", signals={
            "y": f"{p}.x1", "yr": f"{c}.yr", "e1": f"{c}.e1", "band_lower": f"{c}.lo", "band_upper": f"{c}.hi",
            "v": f"{c}.v", "aleph": f"{p}.aleph", "states": [f"{p}.x1", f"{p}.x2", f"{p}.x3"],
            "theta_norms": [f"{c}.n1", f"{c}.n2"]}))
    return columns, loops


def _reference(folder, columns, loops, **kwargs):
    folder.mkdir()
    return write_figures(folder, columns, loops, **kwargs)


def _same(here, there):
    assert [p.name for p in there] == [p.name for p in here]
    for a, b in zip(here, there):
        assert a.read_bytes() == b.read_bytes(), a.name


def _procs(drawer):
    return [child._proc for child in drawer._children if child._proc is not None]


def _reaped(procs):
    return all(p.returncode is not None for p in procs)


def _drawn_here(monkeypatch, allowed=True):
    """Record (or forbid) the shares drawn in this process."""
    here = []
    plain = figures.write_figures

    def record(*args, only=None, **kwargs):
        if not allowed:
            raise AssertionError(f"drawn in this process: {only}")
        here.append(only)
        return plain(*args, only=only, **kwargs)
    monkeypatch.setattr(figures, "write_figures", record)
    return here


@pytest.mark.parametrize("n", [1, 2])
def test_figures_from_two_children_are_write_figures_bytes(tmp_path, monkeypatch, n):
    columns, loops = _loops(n)
    here = _reference(tmp_path / "here", columns, loops, violation_time=5.0)
    assert len(here) == (6 if n == 1 else 13)
    assert len(figures._shares(list(FIGURES), loops, 2)) == 2
    drawer = FigureProcesses(2)
    procs = _procs(drawer)
    assert len(procs) == 2
    _drawn_here(monkeypatch, allowed=False)     # both children draw: nothing falls back to this process
    (tmp_path / "children").mkdir()
    _same(here, drawer.draw(tmp_path / "children", columns, loops, violation_time=5.0))
    assert _reaped(procs)


def test_the_children_draw_the_figures_asked_for_in_the_format_asked_for(tmp_path, monkeypatch):
    columns, loops = _loops(2)
    kwargs = {"units": {"p0.x1": "m", "c0.e1": "1"}, "fmt": "pdf", "only": ["states", "errors_compared", "tracking"]}
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "0")        # pdf files carry the date otherwise
    here = _reference(tmp_path / "here", columns, loops, **kwargs)
    assert [p.name for p in here] == ["tracking_L0.pdf", "states_L0.pdf", "tracking_L1.pdf", "states_L1.pdf",
                                      "errors_compared.pdf"]
    _drawn_here(monkeypatch, allowed=False)
    (tmp_path / "children").mkdir()
    _same(here, FigureProcesses(2).draw(tmp_path / "children", columns, loops, **kwargs))


def test_one_figure_wanted_ends_the_idle_child(tmp_path, monkeypatch):
    columns, loops = _loops(1)
    here = _reference(tmp_path / "here", columns, loops, only=["v_aleph"])
    drawer = FigureProcesses(2)
    procs = _procs(drawer)
    _drawn_here(monkeypatch, allowed=False)
    (tmp_path / "children").mkdir()
    _same(here, drawer.draw(tmp_path / "children", columns, loops, only=["v_aleph"]))
    assert _reaped(procs)


def test_each_child_gets_only_the_columns_of_its_figures():
    columns, loops = _loops(2)
    assert set(figures._columns_for(["tracking"], loops, columns)) == {"time", "p0.x1", "c0.yr", "p1.x1", "c1.yr"}
    assert set(figures._columns_for(["v_aleph", "hysteresis_loop"], loops[:1], columns)) == {"time", "c0.v",
                                                                                            "p0.aleph"}
    shares = figures._shares(list(FIGURES), loops, 2)
    assert sorted(sum(shares, [])) == sorted(FIGURES)
    costs = [sum(figures._cost(name, loops) for name in share) for share in shares]
    assert max(costs) < 0.6 * sum(costs)


def _status(pid, key):
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return line.split()[1]
    raise KeyError(key)


def _garbage():
    return subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.buffer.read(); sys.stdout.write('not a pickle')"],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)


@pytest.mark.parametrize("fault", ["dies", "garbage", "cannot start"])
def test_a_child_that_fails_has_its_figures_drawn_here(tmp_path, monkeypatch, fault):
    columns, loops = _loops(1)
    here = _reference(tmp_path / "here", columns, loops)
    if fault == "cannot start":
        def no_process(*args, **kwargs):
            raise OSError("no processes left")
        monkeypatch.setattr(figures.subprocess, "Popen", no_process)
    drawer = FigureProcesses(2)
    monkeypatch.undo()
    procs = _procs(drawer)
    if fault == "dies":
        procs[0].kill()
        procs[0].wait()
    elif fault == "garbage":
        procs[0].kill()
        procs[0].wait()
        drawer._children[0]._proc = _garbage()
        procs = _procs(drawer)
    drawn_here = _drawn_here(monkeypatch)
    (tmp_path / "children").mkdir()
    _same(here, drawer.draw(tmp_path / "children", columns, loops))
    shares = figures._shares(list(FIGURES), loops, 2)
    assert len(shares) == 2
    if fault == "cannot start":         # no child at all: everything here, as one share
        assert drawn_here == figures._shares(list(FIGURES), loops, 1)
    elif fault == "dies":               # ended before the draw: the other child draws everything
        assert drawn_here == []
    else:                               # answers garbage: its share is drawn here
        assert drawn_here == shares[:1]
    assert _reaped(procs)


def test_an_error_in_a_child_is_raised_as_the_in_process_call_raises_it(tmp_path):
    columns, loops = _loops(1)
    missing = tmp_path / "missing"
    with pytest.raises(FileNotFoundError) as in_process:
        write_figures(missing, columns, loops)
    for drawer in (FigureProcess(), FigureProcesses(2)):
        procs = [child._proc for child in getattr(drawer, "_children", [drawer])]
        with pytest.raises(FileNotFoundError) as child:
            drawer.draw(missing, columns, loops)
        assert str(child.value) == str(in_process.value)
        assert _reaped(procs)


def test_an_error_that_does_not_pickle_comes_back_as_its_text():
    answer = figures._answer(__import__("pickle").dumps(("error", b"garbage", "Weird: it broke")))
    assert answer[0] == "error" and isinstance(answer[1], RuntimeError) and str(answer[1]) == "Weird: it broke"
    assert figures._answer(b"") is None and figures._answer(__import__("pickle").dumps(("ok", [1]))) is None


def test_an_interrupted_draw_kills_and_waits_for_every_child(tmp_path, monkeypatch):
    columns, loops = _loops(1)
    drawer = FigureProcesses(2)
    procs = _procs(drawer)
    exchange = FigureProcess._exchange

    def interrupted(self, message):
        if threading.current_thread() is threading.main_thread():
            raise KeyboardInterrupt
        exchange(self, message)
    monkeypatch.setattr(FigureProcess, "_exchange", interrupted)
    (tmp_path / "children").mkdir()
    with pytest.raises(KeyboardInterrupt):
        drawer.draw(tmp_path / "children", columns, loops)
    assert _reaped(procs)


def test_the_children_ignore_sigint_and_end_on_close_or_when_their_stdin_closes(tmp_path, monkeypatch):
    columns, loops = _loops(1)
    here = _reference(tmp_path / "here", columns, loops)
    drawer = FigureProcesses(2)
    procs = _procs(drawer)
    for p in procs:                  # SIGINT (2) in the child's ignored signals: its first line has run
        deadline = time.monotonic() + 60
        while not int(_status(p.pid, "SigIgn"), 16) & (1 << (signal.SIGINT - 1)):
            assert time.monotonic() < deadline
            time.sleep(0.01)
    for p in procs:
        p.send_signal(signal.SIGINT)
    time.sleep(0.2)
    assert [p.poll() for p in procs] == [None, None]
    _drawn_here(monkeypatch, allowed=False)
    (tmp_path / "children").mkdir()
    _same(here, drawer.draw(tmp_path / "children", columns, loops))

    closed = FigureProcesses(2)
    procs = _procs(closed)
    closed.close()
    assert _reaped(procs)

    orphan = FigureProcess()         # the parent going away closes the child's stdin
    orphan._proc.stdin.close()
    assert orphan._proc.wait(timeout=60) is not None
    orphan._proc.stdout.close()


def test_a_run_draws_the_in_process_bytes(tmp_path, built_fmus):
    """example3 (two loops and errors_compared) through pptc.runner.execute, against write_figures here."""
    from pptc.results.writer import read_columns
    from pptc.runner.execute import _analysis_names, run_scenario

    scenario = load_scenario(SCENARIOS / "example3.toml", BUILTIN).with_overrides(stop=1.0)
    out = tmp_path / "run"
    out.mkdir()
    outcome = run_scenario(scenario, out, quiet=True)
    assert outcome.status == "ok" and len(outcome.summary["figures"]) == 13
    here = tmp_path / "here"
    here.mkdir()
    (here / "provenance.json").write_bytes((out / "provenance.json").read_bytes())
    # the columns read back from the file the run wrote (the run drew from the ones it kept)
    columns, _ = read_columns(out / "results.csv", _analysis_names(scenario), outcome.summary["rows"])
    written = write_figures(here, columns, scenario.analysis)
    assert outcome.summary["figures"] == [p.name for p in written]
    for p in written:
        assert p.read_bytes() == (out / p.name).read_bytes(), p.name


def test_a_signal_during_figures_drawn_by_the_children_ends_the_run_130_and_reaps_them(tmp_path, built_fmus,
                                                                                        monkeypatch):
    import json
    import os

    from pptc.cli import main

    exchange = FigureProcess._exchange

    def interrupted(self, message):         # SIGINT while this thread waits for its child's figures
        if threading.current_thread() is threading.main_thread():
            threading.Timer(0.05, os.kill, (os.getpid(), signal.SIGINT)).start()
        exchange(self, message)
    monkeypatch.setattr(FigureProcess, "_exchange", interrupted)
    out = tmp_path / "r"
    scenario = SCENARIOS / "example1.toml"
    procs = []
    real_init = FigureProcess.__init__

    def spy(self, **kwargs):
        real_init(self, **kwargs)
        procs.append(self._proc)
    monkeypatch.setattr(FigureProcess, "__init__", spy)
    monkeypatch.setattr(figures, "default_children", lambda: 2)     # whatever the machine's load
    code = main(["run", str(scenario), "--out", str(out), "--quiet", "--stop", "0.5"])
    s = json.loads((out / "summary.json").read_text())
    assert code == 130 and s["status"] == "interrupted" and "figures" in s["message"]
    assert len(procs) == 2 and _reaped(procs)


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="reads /proc/<pid>/maps")
def test_children_import_matplotlib_one_at_a_time(tmp_path):
    """While the import lock (an flock on pptc/figures.py) is held, a child has not loaded
    matplotlib's compiled extension; once it is released, the child imports and draws."""
    import fcntl

    columns, loops = _loops(1)
    with open(figures.__file__, "rb") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        child = FigureProcess()
        time.sleep(1.5)                 # ample for numpy and pptc.figures.run_figures, not past the lock
        maps = Path(f"/proc/{child._proc.pid}/maps").read_text()
        assert "numpy" in maps and "ft2font" not in maps
    (tmp_path / "here").mkdir()
    here = write_figures(tmp_path / "here", columns, loops, only=["tracking"])
    (tmp_path / "child").mkdir()
    _same(here, child.draw(tmp_path / "child", columns, loops, only=["tracking"]))


def test_a_lock_held_elsewhere_delays_a_child_by_seconds_at_most(tmp_path):
    """The import lock is a hint: a process that holds it for good (a run stopped with Ctrl-Z)
    delays another run's figures by IMPORT_LOCK_WAIT_S, never blocks them."""
    import fcntl

    columns, loops = _loops(1)
    with open(figures.__file__, "rb") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        child = FigureProcess()
        (tmp_path / "child").mkdir()
        t0 = time.monotonic()
        drawn = child.draw(tmp_path / "child", columns, loops, only=["tracking"])
        took = time.monotonic() - t0
    assert [p.name for p in drawn] == ["tracking.png"] and child._proc is None
    assert figures.IMPORT_LOCK_WAIT_S <= took < figures.IMPORT_LOCK_WAIT_S + 20


def test_a_child_that_never_answers_is_killed_and_its_figures_drawn_here(tmp_path, monkeypatch):
    import os

    columns, loops = _loops(1)
    monkeypatch.setattr(figures, "DRAW_TIMEOUT_S", 1.0)
    child = FigureProcess()
    proc = child._proc
    os.kill(proc.pid, signal.SIGSTOP)               # stopped: it reads nothing, answers nothing
    (tmp_path / "child").mkdir()
    (tmp_path / "here").mkdir()
    drawn = child.draw(tmp_path / "child", columns, loops, only=["tracking"])
    _same(write_figures(tmp_path / "here", columns, loops, only=["tracking"]), drawn)
    assert proc.returncode is not None              # killed and reaped


@pytest.mark.parametrize("cores, load, children", [({0}, (0.0, 0, 0), 1), ({0, 1}, (0.5, 0, 0), 2),
                                                   ({0, 1}, (1.9, 0, 0), 2), ({0, 1}, (6.0, 0, 0), 1),
                                                   ({0, 1, 2, 3}, (3.0, 0, 0), 2)])
def test_two_children_only_with_a_core_to_spare(monkeypatch, cores, load, children):
    import os

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: cores, raising=False)
    monkeypatch.setattr(os, "getloadavg", lambda: load)
    assert figures.default_children() == children


def test_on_a_busy_machine_the_helper_child_gives_up_and_the_first_draws_everything(tmp_path, monkeypatch):
    """A helper child that cannot take the import lock in time ends; draw shares the figures among
    the children left (here the first, which waited and went on), nothing is drawn in this process."""
    import fcntl

    columns, loops = _loops(1)
    (tmp_path / "here").mkdir()
    here = write_figures(tmp_path / "here", columns, loops)
    with open(figures.__file__, "rb") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        drawer = FigureProcesses(2)
        helper = drawer._children[1]._proc
        helper.wait(timeout=30)                     # gave up after IMPORT_LOCK_WAIT_S
    _drawn_here(monkeypatch, allowed=False)
    (tmp_path / "children").mkdir()
    _same(here, drawer.draw(tmp_path / "children", columns, loops))
    assert helper.returncode == 0
