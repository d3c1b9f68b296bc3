"""Ctrl-C (SIGINT to the process group) and SIGTERM during ``pptc tune``: exit 130, one line, no
worker's traceback, no worker left; the generations evaluated are kept (journal.jsonl, designs.csv),
and the same command resumes the search to the bytes of an uninterrupted search of the same seed."""

import csv
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from waiting import wait_for

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"

# 24 designs x 64 draws of 20 s a generation: two chunks or more, so the two workers both run
TUNING = f'''name = "signals"
scenario = "{SCENARIOS / 'example2.toml'}"
seed = 5
[run]
stop = 20.0
decimation = 10
[[tune]]
parameter = "controller.k1"
low = 0.5
high = 50.0
scale = "log"
[[tune]]
parameter = ["controller.r1", "controller.r2"]
low = 0.05
high = 5.0
scale = "log"
[objective]
rms_e1_last_10s = 1.0
max_abs_v = 1e-4
[robustness]
samples = 64
seed = 2
[[robustness.axis]]
parameter = "plant.iota"
low = 0.7
high = 1.3
relative = true
[budget]
evaluations = 216
population = 24
'''

OUTPUTS = ("tuned.toml", "designs.csv", "best.csv")


def _command(tuning: Path) -> list:
    # --out relative to the process's folder: the same command line (tuned.toml's first line) in every run
    return [sys.executable, "-m", "pptc.cli", "tune", str(tuning), "--out", "out", "--workers", "2", "--no-check",
            "--no-figures", "--quiet"]


def _session_members(sid: int) -> list:
    """Live processes of session ``sid`` (Linux /proc), zombies excluded."""
    members = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == sid and fields[0] != "Z":
            members.append(int(stat.parent.name))
    return members


def _journal_batches(path: Path) -> int:
    try:
        return max(0, path.read_bytes().count(b"\n") - 1)
    except OSError:
        return 0


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """The files of the search run from start to end without a signal."""
    folder = tmp_path_factory.mktemp("uninterrupted")
    tuning = folder / "signals.toml"
    tuning.write_text(TUNING)
    done = subprocess.run(_command(tuning), cwd=folder, capture_output=True, text=True, timeout=600)
    assert done.returncode in (0, 3), done.stderr
    return tuning, folder / "out", done.returncode


def _children(pid: int) -> list:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


@pytest.mark.parametrize("how", ["SIGINT to the group", "SIGTERM to the group", "SIGTERM to the parent",
                                 "SIGKILL to a worker"])
def test_a_signal_during_a_tune_keeps_its_generations_and_the_same_command_resumes_it(tmp_path, uninterrupted,
                                                                                       how):
    tuning, reference, code = uninterrupted
    work = tmp_path / "work"
    work.mkdir()
    out = work / "out"
    proc = subprocess.Popen(_command(tuning), cwd=work, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                            start_new_session=True)
    wait_for(lambda: _journal_batches(out / "journal.jsonl") >= 3, "the baseline and two generations journaled",
             timeout=300, proc=proc)
    assert len(_session_members(proc.pid)) >= 3           # the tune and its two workers
    if how == "SIGINT to the group":
        os.killpg(proc.pid, signal.SIGINT)                # as Ctrl-C in a terminal
    elif how == "SIGTERM to the group":
        os.killpg(proc.pid, signal.SIGTERM)
    elif how == "SIGTERM to the parent":
        os.kill(proc.pid, signal.SIGTERM)                 # the tune alone: it must end its workers
    else:
        os.kill(_children(proc.pid)[0], signal.SIGKILL)   # a worker dies (out of memory ...): the tune stops
    _, err = proc.communicate(timeout=120)
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith("warning: ")]
    assert "Traceback" not in err and len(lines) == 1, err
    assert "journal.jsonl" in lines[0] and "resumes" in lines[0]
    if how == "SIGKILL to a worker":
        assert proc.returncode == 4 and "worker process" in lines[0] and "exit code -9" in lines[0], err
    else:
        assert proc.returncode == 130 and "interrupted" in lines[0], err
    wait_for(lambda: _session_members(proc.pid) == [], "no worker left running", timeout=10)
    with open(out / "designs.csv") as f:
        kept = list(csv.DictReader(f))
    assert kept and (how == "SIGKILL to a worker" or f"({len(kept)} designs)" in lines[0])
    with open(reference / "designs.csv") as f:
        assert kept == list(csv.DictReader(f))[:len(kept)]        # what was kept is the search's own start
    assert not (out / "tune.json").exists()
    again = subprocess.run(_command(tuning), cwd=work, capture_output=True, text=True, timeout=600)
    assert again.returncode == code, again.stderr
    for name in OUTPUTS:
        assert (out / name).read_bytes() == (reference / name).read_bytes(), name
    summary = json.loads((out / "tune.json").read_text())
    assert summary["resumed"]["designs"] >= len(kept) and not summary["resumed"]["set_aside"]
