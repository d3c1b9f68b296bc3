"""The fast paths give what the plain ones give: row formatting, fewer reads, the figure child, reused workers."""

import csv
import io
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pptc.fmubuild import VARIANTS
from pptc.master import algorithm
from pptc.master.schedule import fewer_reads
from pptc.results.writer import ResultsWriter
from pptc.runner.observer import Observer
from pptc.results.rowformat import format_rows
from pptc.runner.execute import prepare_run, run_scenario
from pptc.config.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
BUILTIN = [v.name for v in VARIANTS]

# the edges of the notation rules of pptc.results.rowformat: [1e-5, 1e-4) and one-digit negative exponents
# are where orjson's text is rewritten; 10.00001 holds "0.0000" inside another number
edges = st.sampled_from([0.0, -0.0, 1e-5, -1e-5, 1.2345e-05, 9.999999999999999e-05, 1e-4, 9.99e-06, 1.5e-07, 1e-09,
                         1e-10, 1e15, 1e16, 123456789012345678.0, 5e-324, 10.00001, -100.0001, 1.7976931348623157e308])
finite = st.floats(allow_nan=False, allow_infinity=False)
small = st.floats(min_value=-1e-3, max_value=1e-3)
values = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-2**31, 2**31 - 1), edges)
numbers = st.one_of(finite, small, st.integers(-2**31, 2**31 - 1), edges)


def _csv(rows):
    f = io.StringIO()
    w = csv.writer(f, lineterminator="\n")
    for row in rows:
        w.writerow(row)
    return f.getvalue()


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(values, values, values), max_size=20))
def test_chunked_rows_are_the_csv_modules_bytes(rows):
    assert format_rows(rows) == _csv(rows).encode()


def test_rows_go_through_orjson_here():
    """The fast path is the one tested below (the import-time check passed with this orjson)."""
    from pptc.results import rowformat

    assert rowformat.ORJSON_MATCHES_REPR


@settings(max_examples=400, deadline=None)
@given(st.lists(st.tuples(numbers, numbers, numbers, numbers), min_size=1, max_size=30))
def test_orjson_rows_rewritten_are_the_csv_modules_bytes(rows):
    """Finite numbers only: every chunk takes orjson's path (none falls back to repr)."""
    from pptc.results import rowformat

    text = rowformat.orjson_rows(rows)
    assert text is not None
    assert text == _csv(rows).encode()


@pytest.mark.parametrize("row", [(1.0, float("nan")), (float("-inf"), 2.0), (True, 1.0), (2**70, 1.0)])
def test_what_orjson_would_write_otherwise_goes_through_repr(row):
    from pptc.results import rowformat

    assert rowformat.orjson_rows([row]) is None
    assert rowformat.orjson_rows([(1.0, np.float64(0.5))]) is None     # a type it does not take
    assert format_rows([row]) == _csv([row]).encode()


def test_an_orjson_that_formats_otherwise_is_not_used(monkeypatch):
    """The import-time check: an orjson writing other digits fails it, and rows then go through repr."""
    from pptc.results import rowformat

    real = rowformat.orjson.dumps
    monkeypatch.setattr(rowformat.orjson, "dumps", lambda obj: real(obj).replace(b"e+16", b"e16"))
    assert not rowformat.check_orjson()
    monkeypatch.setattr(rowformat, "ORJSON_MATCHES_REPR", False)
    assert format_rows([(1e16, 1.0)]) == b"1e+16,1.0\n"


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


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(values, values, values), max_size=1300))
def test_kept_columns_are_what_the_file_reads_back(tmp_path_factory, rows):
    """ResultsWriter's columns in memory (figures, spectrum) equal read_columns of the file it wrote."""
    import pptc.results.writer as results

    out = tmp_path_factory.mktemp("k")
    w = ResultsWriter(out, ["a", "b"], numeric=True, keep=["b", "a", "b"])
    for row in rows:
        w.add(row)
    w.flush()
    w.close()
    kept = w.kept_columns(["a", "b"])
    back, _ = results.read_columns(out / "results.csv", ["a", "b"], len(rows))
    assert set(kept) == {"time", "a", "b"}
    for name in kept:
        assert len(kept[name]) == len(rows)
        if rows:
            assert np.array_equal(kept[name], back[name], equal_nan=True)
    assert w.kept_columns(["nosuch"]) is None


def test_a_writer_over_its_memory_budget_keeps_no_columns(tmp_path, monkeypatch):
    import pptc.results.writer as results

    monkeypatch.setattr(results, "KEEP_VALUES", 1000)
    w = ResultsWriter(tmp_path, ["a"], numeric=True, keep=["a"])
    for k in range(499):                        # 499 rows x 2 columns: kept
        w.add((k * 1e-3, float(k)))
    w.flush()
    assert len(w.kept_columns(["a"])["a"]) == 499
    for k in range(499, 1200):                  # past 1000 values: dropped, the file is read back instead
        w.add((k * 1e-3, float(k)))
    w.flush()
    w.close()
    assert w.kept_columns(["a"]) is None
    assert len(results.read_columns(tmp_path / "results.csv", ["a"], 1200)[0]["a"]) == 1200


