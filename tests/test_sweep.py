"""pptc sweep: points, skipping, failures, Dask against local (--find-max-step: test_max_step.py)."""

import csv
import json
import os
from pathlib import Path

import pytest

from pptc.fmubuild import VARIANTS
from pptc.cli import main
from pptc.config.study import load_study
from waiting import wait_for

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
BUILTIN = [v.name for v in VARIANTS]

STUDY = f"""
name = "small"
scenario = "{SCENARIOS / 'example2.toml'}"
[run]
stop = 0.5
decimation = 10
[[sweep]]
name = "iota"
[[sweep.axis]]
parameter = "plant.iota"
values = [0.05, 0.75, 1.25]      # 0.05 x nominal is below Lambda: that point must fail, cleanly
relative = true
[[sweep]]
name = "m-sigma"
[[sweep.axis]]
parameter = "controller.m"
values = [1, 3]
[[sweep.axis]]
parameter = ["controller.sigma1", "controller.sigma2"]
values = [0.01, 1.0]
[[montecarlo]]
name = "mc"
samples = 2
seed = 3
[[montecarlo.axis]]
parameter = "step"
low = 1e-3
high = 2e-3
"""


def _table(path):
    with open(path) as f:
        return list(csv.DictReader(f))


@pytest.fixture
def study_file(tmp_path):
    path = tmp_path / "small.toml"
    path.write_text(STUDY)
    return path


def test_points_of_a_study(study_file):
    study = load_study(study_file, BUILTIN)
    points = study.points(lambda p: {"plant.iota": 3.1635, "step": 1e-3}[p])
    assert len(points) == 3 + 4 + 2
    assert [p.parameters for p in points[:3]] == [{"plant.iota": 0.05 * 3.1635}, {"plant.iota": 0.75 * 3.1635},
                                                  {"plant.iota": 1.25 * 3.1635}]
    assert points[3].parameters == {"controller.m": 1, "controller.sigma1": 0.01, "controller.sigma2": 0.01}
    assert all(1e-3 <= p.step <= 2e-3 for p in points[7:])
    assert len({p.id for p in points}) == len(points)
    again = load_study(study_file, BUILTIN).points(lambda p: {"plant.iota": 3.1635, "step": 1e-3}[p])
    assert [p.id for p in again] == [p.id for p in points]          # reproducible (seeded draws, stable ids)


@pytest.mark.xdist_group("small_sweep")       # the tests that share the sweep of STUDY (swept)
def test_local_sweep_records_failures_and_skips_done_points(tmp_path, study_file, swept):
    import shutil

    code, done = swept(STUDY, "--workers", "2")
    assert code == 0
    out = tmp_path / "out"
    shutil.copytree(done, out)              # the shared sweep is only read: the rerun below goes to a copy
    # the workers (two, plus one started again after the failed point) have ended: none is left running
    assert not _children_running(os.getpid(), "pptc.cli.worker")
    rows = _table(out / "points.csv")
    assert len(rows) == 9
    bad = rows[0]
    assert bad["status"] == "error" and "iota must be > Lambda" in bad["message"] and bad["funnel_held"] == "False"
    assert all(r["status"] == "ok" and r["funnel_held"] == "True" for r in rows[1:3])
    assert all(r["exit_code"] in ("0", "2") for r in rows), [r["exit_code"] for r in rows]   # no crash
    assert {"plant.iota (x nominal)", "set plant.iota", "controller.m", "step", "max_bound_ratio",
            "rms_e1_last_10s", "v_dominant_frequency_hz"} <= set(rows[0])
    for png in ("funnel_iota.png", "funnel_m-sigma.png", "funnel_mc.png", "max_bound_ratio_distribution.png"):
        assert (out / png).stat().st_size > 5000, png
    assert not list((out / "points").glob("*/results.csv"))        # only summaries kept by default
    stamps = {p: p.stat().st_mtime_ns for p in (out / "points").glob("*/summary.json")}
    assert main(["sweep", str(study_file), "--out", str(out), "--quiet"]) == 0
    assert {p: p.stat().st_mtime_ns for p in (out / "points").glob("*/summary.json")} == stamps   # nothing re-run
    assert _table(out / "points.csv") == rows


@pytest.mark.xdist_group("small_sweep")
def test_dask_cluster_gives_the_same_table(tmp_path, study_file, swept):
    from dask.distributed import LocalCluster

    code, local = swept(STUDY, "--workers", "2")
    remote = tmp_path / "dask"
    assert code == 0
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        assert main(["sweep", str(study_file), "--scheduler", cluster.scheduler_address, "--out", str(remote),
                     "--quiet", "--no-figures"]) == 0

    def strip(rows):
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]

    assert strip(_table(local / "points.csv")) == strip(_table(remote / "points.csv"))


