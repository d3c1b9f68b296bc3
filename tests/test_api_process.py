"""pptc.run changes nothing of the process that calls it: no signal handler, no wakeup fd, no exit.
Ctrl-C in it raises KeyboardInterrupt once the rows are flushed and the summary says interrupted;
a time limit returns a result that says timed_out; an FMU that hangs is left, the process lives."""

import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import pptc
from pptc.errors import InputError, PptcError, RunInterrupted

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
HANDLED = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT, signal.SIGUSR1, signal.SIGCHLD)

pytestmark = pytest.mark.faults


def _signal_state():
    fd = signal.set_wakeup_fd(-1)
    signal.set_wakeup_fd(fd)
    return {s: signal.getsignal(s) for s in HANDLED}, fd


def test_a_run_changes_no_signal_handler_and_no_wakeup_fd(built_fmus):
    before = _signal_state()
    seen, done = [], threading.Event()

    def watch():                        # what the handlers are while the run goes on
        while not done.is_set():
            seen.append({s: signal.getsignal(s) for s in HANDLED})
            time.sleep(0.005)       # the sampling period (nothing is waited for)
    watcher = threading.Thread(target=watch)
    watcher.start()
    try:
        result = pptc.run(SCENARIOS / "example1.toml", stop=2)
    finally:
        done.set()
        watcher.join()
    assert result.status == "ok"
    assert _signal_state() == before
    assert len(seen) > 5 and all(handlers == before[0] for handlers in seen)


def _script(tmp_path, body: str) -> Path:
    script = tmp_path / "script.py"
    script.write_text("import os, signal, sys, threading, time\nimport pptc\nfrom pptc.errors import RunInterrupted\n"
                      + body)
    return script


def _ctrl_c_when_rows(results: Path, rows: int) -> str:
    """Script text: SIGINT to itself once ``results`` holds ``rows`` rows (the loop is running: on a
    busy machine the imports alone may take longer than any fixed delay)."""
    return f"""
def _interrupt():
    while True:
        try:
            with open({str(results)!r}) as fh:
                if fh.read().count("\\n") > {rows}:
                    break
        except OSError:
            pass
        time.sleep(0.02)        # a poll: the rows are the event waited for
    os.kill(os.getpid(), signal.SIGINT)
threading.Thread(target=_interrupt, daemon=True).start()
"""


def test_ctrl_c_in_a_run_raises_keyboard_interrupt_after_the_rows_and_the_summary(tmp_path, built_fmus):
    out = tmp_path / "run"
    script = _script(tmp_path, _ctrl_c_when_rows(out / "results.csv", 100) + f"""
try:
    pptc.run({str(SCENARIOS / 'example1.toml')!r}, out={str(out)!r}, figures=False)
    print("finished")
except KeyboardInterrupt as exc:
    r = exc.result
    print("interrupted", type(exc).__name__, r.status, r.exit_code, len(r.time), r.summary["rows"], flush=True)
print("alive", flush=True)
""")
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = done.stdout.split("\n")
    word, kind, status, code, rows, summary_rows = lines[0].split()
    assert (word, kind, status, code) == ("interrupted", "RunInterrupted", "interrupted", "130") and lines[1] == "alive"
    assert int(rows) == int(summary_rows) > 0
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["message"].startswith("SIGINT at t = ")
    assert len((out / "results.csv").read_text().splitlines()) == s["rows"] + 1
    assert issubclass(RunInterrupted, KeyboardInterrupt) and not issubclass(RunInterrupted, PptcError)


def _hung(tmp_path, third_party_fmus) -> Path:
    """A scenario whose FMU sleeps in doStep from t = 0.2 s on (tests/fmus_for_tests/pptc_test_hostile.py)."""
    path = tmp_path / "hung.toml"
    path.write_text(f"""connections = [ {{ from = "src.u", to = "bad.u" }}, {{ from = "bad.y", to = "lag.u" }} ]
[experiment]
stop = 100.0
step = 0.01
[instances.src]
fmu = "{third_party_fmus['source']}"
[instances.bad]
fmu = "{third_party_fmus['hostile']}"
parameters = {{ mode = 3, at = 0.2 }}
[instances.lag]
fmu = "{third_party_fmus['lag']}"
""")
    return path


