"""A second ``pptc tune`` or ``pptc sweep`` into a folder another one is writing: refused in one
line (exit 2) before it writes anything, and the first one's result is its own."""

import csv
import fcntl
import json
import os
import subprocess
import sys
from pathlib import Path

from waiting import wait_for

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"

TUNING = f'''name = "busy"
scenario = "{SCENARIOS / 'example2.toml'}"
seed = SEED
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
samples = 32
seed = 2
[[robustness.axis]]
parameter = "plant.iota"
low = 0.7
high = 1.3
relative = true
[budget]
evaluations = 600
population = 6
'''

STUDY = f'''name = "busy"
scenario = "{SCENARIOS / 'example2.toml'}"
[run]
stop = 20.0
decimation = 10
engine = "batch"
[[montecarlo]]
name = "draws"
samples = SAMPLES
seed = SEED
[[montecarlo.axis]]
parameter = "plant.iota"
low = 0.7
high = 1.3
relative = true
'''


def locked(folder: Path) -> bool:
    """Another process holds the folder's lock (a probe: taken and released at once when free)."""
    try:
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)
    return False


def _start(*args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "pptc.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _second_copy_is_refused(first: subprocess.Popen, second_args, out: Path, command: str) -> tuple:
    wait_for(lambda: locked(out), f"the first pptc {command} holds the folder", timeout=120, proc=first)
    second = _start(*second_args)
    _, err = second.communicate(timeout=120)
    assert second.returncode == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and f"another pptc {command} is writing there now" in lines[0] and str(out) in lines[0]
    assert "Traceback" not in err
    assert first.poll() is None, "the first copy ended before the second was refused: the test proves nothing"
    outs = first.communicate(timeout=300)
    return first.returncode, outs


def test_a_second_tune_into_the_same_folder_is_refused_and_the_first_result_stands(tmp_path):
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text(TUNING.replace("SEED", "5"))
    b.write_text(TUNING.replace("SEED", "6"))
    out = tmp_path / "out"
    first = _start("tune", str(a), "--out", str(out), "--workers", "1", "--no-check", "--no-figures", "--quiet")
    code, (_, err) = _second_copy_is_refused(
        first, ("tune", str(b), "--out", str(out), "--workers", "1", "--no-check", "--no-figures", "--quiet"),
        out, "tune")
    assert code == 0, err
    summary = json.loads((out / "tune.json").read_text())
    assert summary["seed"] == 5 and summary["tune"] == str(a)
    assert f"tuning file {a} (seed 5)" in (out / "tuned.toml").read_text()
    with open(out / "designs.csv") as f:
        assert len(list(csv.DictReader(f))) == summary["evaluations"]


def test_a_second_sweep_into_the_same_folder_is_refused_and_the_first_table_stands(tmp_path):
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text(STUDY.replace("SAMPLES", "3000").replace("SEED", "1"))
    b.write_text(STUDY.replace("SAMPLES", "7").replace("SEED", "2"))
    out = tmp_path / "out"
    first = _start("sweep", str(a), "--out", str(out), "--workers", "1", "--no-figures", "--quiet")
    code, (_, err) = _second_copy_is_refused(
        first, ("sweep", str(b), "--out", str(out), "--workers", "1", "--no-figures", "--quiet"), out, "sweep")
    assert code == 0, err
    with open(out / "points.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3000 and all(r["block"] == "draws" for r in rows)
