"""pptc.runner.execute: the Python API, two runs in one process with different parameters."""

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pptc
from pptc.errors import PptcError
from pptc.cli import main

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def _csv(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def test_two_runs_in_one_process_with_different_parameters(tmp_path, built_fmus):
    a = pptc.run(SCENARIOS / "example1.toml", stop=2, set={"controller.k1": 40})
    b = pptc.run(SCENARIOS / "example1.toml", stop=2, step=2e-3, set={"controller.k1": 60})
    assert a.ok and b.ok and a.status == "ok" and a.out_dir is None
    assert a.provenance["parameters"]["controller"]["k1"] == 40.0
    assert b.provenance["parameters"]["controller"]["k1"] == 60.0
    assert len(a.time) == 2001 and len(b.time) == 1001 and b.time[-1] == 2.0
    assert a.summary["max_bound_ratio"] != b.summary["max_bound_ratio"]
    assert a.summary["max_bound_ratio"] == pytest.approx(np.max(a["controller.bound_ratio"]), rel=1e-12)
    # the same numbers as the command line, to the bit
    out = tmp_path / "cli"
    assert main(["run", str(SCENARIOS / "example1.toml"), "--stop", "2", "--set", "controller.k1=40", "--out",
                 str(out), "--quiet", "--no-figures"]) == 0
    header, data = _csv(out / "results.csv")
    assert header[0] == "time" and header[1:] == a.names
    assert np.array_equal(data[:, 0], a.time)
    for j, name in enumerate(header[1:], start=1):
        assert np.array_equal(data[:, j], a[name]), name


def test_run_into_a_folder_with_figures_and_errors(tmp_path, built_fmus):
    r = pptc.run(SCENARIOS / "example2.toml", stop=0.5, out=tmp_path / "r")
    assert r.out_dir == tmp_path / "r" and (r.out_dir / "tracking.png").is_file()
    assert (r.out_dir / "provenance.json").is_file() and (r.out_dir / "scenario.toml").is_file()
    again = pptc.load_run(r.out_dir)
    assert np.array_equal(again["plant.x1"], r["plant.x1"]) and again.summary == r.summary
    with pytest.raises(PptcError, match="--out .*already holds a run"):
        pptc.run(SCENARIOS / "example2.toml", stop=0.5, out=tmp_path / "r")
    with pytest.raises(PptcError, match="no parameter 'k9'"):
        pptc.run(SCENARIOS / "example2.toml", stop=0.5, set={"controller.k9": 1.0})
    with pytest.raises(PptcError, match="step"):
        pptc.run(SCENARIOS / "example2.toml", step=-1)
    with pytest.raises(KeyError, match="controller.e2"):
        r["controller.e2"]
    refused = pptc.run(SCENARIOS / "example2.toml", stop=0.5, set={"plant.iota": 0.1})   # iota <= Lambda
    assert refused.status == "error" and refused.exit_code == 2


def test_dataframe_when_pandas_is_installed(built_fmus):
    pd = pytest.importorskip("pandas")
    r = pptc.run(SCENARIOS / "example2.toml", stop=0.1)
    df = r.to_dataframe()
    assert isinstance(df, pd.DataFrame) and list(df.columns) == r.names and df.index.name == "time"


def test_a_script_leaves_cleanly_without_os_exit(tmp_path, built_fmus):
    """Two runs and a normal interpreter exit: every result is there and the exit code is 0, three
    times out of three (the FMUs' exit-time double free is disabled at build time:
    pptc.fmubuild.unload_hook; tests/test_process_exit.py runs many more such processes)."""
    script = tmp_path / "two_runs.py"
    script.write_text(f"import pptc\n"
                      f"a = pptc.run({str(SCENARIOS / 'example1.toml')!r}, stop=0.3)\n"
                      f"b = pptc.run({str(SCENARIOS / 'example2.toml')!r}, stop=0.3, set={{'plant.iota': 2.5}})\n"
                      f"print(a.status, b.status, flush=True)\n")
    for _ in range(3):
        done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300)
        assert done.stdout.split() == ["ok", "ok"] and done.returncode == 0, done.stderr[-2000:]