@pytest.mark.parametrize("text, words", [
    ('scenario = "nope.toml"\n', ["nope.toml", "no such file"]),
    ('scenarioo = "x.toml"\n', ["scenarioo", "did you mean 'scenario'"]),
    (f'scenario = "{SCENARIOS / "example2.toml"}"\n[[sweep]]\n[[sweep.axis]]\nparameter = "plant.iota"\n',
     ["sweep[0].axis[0].from", "is required"]),
    (f'scenario = "{SCENARIOS / "example2.toml"}"\n[[montecarlo]]\nsamples = 0\n[[montecarlo.axis]]\n'
     f'parameter = "plant.iota"\nlow = 1\nhigh = 2\n', ["montecarlo[0].samples", "positive integer"]),
    (f'scenario = "{SCENARIOS / "example2.toml"}"\n[run]\nstep = -1.0\n', ["step", "must be > 0"]),
])
def test_bad_studies_are_one_line_errors(tmp_path, capsys, text, words):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    for w in words:
        assert w in err, (w, err)


@pytest.mark.parametrize("status", ["interrupted", "write_failed"])
@pytest.mark.xdist_group("small_sweep")
def test_interrupted_points_are_run_again(tmp_path, study_file, swept, status):
    """An interrupted point, and one whose results were not written (a full disk), run again."""
    import shutil

    code, done = swept(STUDY, "--workers", "2")
    assert code == 0
    out = tmp_path / "out"
    shutil.copytree(done, out)              # the shared sweep is only read
    summaries = sorted((out / "points").glob("*/summary.json"))
    victim = summaries[1]
    data = json.loads(victim.read_text())
    victim.write_text(json.dumps({**data, "status": status}))
    others = {p: p.stat().st_mtime_ns for p in summaries if p != victim}
    assert main(["sweep", str(study_file), "--out", str(out), "--quiet", "--no-figures"]) == 0
    assert json.loads(victim.read_text())["status"] in ("ok", "bound_violated", "error")
    assert {p: p.stat().st_mtime_ns for p in others} == others


def _children_running(pid: int, program: str) -> list[int]:
    """Live child processes of ``pid`` whose command line names ``program`` (Linux /proc), zombies excluded."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            cmdline = (stat.parent / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z" and program in cmdline:
            found.append(int(stat.parent.name))
    return found


def _session_members(sid: int) -> list[int]:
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


@pytest.mark.parametrize("how", ["SIGINT to the group", "SIGTERM to the parent"])
def test_ctrl_c_stops_a_sweep_and_a_rerun_resumes(tmp_path, built_fmus, how):
    """Ctrl-C in a terminal (SIGINT to the whole group), or a SIGTERM to the sweep alone (a batch
    system ending the job): exit 130, the finished points kept, no worker left, a rerun resumes."""
    import os
    import signal
    import subprocess
    import sys

    study = tmp_path / "long.toml"
    study.write_text(f"""
name = "long"
scenario = "{SCENARIOS / 'example2.toml'}"
[run]
stop = 4.0
decimation = 100
[[sweep]]
name = "k1"
[[sweep.axis]]
parameter = "controller.k1"
values = [1.6, 1.7, 1.8, 1.9, 2.0, 2.1, 2.2, 2.3, 2.4, 2.5, 2.6, 2.7]
""")
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "pptc.cli", "sweep", str(study), "--workers", "1", "--out",
                             str(out), "--quiet", "--no-figures"], stderr=subprocess.PIPE, text=True,
                            start_new_session=True)

    def finished():     # points/<id>/, not a point's work folder (.<id>.<pid>.<tag>, renamed when complete)
        return [p for p in out.glob("points/*/summary.json") if not p.parent.name.startswith(".")]

    wait_for(lambda: len(finished()) >= 2, "two finished points", timeout=120, proc=proc)
    assert len(_session_members(proc.pid)) >= 2           # the sweep and its worker: the check sees them
    if how == "SIGINT to the group":
        os.killpg(proc.pid, signal.SIGINT)                # as Ctrl-C in a terminal: the whole group
    else:
        os.kill(proc.pid, signal.SIGTERM)                 # the sweep alone: it must stop its workers
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted" in err and "Traceback" not in err
    wait_for(lambda: _session_members(proc.pid) == [], "no worker left running", timeout=10)
    summaries = [json.loads(p.read_text()) for p in out.glob("points/*/summary.json")]
    assert len(summaries) == len(finished())               # no work folder left behind
    assert 2 <= len(summaries) < 12                        # stopped early, finished points kept
    assert all(s["status"] == "ok" and s["exit_code"] == 0 for s in summaries), \
        [(s["status"], s["exit_code"], s["message"]) for s in summaries]      # nothing half-done kept
    assert main(["sweep", str(study), "--out", str(out), "--quiet", "--no-figures"]) == 0
    assert len(_table(out / "points.csv")) == 12