def test_ctrl_c_with_a_hung_fmu_leaves_the_fmu_and_the_process_goes_on(tmp_path, third_party_fmus):
    out = tmp_path / "run"
    script = _script(tmp_path, _ctrl_c_when_rows(out / "results.csv", 20) + f"""
started = time.monotonic()
try:
    pptc.run({str(_hung(tmp_path, third_party_fmus))!r}, out={str(out)!r})
except KeyboardInterrupt as exc:
    print("interrupted", exc.result.status, round(time.monotonic() - started), flush=True)
print("alive", flush=True)
""")
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    first, second = done.stdout.split("\n")[:2]
    assert first.split()[:2] == ["interrupted", "interrupted"] and int(first.split()[2]) < 15 and second == "alive"
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted" and "did not return" in s["message"] and s["rows"] >= 20


def test_a_time_limit_returns_a_timed_out_result(tmp_path, third_party_fmus):
    started = time.monotonic()
    result = pptc.run(_hung(tmp_path, third_party_fmus), time_limit=1)
    assert result.status == "timed_out" and result.exit_code == 6 and "time limit" in result.summary["message"]
    assert time.monotonic() - started < 20 and len(result.time) >= 20


@pytest.mark.parametrize("kwargs, key", [({"set": {1: 1}}, "1"), ({"set": [("a.b", 1)]}, "set"),
                                         ({"stop": "10"}, "stop"), ({"step": float("nan")}, "step"),
                                         ({"decimation": 1.5}, "decimation"), ({"out": 3}, "out"),
                                         ({"time_limit": -1}, "time_limit"), ({"figures": "yes"}, "figures"),
                                         ({"order": "gauss"}, "--order")])
def test_bad_arguments_are_input_errors_naming_the_argument(built_fmus, kwargs, key):
    with pytest.raises(InputError) as info:
        pptc.run(SCENARIOS / "example1.toml", **kwargs)
    assert key in str(info.value) and "\n" not in str(info.value)


def test_an_fmu_folder_that_cannot_be_written_is_an_input_error(tmp_path, monkeypatch):
    """PPTC_FMU_DIR below a file (no user, root included, can make that folder)."""
    (tmp_path / "file").write_text("x")
    monkeypatch.setenv("PPTC_FMU_DIR", str(tmp_path / "file" / "fmus"))
    with pytest.raises(InputError, match="cannot write the FMUs to .*file/fmus: Not a directory"):
        pptc.run(SCENARIOS / "example1.toml", stop=0.1)


@pytest.mark.parametrize("run_dir", [3, None, b"/tmp", "a\0b"])
def test_load_run_of_something_that_is_not_a_path_is_an_input_error(run_dir):
    """``load_run(3)`` was a TypeError: the API raises PptcError only."""
    with pytest.raises(InputError, match="^run_dir: must be a path"):
        pptc.load_run(run_dir)


def test_a_deleted_working_folder_is_an_input_error(tmp_path, built_fmus, monkeypatch):
    """A deleted working folder was a FileNotFoundError from fmpy."""
    gone = tmp_path / "gone"
    gone.mkdir()
    monkeypatch.chdir(gone)
    gone.rmdir()
    with pytest.raises(InputError, match="working folder cannot be used"):
        pptc.run(SCENARIOS / "example1.toml", stop=0.01)


def test_the_package_face(monkeypatch):
    assert set(pptc.__all__) == {"run", "sweep", "tune", "design", "load_run", "load_study", "load_tune", "RunResult",
                                 "StudyResult", "TuneResult", "PptcError", "__version__"}
    assert pptc.sweep.__module__ == pptc.tune.__module__ == pptc.design.__module__ == "pptc.api"
    assert callable(pptc.run) and pptc.run.__module__ == "pptc.api" and not hasattr(pptc.api, "exit")
    assert pptc.studies.__name__ == "pptc.studies" and pptc.errors.PptcError is pptc.PptcError  # sub-packages on demand
    for name in pptc.__all__:
        assert getattr(pptc, name) is not None
