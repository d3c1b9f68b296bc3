"""The figures drawn by the drawing child (pptc.figures.drawing_child) are write_figures' own, byte
for byte, whatever happens to the child; behaviour only, seen from outside."""

import json
import os
import signal
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from pptc.fmubuild import BUILTIN_NAMES
from pptc.cli import main
from pptc.config.scenario import load_scenario
from pptc.figures import drawing_child
from pptc.figures.drawing_child import DrawingChild
from pptc.figures.run_figures import write_figures
from pptc.results.runfolder import load_run
from waiting import wait_for, wait_for_signal

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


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


def _here(folder, columns, loops, **kwargs):
    folder.mkdir()
    return write_figures(folder, columns, loops, **kwargs)


def _same(here, there):
    assert [p.name for p in there] == [p.name for p in here]
    for a, b in zip(here, there):
        assert a.read_bytes() == b.read_bytes(), a.name


@pytest.fixture
def not_here(monkeypatch):
    """Drawing in this process fails the test: whatever is drawn, the child drew."""
    def refuse(*args, **kwargs):
        raise AssertionError("drawn in this process")
    monkeypatch.setattr(drawing_child, "write_figures", refuse)


def _members(session: int) -> list[int]:
    """Live processes of session ``session`` (Linux /proc), zombies excluded."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == session and fields[0] != "Z":
            found.append(int(stat.parent.name))
    return found


def _ignores(pid: int, sig: int) -> bool:
    """Whether process ``pid`` ignores signal ``sig`` (Linux /proc: SigIgn)."""
    status = Path(f"/proc/{pid}/status").read_text()
    ignored = int(next(line for line in status.splitlines() if line.startswith("SigIgn:")).split()[1], 16)
    return bool(ignored & (1 << (sig - 1)))


@pytest.mark.parametrize("loops, processes", [(1, 1), (1, 2), (2, 2)])
def test_the_childs_figures_are_write_figures_bytes(tmp_path, monkeypatch, not_here, loops, processes):
    """One loop or two (with errors_compared), drawn by the child alone or by it and a fork."""
    columns, analysis = _loops(loops)
    here = _here(tmp_path / "here", columns, analysis, violation_time=3.5)
    monkeypatch.setattr(drawing_child, "drawing_processes", lambda: processes)
    (tmp_path / "child").mkdir()
    there = DrawingChild().draw(tmp_path / "child", columns, analysis, violation_time=3.5)
    _same(here, there)
    assert len(there) == (6 if loops == 1 else 13)


def test_the_child_draws_the_figures_and_format_asked_for(tmp_path, not_here):
    columns, analysis = _loops(1)
    here = _here(tmp_path / "here", columns, analysis, only=["states", "tracking"])
    (tmp_path / "child").mkdir()
    _same(here, DrawingChild().draw(tmp_path / "child", columns, analysis, only=["states", "tracking"]))
    (tmp_path / "svg").mkdir()          # (an SVG holds its date: the names, not the bytes)
    there = DrawingChild().draw(tmp_path / "svg", columns, analysis, fmt="svg", only=["states", "tracking"])
    assert [p.name for p in there] == ["tracking.svg", "states.svg"] and all(p.stat().st_size > 5000 for p in there)


@pytest.mark.parametrize("fault", ["cannot start", "dies", "hangs"])
def test_a_child_that_fails_has_its_figures_drawn_here(tmp_path, monkeypatch, fault):
    columns, analysis = _loops(1)
    here = _here(tmp_path / "here", columns, analysis)
    if fault == "cannot start":
        def no_process(*args, **kwargs):
            raise OSError("no more processes")
        monkeypatch.setattr(drawing_child.subprocess, "Popen", no_process)
    child = DrawingChild()
    if fault == "dies":
        os.kill(child.pid, signal.SIGKILL) if child.running else None
        wait_for(lambda: not child.running, "the killed child to be gone")
    elif fault == "hangs":
        monkeypatch.setattr(drawing_child, "DRAW_TIMEOUT_S", 1.0)
        os.kill(child.pid, signal.SIGSTOP)
    (tmp_path / "child").mkdir()
    started = time.monotonic()
    _same(here, child.draw(tmp_path / "child", columns, analysis))
    assert time.monotonic() - started < 60
    assert not child.running


def test_an_error_in_the_child_is_raised_as_the_in_process_call_raises_it(tmp_path):
    columns, analysis = _loops(1)
    del columns["p0.x2"]            # states: a column missing
    with pytest.raises(KeyError) as here:
        write_figures(tmp_path, {k: v for k, v in columns.items() if k != "time"}, analysis)
    with pytest.raises(KeyError) as there:
        DrawingChild().draw(tmp_path, {k: v for k, v in columns.items() if k != "time"}, analysis)
    assert str(there.value) == str(here.value)


def test_the_child_ignores_sigint_and_leaves_nothing_behind_on_close(tmp_path, not_here):
    """In a session of its own, a terminal's Ctrl-C never reaches the child; one sent to it is ignored."""
    columns, analysis = _loops(1)
    child = DrawingChild()
    session = child.pid
    assert os.getsid(session) == session != os.getsid(0)
    wait_for(lambda: _ignores(session, signal.SIGINT), "the child past its first line (SIGINT ignored)")
    os.kill(session, signal.SIGINT)
    assert child.running
    (tmp_path / "child").mkdir()
    # drawn by the child (not_here), so the SIGINT left it alive
    assert len(child.draw(tmp_path / "child", columns, analysis)) == 6
    idle = DrawingChild()
    session = idle.pid
    idle.close()
    assert not idle.running and not _members(session)


