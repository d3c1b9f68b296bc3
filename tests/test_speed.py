"""The fast paths give what the plain ones give: row formatting, fewer reads, the figure child, reused workers."""

import csv
import io
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pptc.build import VARIANTS
from pptc.master import algorithm
from pptc.results import ResultsWriter
from pptc.rowformat import format_rows
from pptc.run import prepare_run, run_scenario
from pptc.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
BUILTIN = [v.name for v in VARIANTS]

values = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-2**31, 2**31 - 1),
                   st.sampled_from([0.0, -0.0, 1e-5, 1e-4, 1e15, 1e16, 123456789012345678.0, 5e-324]))


def _csv(rows):
    f = io.StringIO()
    w = csv.writer(f, lineterminator="\n")
    for row in rows:
        w.writerow(row)
    return f.getvalue()


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(values, values, values), max_size=20))
def test_chunked_rows_are_the_csv_modules_bytes(rows):
    assert format_rows(rows) == _csv(rows)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(values, values, values), max_size=1200))
def test_the_numeric_writer_writes_the_csv_writers_bytes(tmp_path_factory, rows):
    """ResultsWriter with numeric=True (chunks of format_rows) against numeric=False (the csv module)."""
    out = tmp_path_factory.mktemp("w")
    for kind, numeric in (("fast", True), ("plain", False)):
        (out / kind).mkdir()
        w = ResultsWriter(out / kind, ["a", "b"], numeric=numeric)
        for row in rows:
            w.add(row)
        w.flush()
        w.close()
    assert (out / "fast" / "results.csv").read_bytes() == (out / "plain" / "results.csv").read_bytes()
    assert (out / "plain" / "results.csv").read_text() == _csv([("time", "a", "b")] + rows)


def test_weight_norms_join_the_law_read(built_fmus):
    """Example 1: the controller's weight norms (no feedthrough) are read with v, not in a call of their own."""
    prepared = prepare_run(load_scenario(SCENARIOS / "example1.toml", BUILTIN), lambda *_: None)
    stages = [(s.kind, s.instance, s.variables) for s in algorithm._fewer_reads(prepared.sim.plan.stages)]
    law = ["v", "yr", "e1", "zeta1", "omega", "band_lower", "band_upper", "bound_ratio", "z2", "z3", "status"]
    assert stages == [("get", "plant", ["x1", "x2", "x3"]), ("set", "controller", ["x1", "x2", "x3"]),
                      ("get", "controller", law + ["theta1_norm", "theta2_norm", "theta3_norm"]),
                      ("set", "plant", ["v"]), ("get", "plant", ["aleph"])]


@pytest.mark.parametrize("name", ["example1", "example2"])
def test_fast_paths_write_the_plain_paths_bytes(tmp_path, built_fmus, monkeypatch, name):
    """2 s of the example with every fast path, and with the per-call plan and the csv module."""
    scenario = load_scenario(SCENARIOS / f"{name}.toml", BUILTIN).with_overrides(stop=2.0)
    for folder in ("fast", "plain"):
        (tmp_path / folder).mkdir()
    fast = run_scenario(scenario, tmp_path / "fast", quiet=True, figures=False)
    monkeypatch.setattr(algorithm, "_fewer_reads", lambda stages: stages)
    monkeypatch.setattr("pptc.run.ResultsWriter", lambda out, names, numeric: ResultsWriter(out, names, False))
    plain = run_scenario(scenario, tmp_path / "plain", quiet=True, figures=False)
    assert (tmp_path / "fast" / "results.csv").read_bytes() == (tmp_path / "plain" / "results.csv").read_bytes()
    assert fast.summary["loops"] == plain.summary["loops"]
    assert math.isfinite(fast.summary["max_bound_ratio"])


def test_figures_from_the_child_process_are_the_same_bytes(tmp_path):
    from types import SimpleNamespace

    from pptc.figures import FigureProcess, write_figures

    t = np.linspace(0.0, 4.0, 401)
    columns = {"time": t, "p.y": np.sin(t), "c.yr": np.sin(t) + 0.01, "c.v": np.cos(3 * t), "p.aleph": np.tanh(t)}
    loop = SimpleNamespace(label="L", signals={"y": "p.y", "yr": "c.yr", "v": "c.v", "aleph": "p.aleph"})
    (tmp_path / "here").mkdir()
    (tmp_path / "child").mkdir()
    here = write_figures(tmp_path / "here", columns, [loop])
    child = FigureProcess().draw(tmp_path / "child", columns, [loop])
    assert [p.name for p in child] == [p.name for p in here] == ["tracking.png", "v_aleph.png", "hysteresis_loop.png"]
    for a, b in zip(here, child):
        assert a.read_bytes() == b.read_bytes()


def test_a_worker_runs_points_like_subprocesses_and_is_replaced_after_a_failure(tmp_path, built_fmus):
    import subprocess
    import sys

    from pptc.sweep_worker import Worker

    scenario = str(SCENARIOS / "example2.toml")
    argv = lambda out, *extra: ["run", scenario, "--out", str(tmp_path / out), "--quiet", "--no-figures",  # noqa
                                "--stop", "0.5", *extra]
    worker = Worker()
    try:
        first = worker.run(argv("a"))
        pid = worker._proc.pid
        second = worker.run(argv("b", "--set", "plant.iota=2.0"))
        assert (first.returncode, second.returncode) == (0, 0) and worker._proc.pid == pid     # reused
        refused = worker.run(argv("c", "--set", "plant.nosuch=1"))
        assert refused.returncode == 2 and "nosuch" in refused.stderr and worker._proc is None  # ended
        again = worker.run(argv("d"))
        assert again.returncode == 0 and worker._proc.pid != pid
    finally:
        worker.close()
    plain = subprocess.run([sys.executable, "-m", "pptc.cli"] + argv("e", "--set", "plant.nosuch=1"),
                           capture_output=True, text=True)
    assert (plain.returncode, plain.stderr.strip().splitlines()[-1]) == (2, refused.stderr.strip().splitlines()[-1])
    assert (tmp_path / "a" / "results.csv").read_bytes() == (tmp_path / "d" / "results.csv").read_bytes()


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(values, values, values), max_size=300))
def test_numpy_readback_equals_the_csv_readback(tmp_path_factory, rows):
    """read_columns' numpy path (pptc.results._read_numeric_columns) gives the csv module path's arrays."""
    import pptc.results as results

    out = tmp_path_factory.mktemp("r")
    w = ResultsWriter(out, ["a", "b"], numeric=True)
    for row in rows:
        w.add(row)
    w.flush()
    w.close()
    fast, _ = results.read_columns(out / "results.csv", ["a", "b"], len(rows))
    slow = results._read_csv_columns(out / "results.csv", ["a", "b"], 1)
    if rows:
        assert set(fast) == set(slow) == {"time", "a", "b"}
    for name in fast:
        want = np.array([float(r[["time", "a", "b"].index(name)]) for r in rows], dtype=float)
        assert np.array_equal(fast[name], want, equal_nan=True)