def test_a_run_over_the_memory_budget_gives_the_same_summary_and_figures(tmp_path, built_fmus, monkeypatch):
    """Example 2 over 3 s with its columns kept, and with the budget too small (read back from the file)."""
    import pptc.results.writer as results

    scenario = load_scenario(SCENARIOS / "example2.toml", BUILTIN).with_overrides(stop=3.0)
    (tmp_path / "kept").mkdir()
    (tmp_path / "back").mkdir()
    reads = []
    monkeypatch.setattr("pptc.runner.outcome.read_columns", lambda *a: reads.append(a) or results.read_columns(*a))
    kept = run_scenario(scenario, tmp_path / "kept", quiet=True)
    assert reads == []                          # figures and spectrum from memory
    monkeypatch.setattr(results, "KEEP_VALUES", 10)
    back = run_scenario(scenario, tmp_path / "back", quiet=True)
    assert len(reads) == 2                      # spectrum and figures read back from the file
    assert kept.status == back.status == "ok"
    assert kept.summary["loops"] == back.summary["loops"]
    assert kept.summary["figures"] == back.summary["figures"] and kept.summary["figures"]
    for name in kept.summary["figures"]:
        assert (tmp_path / "kept" / name).read_bytes() == (tmp_path / "back" / name).read_bytes()


def test_weight_norms_join_the_law_read(built_fmus):
    """Example 1: the controller's weight norms (no feedthrough) are read with v, not in a call of their own."""
    prepared = prepare_run(load_scenario(SCENARIOS / "example1.toml", BUILTIN), lambda *_: None)
    stages = [(s.kind, s.instance, s.variables) for s in fewer_reads(prepared.sim.plan.stages)]
    law = ["v", "yr", "e1", "zeta1", "omega", "band_lower", "band_upper", "bound_ratio", "z2", "z3", "status"]
    assert stages == [("get", "plant", ["x1", "x2", "x3"]), ("set", "controller", ["x1", "x2", "x3"]),
                      ("get", "controller", law + ["theta1_norm", "theta2_norm", "theta3_norm"]),
                      ("set", "plant", ["v"]), ("get", "plant", ["aleph"])]


class _GeneralObserver(Observer):
    """The observer that checks the connected values on their own at every point."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.row_holds_connections = False


@pytest.mark.parametrize("name", ["example1", "example2"])
def test_fast_paths_write_the_plain_paths_bytes(tmp_path, built_fmus, monkeypatch, name):
    """2 s of the example with every fast path, and with the per-call plan and the csv module."""
    scenario = load_scenario(SCENARIOS / f"{name}.toml", BUILTIN).with_overrides(stop=2.0)
    for folder in ("fast", "plain"):
        (tmp_path / folder).mkdir()
    fast = run_scenario(scenario, tmp_path / "fast", quiet=True, figures=False)
    monkeypatch.setattr(algorithm, "fewer_reads", lambda stages: stages)
    monkeypatch.setattr("pptc.runner.execute.Observer", _GeneralObserver)                     # the connections checked on their own
    monkeypatch.setattr("pptc.runner.execute.ResultsWriter", lambda out, names, numeric, keep, ring=None: ResultsWriter(out, names, False, keep))
    plain = run_scenario(scenario, tmp_path / "plain", quiet=True, figures=False)
    assert (tmp_path / "fast" / "results.csv").read_bytes() == (tmp_path / "plain" / "results.csv").read_bytes()
    assert fast.summary["loops"] == plain.summary["loops"]
    assert math.isfinite(fast.summary["max_bound_ratio"])


def test_a_worker_runs_points_as_pptc_run_does_and_is_replaced_after_a_failure(tmp_path, built_fmus):
    import subprocess
    import sys

    from pptc.studies.points import PointSpec
    from pptc.studies.worker import Worker

    scenario = str(SCENARIOS / "example2.toml")

    def point(name, **parameters):
        return PointSpec(name, "b", {}, parameters, 1e-3, 0.5, "gauss-seidel", 1, True, scenario, str(tmp_path / name))

    worker = Worker()
    try:
        first = worker.run(point("a"), tmp_path / "a")
        pid = worker.pid
        second = worker.run(point("b", **{"plant.iota": 2.0}), tmp_path / "b")
        assert (first[0], second[0]) == (0, 0) and worker.pid == pid                  # reused
        refused = worker.run(point("c", **{"plant.nosuch": 1}), tmp_path / "c")
        assert refused[0] == 2 and "nosuch" in refused[1] and worker.pid is None         # ended
        again = worker.run(point("d"), tmp_path / "d")
        assert again[0] == 0 and worker.pid not in (None, pid)
    finally:
        worker.close()
    plain = subprocess.run([sys.executable, "-m", "pptc.cli", "run", scenario, "--out", str(tmp_path / "e"), "--quiet",
                            "--no-figures", "--stop", "0.5", "--set", "plant.nosuch=1"], capture_output=True, text=True)
    assert (plain.returncode, plain.stderr.strip().splitlines()[-1]) == (2, refused[1].strip().splitlines()[-1])
    assert (tmp_path / "a" / "results.csv").read_bytes() == (tmp_path / "d" / "results.csv").read_bytes()


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(values, values, values), max_size=300))
def test_numpy_readback_equals_the_csv_readback(tmp_path_factory, rows):
    """read_columns' numpy path gives the csv module path's arrays."""
    import pptc.results.writer as results

    out = tmp_path_factory.mktemp("r")
    w = ResultsWriter(out, ["a", "b"], numeric=True)
    for row in rows:
        w.add(row)
    w.flush()
    w.close()
    fast, _ = results.read_columns(out / "results.csv", ["a", "b"], len(rows))
    slow, _ = results.read_columns(out / "results.csv", ["a", "b"], len(rows), fast=False)
    if rows:
        assert set(fast) == set(slow) == {"time", "a", "b"}
    for name in fast:
        want = np.array([float(r[["time", "a", "b"].index(name)]) for r in rows], dtype=float)
        assert np.array_equal(fast[name], want, equal_nan=True)