def test_a_ctrl_c_while_the_child_draws_ends_it_and_its_fork(tmp_path, monkeypatch):
    columns, analysis = _loops(2)
    monkeypatch.setattr(drawing_child, "drawing_processes", lambda: 2)
    child = DrawingChild()
    session = child.pid
    threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT)).start()
    with pytest.raises(KeyboardInterrupt):
        child.draw(tmp_path, columns, analysis)
        wait_for_signal("the timer's SIGINT (the child drew faster than the timer)")
    wait_for(lambda: not _members(session), "the child and its fork to be gone", timeout=10)


def test_a_run_draws_the_in_process_bytes(tmp_path, built_fmus):
    """Example 3 (two loops and errors_compared): the run's figures are write_figures' of its results.csv."""
    out = tmp_path / "run"
    assert main(["run", str(SCENARIOS / "example3.toml"), "--stop", "1", "--out", str(out), "--quiet"]) == 0
    run = load_run(out)
    assert len(run.summary["figures"]) == 13
    here = tmp_path / "here"
    here.mkdir()
    (here / "provenance.json").write_bytes((out / "provenance.json").read_bytes())
    scenario = load_scenario(SCENARIOS / "example3.toml", BUILTIN_NAMES)
    written = write_figures(here, {"time": run.time, **run.variables}, scenario.analysis)
    assert run.summary["figures"] == [p.name for p in written]
    for p in written:
        assert p.read_bytes() == (out / p.name).read_bytes(), p.name


def test_a_signal_while_the_child_draws_ends_the_run_130_and_the_child(tmp_path, built_fmus, monkeypatch):
    """The child is stopped (SIGSTOP) so that the run waits for its figures; a Ctrl-C then ends the
    run as interrupted and kills the child's whole process group."""
    sessions = []
    real = DrawingChild.__init__

    def spy(self):
        real(self)
        sessions.append(self.pid)
        os.kill(self.pid, signal.SIGSTOP)
        threading.Timer(4.0, os.kill, (os.getpid(), signal.SIGINT)).start()     # the run itself takes ~1 s
    monkeypatch.setattr(DrawingChild, "__init__", spy)
    out = tmp_path / "r"
    code = main(["run", str(SCENARIOS / "example1.toml"), "--out", str(out), "--quiet", "--stop", "0.5"])
    s = json.loads((out / "summary.json").read_text())
    assert code == 130 and s["status"] == "interrupted" and "figures" in s["message"]
    assert sessions
    wait_for(lambda: not _members(sessions[0]), "the child's process group to be gone", timeout=10)
