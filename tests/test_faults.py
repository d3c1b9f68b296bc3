"""Faults, interruptions, output safety and determinism of pptc run."""

import csv
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from pptc.cli import main
from waiting import wait_for

pytestmark = pytest.mark.faults   # fault injection: signals, kills, full disks, hung FMUs

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def _failing_scenario(tmp_path, third_party_fmus, mode):
    text = f"""
connections = [ {{ from = "source.u", to = "bad.u" }}, {{ from = "bad.y", to = "lag.u" }} ]
[experiment]
stop = 1.0
step = 0.01
[instances.source]
fmu = "{third_party_fmus['source']}"
[instances.bad]
fmu = "{third_party_fmus['failing']}"
parameters = {{ fail_at = 0.3, mode = {mode} }}
[instances.lag]
fmu = "{third_party_fmus['lag']}"
"""
    path = tmp_path / f"failing{mode}.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("mode, status_word", [(0, "discard"), (1, "fatal")])
def test_fmu_failure_keeps_the_rows_and_explains_itself(tmp_path, third_party_fmus, capsys, mode, status_word):
    out = tmp_path / "run"
    code = main(["run", str(_failing_scenario(tmp_path, third_party_fmus, mode)), "--out", str(out), "--quiet"])
    assert code == 4
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "error" and s["failed_instance"] == "bad" and s["failed_call"] == "fmi2DoStep"
    assert s["t_end"] == pytest.approx(0.3) and s["steps"] == 30
    assert f"returned {status_word} at t = 0.3 s" in s["message"]
    assert "failing on purpose at t = 0.3" in s["message"]
    assert any("failing on purpose" in m for m in s["fmu_messages"])
    with open(out / "results.csv") as f:
        rows = list(csv.reader(f))
    assert len(rows) == 1 + 31 and float(rows[-1][0]) == pytest.approx(0.3)
    assert "error" in capsys.readouterr().err


def _start(tmp_path, *extra):
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "pptc.cli", "run", str(SCENARIOS / "example1.toml"), "--out",
                             str(out), "--no-figures", *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={**os.environ})
    results = out / "results.csv"
    try:
        wait_for(lambda: results.is_file() and results.stat().st_size > 200_000,     # a few thousand rows
                 "a few thousand rows in results.csv", timeout=120, proc=proc)
    except AssertionError:
        proc.kill()
        raise
    return proc, out


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interruption_keeps_the_rows_and_frees_the_fmus(tmp_path, built_fmus, sig):
    proc, out = _start(tmp_path)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, (stdout, stderr)
    assert "Traceback" not in stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["message"].startswith(sig.name)
    assert 0 < s["t_end"] < 50.0 and s["failed_instance"] is None
    with open(out / "results.csv") as f:
        rows = list(csv.reader(f))
    assert len(rows) - 1 == s["rows"] and float(rows[-1][0]) == pytest.approx(s["t_end"])
    assert not list(out.glob(".*.tmp"))


def test_unwritable_output_folder_is_reported_before_the_run(tmp_path, built_fmus, capsys):
    code = main(["run", str(SCENARIOS / "example1.toml"), "--out", "/proc/pptc-cannot-write-here"])
    err = capsys.readouterr().err
    assert code == 2 and "cannot write to the output folder /proc/pptc-cannot-write-here" in err
    (tmp_path / "file").write_text("")
    assert main(["run", str(SCENARIOS / "example1.toml"), "--out", str(tmp_path / "file")]) == 2
    assert "exists and is not a folder" in capsys.readouterr().err


def test_same_scenario_twice_gives_identical_results(tmp_path, built_fmus):
    for name in ("a", "b"):
        assert main(["run", str(SCENARIOS / "example2.toml"), "--stop", "3", "--out", str(tmp_path / name),
                     "--quiet", "--no-figures"]) == 0
    assert (tmp_path / "a" / "results.csv").read_bytes() == (tmp_path / "b" / "results.csv").read_bytes()
