"""Hostile corpus, process side: hung FMUs and signals, kill -9, concurrent writers, a full disk,
closed pipes, NaN and infinity, symbolic links in the run folder."""

import csv
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from pptc.errors import ResultsWriteError

from pptc.cli import main
from waiting import last_time, rows_written, wait_for

pytestmark = pytest.mark.faults   # fault injection: signals, kills, full disks, hung FMUs


def _scenario(tmp_path, third_party_fmus, mode=0, at=0.2, stop=1.0, step=0.01, connect=True, name="s"):
    conn = ('connections = [ { from = "src.u", to = "bad.u" }, { from = "bad.y", to = "lag.u" } ]' if connect
            else 'connections = [ { from = "src.u", to = "bad.u" } ]')
    text = f"""{conn}
[experiment]
stop = {stop}
step = {step}
[instances.src]
fmu = "{third_party_fmus['source']}"
[instances.bad]
fmu = "{third_party_fmus['hostile']}"
parameters = {{ mode = {mode}, at = {at} }}
[instances.lag]
fmu = "{third_party_fmus['lag']}"
"""
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def _start(path, out, *extra):
    return subprocess.Popen([sys.executable, "-m", "pptc.cli", "run", str(path), "--out", str(out), "--no-figures",
                             "--quiet", *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _rows_complete(path: Path):
    """Every row has as many fields as the header and parses; returns the rows."""
    text = path.read_text()
    assert text.endswith("\n")
    rows = list(csv.reader(text.splitlines()))
    for row in rows[1:]:
        assert len(row) == len(rows[0])
        [float(x) for x in row]
    return rows


def _leftovers(pid):
    """Extraction folders process ``pid`` left half made (in the extraction cache) or temporary ones."""
    from pptc.master.extraction import cache_root

    return list(cache_root().glob(f".tmp-{pid}-*")) + list(Path(tempfile.gettempdir()).glob(f"pptc-fmu-{pid}-*"))


def _wait_until_hung(out: Path, at: float, proc) -> None:
    """Until the run's rows up to ``at`` (where the hostile FMU hangs in its step) are in results.csv."""
    wait_for(lambda: last_time(out / "results.csv") == pytest.approx(at), f"the rows up to t = {at} s, then the hang",
             proc=proc)


# -- NaN and infinity -------------------------------------------------------------------------------
@pytest.mark.parametrize("decimation", [1, 3], ids=["every point a row", "every third point"])
@pytest.mark.parametrize("mode, word", [(1, "nan"), (2, "inf")])
def test_a_non_finite_connected_variable_stops_the_run(tmp_path, third_party_fmus, mode, word, decimation):
    """Every point a row of every output (one sum checks the row and the connections) or not (the
    connected values are checked at every point on their own): the same status, message and flag."""
    out = tmp_path / "run"
    code = main(["run", str(_scenario(tmp_path, third_party_fmus, mode)), "--out", str(out), "--quiet", "--no-figures",
                 "--decimation", str(decimation)])
    s = json.loads((out / "summary.json").read_text())
    assert code == 4 and s["status"] == "error"
    assert "bad.y" in s["message"] and word in s["message"] and "t = 0.2" in s["message"]
    assert "bad.y" in s["non_finite"]


@pytest.mark.parametrize("mode, word", [(1, "nan"), (2, "inf")])
def test_a_non_finite_recorded_variable_is_written_and_flagged(tmp_path, third_party_fmus, mode, word):
    out = tmp_path / "run"
    code = main(["run", str(_scenario(tmp_path, third_party_fmus, mode, connect=False)), "--out", str(out), "--quiet",
                 "--no-figures"])
    s = json.loads((out / "summary.json").read_text())
    assert code == 0 and s["status"] == "ok" and s["non_finite"]["bad.y"] == pytest.approx(0.21)
    rows = _rows_complete(out / "results.csv")
    assert rows[-1][rows[0].index("bad.y")] == word


# -- hung FMUs and signals --------------------------------------------------------------------------
@pytest.mark.parametrize("mode", [3, 4], ids=["sleeps", "busy-loops"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_hung_fmu_ends_within_seconds_on_a_signal(tmp_path, third_party_fmus, mode, sig):
    out = tmp_path / "run"
    proc = _start(_scenario(tmp_path, third_party_fmus, mode, stop=100.0), out)
    _wait_until_hung(out, 0.2, proc)
    sent = time.monotonic()
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 130, stderr
    assert time.monotonic() - sent < 15
    assert "Traceback" not in stderr and len(stderr.strip().splitlines()) == 1
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["message"].startswith(sig.name)
    rows = _rows_complete(out / "results.csv")
    assert s["rows"] == len(rows) - 1 >= 20
    assert not _leftovers(proc.pid)


@pytest.mark.parametrize("mode", [3, 4], ids=["sleeps", "busy-loops"])
def test_rows_computed_before_an_fmu_hangs_survive_kill_9(tmp_path, third_party_fmus, mode):
    """The rows of t = 0..0.2 s are computed in milliseconds, then the FMU hangs: they wait for no
    500th row and no next row; the run's flush thread writes them within FLUSH_SECONDS, so a
    kill -9 of the hung process loses none of them."""
    out = tmp_path / "run"
    proc = _start(_scenario(tmp_path, third_party_fmus, mode, stop=100.0), out)
    _wait_until_hung(out, 0.2, proc)
    proc.kill()
    proc.communicate(timeout=30)
    rows = _rows_complete(out / "results.csv")
    assert [float(r[0]) for r in rows[1:]] == pytest.approx([0.01 * k for k in range(21)])


def test_the_time_limit_ends_a_hung_run(tmp_path, third_party_fmus):
    out = tmp_path / "run"
    proc = _start(_scenario(tmp_path, third_party_fmus, 3, stop=100.0), out, "--time-limit", "1")
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 6 and "Traceback" not in stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "timed_out" and "time limit" in s["message"]
    _rows_complete(out / "results.csv")


def test_a_study_point_over_its_time_limit_is_failed_and_the_study_goes_on(tmp_path, third_party_fmus):
    base = _scenario(tmp_path, third_party_fmus, 0, stop=100.0)
    study = tmp_path / "study.toml"
    study.write_text(f'scenario = "{base.name}"\n[run]\nstop = 1.0\ntime_limit = 1.5\n[[sweep]]\n[[sweep.axis]]\n'
                     f'parameter = "bad.mode"\nvalues = [0, 3]\n')
    proc = subprocess.run([sys.executable, "-m", "pptc.cli", "sweep", str(study), "--out", str(tmp_path / "o"),
                           "--no-figures", "--workers", "2", "--quiet"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    with open(tmp_path / "o" / "points.csv") as f:
        rows = list(csv.DictReader(f))
    assert sorted(r["status"] for r in rows) == ["ok", "timed_out"]
    assert not [p for p in (tmp_path / "o" / "points").iterdir() if p.name.startswith(".")]


# -- rows when the process dies -----------------------------------------------------------------
@pytest.mark.parametrize("seed", range(4))
def test_kill_9_at_a_random_point_leaves_complete_rows(tmp_path, third_party_fmus, seed):
    out = tmp_path / "run"
    proc = _start(_scenario(tmp_path, third_party_fmus, 0, stop=1000.0, step=1e-3), out)
    wait_for(lambda: (out / "results.csv").is_file(), "results.csv to appear", proc=proc)
    time.sleep(random.Random(seed).uniform(0.2, 1.5))     # the thing under test: a kill at a random moment
    proc.kill()
    proc.communicate()
    rows = _rows_complete(out / "results.csv")
    assert len(rows) >= 1


@pytest.mark.parametrize("mode", [5, 6], ids=["os._exit", "segfault"])
def test_an_fmu_that_ends_the_process_leaves_complete_rows_and_is_cleaned_up_after(tmp_path, third_party_fmus, mode):
    """The FMU ends the process in fmi2DoStep at t = 0.5 s: every row computed before
    is in results.csv (before, up to the last 0.2 s of rows were lost), and summary.json, written by
    the run's watcher (pptc.runner.deathwatch), names the instance, the call and the time."""
    out = tmp_path / "run"
    proc = _start(_scenario(tmp_path, third_party_fmus, mode, at=0.5, stop=1.0, step=1e-5), out)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode != 0
    # the watcher writes once the process is gone
    wait_for(lambda: (out / "summary.json").is_file(), "the watcher's summary.json", timeout=30)
    rows = _rows_complete(out / "results.csv")
    times = [float(r[0]) for r in rows[1:]]
    assert times == [k * 1e-5 for k in range(50001)]    # t = 0 .. 0.5 s: each point's row, none torn or lost
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "error" and s["rows"] == 50001 and s["t_end"] == times[-1]
    assert (s["failed_instance"], s["failed_call"]) == ("bad", "fmi2DoStep")
    assert s["process_died"]["t"] == pytest.approx(0.5) and "bad was in fmi2DoStep at t = 0.5" in s["message"]
    from pptc.results.runfolder import load_run

    assert load_run(out).status == "error"
    again = tmp_path / "again"
    assert main(["run", str(_scenario(tmp_path, third_party_fmus, 0, name="ok")), "--out", str(again), "--quiet",
                 "--no-figures"]) == 0
    assert not _leftovers(proc.pid)


def test_kill_9_of_a_run_keeps_its_rows_and_gets_a_summary(tmp_path, third_party_fmus):
    """kill -9 of a running ``pptc run``: the watcher appends the rows not yet flushed and writes
    summary.json (status error, the call the trace names), so the folder reads as a run."""
    out = tmp_path / "run"
    proc = _start(_scenario(tmp_path, third_party_fmus, 0, stop=1000.0, step=1e-3), out)
    wait_for(lambda: rows_written(out / "results.csv") >= 2, "rows of the run in results.csv", proc=proc)
    proc.kill()
    proc.communicate()
    wait_for(lambda: (out / "summary.json").is_file(), "the watcher's summary.json", timeout=30)
    rows = _rows_complete(out / "results.csv")
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "error" and s["rows"] == len(rows) - 1 > 1 and "pid" in s["process_died"]
    assert [float(r[0]) for r in rows[1:]] == pytest.approx([k * 1e-3 for k in range(len(rows) - 1)])


def _results_made_a_link(out: Path, tmp_path: Path) -> Path:
    (tmp_path / "other.csv").write_text("not the run's\n")
    (out / "results.csv").unlink()
    (out / "results.csv").symlink_to(tmp_path / "other.csv")
    return out


def _folder_moved_and_replaced(out: Path, tmp_path: Path) -> Path:
    out.rename(tmp_path / "moved")
    out.mkdir()
    return tmp_path / "moved"


@pytest.mark.parametrize("change, words", [(_results_made_a_link, "is a symbolic link"),
                                           (_folder_moved_and_replaced, "moved or replaced")],
                         ids=["results-a-link", "folder-moved"])
def test_kill_9_after_the_folder_changed_says_what_holds(tmp_path, third_party_fmus, change, words):
    """kill -9 of a run whose results.csv became a link, or whose folder was renamed and replaced:
    the watcher writes into the run's own folder, never through the link, and says where the rows are."""
    out = tmp_path / "run"
    proc = _start(_scenario(tmp_path, third_party_fmus, 0, stop=1000.0, step=1e-3), out)
    wait_for(lambda: rows_written(out / "results.csv") >= 2, "rows of the run in results.csv", proc=proc)
    own = change(out, tmp_path)
    proc.kill()
    _, err = proc.communicate()
    wait_for(lambda: (own / "summary.json").is_file(), "the watcher's summary.json", timeout=30)
    s = json.loads((own / "summary.json").read_text())
    assert s["status"] == "error" and words in s["message"] and s["rows_recorded"] >= 2
    if own == out:                                  # the link: nothing written through it, no rows claimed
        assert (tmp_path / "other.csv").read_text() == "not the run's\n" and s["rows"] == 0
        assert "are in results.csv" not in s["message"]
    else:                                           # the run's own folder, moved: its rows completed there
        assert not (out / "summary.json").exists() and not list(out.iterdir())
        assert s["rows"] == len(_rows_complete(own / "results.csv")) - 1 == s["rows_recorded"]


# -- races ------------------------------------------------------------------------------------------
def test_two_runs_into_one_folder_never_mix(tmp_path, third_party_fmus):
    out = tmp_path / "run"
    path = _scenario(tmp_path, third_party_fmus, 3, stop=100.0)
    a = _start(path, out, "--force", "--time-limit", "4")
    b = _start(path, out, "--force", "--time-limit", "4")
    ra, rb = a.communicate(timeout=60), b.communicate(timeout=60)
    codes = sorted([a.returncode, b.returncode])
    assert codes == [2, 6], (ra, rb)
    refused = ra[1] if a.returncode == 2 else rb[1]
    assert "another pptc run is writing there now" in refused and len(refused.strip().splitlines()) == 1
    s = json.loads((out / "summary.json").read_text())
    assert s["rows"] == len(_rows_complete(out / "results.csv")) - 1


# -- output location: symbolic links ----------------------------------------------------------------
def test_a_dangling_results_link_is_not_written_through(tmp_path, third_party_fmus, capsys):
    out = tmp_path / "run"
    out.mkdir()
    target = tmp_path / "elsewhere.csv"
    (out / "results.csv").symlink_to(target)
    path = _scenario(tmp_path, third_party_fmus, 0)
    assert main(["run", str(path), "--out", str(out), "--quiet", "--no-figures"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1 and not target.exists()
    assert main(["run", str(path), "--out", str(out), "--quiet", "--no-figures", "--force"]) == 0
    assert not target.exists() and not (out / "results.csv").is_symlink()


# -- write failures ---------------------------------------------------------------------------------
def test_a_full_disk_is_one_line_exit_5_and_complete_rows(tmp_path, third_party_fmus):
    if shutil.which("unshare") is None:
        pytest.skip("no unshare(1) to mount a small tmpfs")
    probe = subprocess.run(["unshare", "-rm", "sh", "-c", f"mount -t tmpfs -o size=64k tmpfs {tmp_path}"],
                           capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {probe.stderr.strip()}")
    disk = tmp_path / "disk"
    disk.mkdir()
    path = _scenario(tmp_path, third_party_fmus, 0, stop=100.0, step=1e-3)
    script = (f"mount -t tmpfs -o size=96k tmpfs {disk} && {sys.executable} -m pptc.cli run {path} --out {disk}/run "
              f"--quiet --no-figures; code=$?; mkdir -p {tmp_path}/copy; cp -r {disk}/run {tmp_path}/copy/; "
              f"exit $code")
    proc = subprocess.run(["unshare", "-m", "sh", "-c", script], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 5, proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert "write" in proc.stderr
    rows = _rows_complete(tmp_path / "copy" / "run" / "results.csv")
    assert len(rows) > 100


@pytest.mark.parametrize("stdout", ["closed-pipe", "dev-full"])
def test_stdout_that_cannot_be_written_keeps_the_exit_code(tmp_path, third_party_fmus, stdout):
    path = _scenario(tmp_path, third_party_fmus, 0)
    cmd = [sys.executable, "-m", "pptc.cli", "run", str(path), "--out", str(tmp_path / "r"), "--no-figures"]
    if stdout == "dev-full":
        with open("/dev/full", "w") as full:
            proc = subprocess.run(cmd, stdout=full, stderr=subprocess.PIPE, text=True, timeout=120)
        code, err = proc.returncode, proc.stderr
    else:
        p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        p.stdout.close()
        err = p.stderr.read()
        code = p.wait(timeout=120)
    assert code == 0 and "Traceback" not in err


# -- signals outside the loop ---------------------------------------------------------------------
def test_a_signal_while_the_figures_are_drawn_gives_one_status(tmp_path, built_fmus, monkeypatch):
    from pptc.figures.drawing_child import DrawingChild

    def slow_figures(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(5)               # the thing under test: drawing that takes long, interrupted by the signal
        return []
    monkeypatch.setattr(DrawingChild, "draw", slow_figures)
    out = tmp_path / "r"
    scenario = Path(__file__).resolve().parent.parent / "scenarios" / "example1.toml"
    code = main(["run", str(scenario), "--out", str(out), "--quiet", "--stop", "0.5"])
    s = json.loads((out / "summary.json").read_text())
    assert code == 130 and s["status"] == "interrupted" and "figures" in s["message"]


# -- studies: a truncated point summary is run again, not blamed on the study --------------------------
def test_a_truncated_point_summary_is_run_again(tmp_path, third_party_fmus):
    base = _scenario(tmp_path, third_party_fmus, 0)
    study = tmp_path / "study.toml"
    study.write_text(f'scenario = "{base.name}"\n[[sweep]]\n[[sweep.axis]]\nparameter = "bad.at"\nvalues = [0.5]\n')
    cmd = [sys.executable, "-m", "pptc.cli", "sweep", str(study), "--out", str(tmp_path / "o"), "--no-figures",
           "--quiet", "--workers", "1"]
    assert subprocess.run(cmd, capture_output=True, timeout=120).returncode == 0
    (point,) = (tmp_path / "o" / "points").iterdir()
    (point / "summary.json").write_text('{"status": "o')
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads((point / "summary.json").read_text())["status"] == "ok"


def test_a_write_error_met_by_the_flush_thread_fails_the_run(tmp_path, monkeypatch):
    """ResultsWriter's flush thread meets the error (a full disk): the next add raises it, and a
    run that had written its last row already still ends write_failed, not ok."""
    from pptc.results import writer as results

    w = results.ResultsWriter(tmp_path, ["a"], numeric=True)
    real_write = os.write

    def full(fd, data):
        if fd == w.fileno():
            raise OSError(28, "No space left on device")
        return real_write(fd, data)
    monkeypatch.setattr(results.os, "write", full)
    monkeypatch.setattr(results, "FLUSH_SECONDS", 0.05)
    w.start_flushing()
    w.add((0.0, 1.0))
    wait_for(lambda: w.error is not None, "the flush thread to meet the write error", timeout=10)
    w.stop_flushing()
    assert w.error is not None and "No space left" in str(w.error)
    with pytest.raises(ResultsWriteError):
        w.add((0.1, 2.0))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_the_command_loads_is_exit_130_in_one_line(tmp_path, third_party_fmus, sig):
    """A signal that arrives while ``pptc``'s modules load (once a traceback from inside an
    import, or SIGTERM's silent 143) is held back and delivered once the command handles it: exit
    130, one line, no run folder. The child starts with the signal blocked and gets it at once, so
    the signal is certainly pending before the command's own code runs."""
    scenario = _scenario(tmp_path, third_party_fmus)
    out = tmp_path / "never"
    proc = subprocess.Popen([sys.executable, "-m", "pptc.cli", "run", str(scenario), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.pthread_sigmask(signal.SIG_BLOCK, {sig}))
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert stderr == "pptc: interrupted\n" and stdout == ""
    assert not out.exists()


def test_the_command_runs_with_no_signal_blocked(tmp_path, third_party_fmus):
    """What :func:`pptc.cli.process.command` blocks while loading it unblocks: a run's Ctrl-C still
    stops the run with its summary (the worker and drawing processes it starts inherit the mask)."""
    scenario = _scenario(tmp_path, third_party_fmus, mode=0, stop=2000.0, step=0.001)
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "pptc.cli", "run", str(scenario), "--out", str(out), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # rows are flowing: past start-up (a Popen blocks every signal for a moment)
    wait_for(lambda: (out / "results.csv").is_file() and (out / "results.csv").stat().st_size > 10_000,
             "10 kB of rows in results.csv", timeout=120, proc=proc)
    status = Path(f"/proc/{proc.pid}/status").read_text()
    blocked = int(next(line for line in status.splitlines() if line.startswith("SigBlk:")).split()[1], 16)
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=120)
    assert blocked & (1 << (signal.SIGINT - 1)) == 0 and blocked & (1 << (signal.SIGTERM - 1)) == 0
    assert proc.returncode == 130
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"


def test_sigint_to_the_sweep_alone_ends_it_while_a_point_hangs(tmp_path, third_party_fmus):
    """SIGINT sent to ``pptc sweep`` alone (not a terminal's Ctrl-C, which reaches the
    workers too) while a point's FMU hangs: the sweep tells its workers, and ends within 25 s."""
    scenario = _scenario(tmp_path, third_party_fmus, 3, stop=100.0)
    study = tmp_path / "hang.toml"
    study.write_text(f'scenario = "{scenario}"\n[[sweep]]\nname = "at"\n[[sweep.axis]]\nparameter = "bad.at"\n'
                     'values = [0.2, 0.3]\n')
    out = tmp_path / "study"
    proc = subprocess.Popen([sys.executable, "-m", "pptc.cli", "sweep", str(study), "--out", str(out), "--workers", "2",
                             "--quiet", "--no-figures"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        def hung():     # both points' FMUs hang, from t = 0.2 s and 0.3 s on: their rows up to there written
            ends = sorted(last_time(point / "results.csv") or 0.0 for point in (out / "points").glob(".*"))
            return ends == pytest.approx([0.2, 0.3])
        wait_for(hung, "both points hung (their rows up to t = 0.2 s and 0.3 s written)", timeout=90, proc=proc)
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:             # a failed test leaves no sweep (nor its workers) behind
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, stderr
    assert time.monotonic() - sent < 25
    assert "Traceback" not in stderr and "interrupted" in stderr


def test_a_ctrl_c_as_results_csv_starts_flushing_still_writes_the_summary(tmp_path, built_fmus, monkeypatch):
    """The window between taking the run folder and the loop's own Ctrl-C handling (CI hit it under
    load): a KeyboardInterrupt while results.csv starts flushing ends the run as interrupted, with
    summary.json."""
    from pptc.results.writer import ResultsWriter

    def interrupted(self):
        raise KeyboardInterrupt("SIGINT")
    monkeypatch.setattr(ResultsWriter, "start_flushing", interrupted)
    out = tmp_path / "run"
    code = main(["run", str(Path(__file__).resolve().parent.parent / "scenarios" / "example2.toml"), "--stop", "0.1",
                 "--out", str(out), "--quiet", "--no-figures"])
    s = json.loads((out / "summary.json").read_text())
    assert code == 130 and s["status"] == "interrupted" and "before the first communication point" in s["message"]
