"""The rows ring and the watcher's recovery, in one process (the real deaths, os._exit,
a segmentation fault and kill -9, are in tests/test_hostile_faults.py).

A writer with a ring that stops between two flushes, as a dead process does, and the watcher's
:func:`~pptc.runner.watcher.finish_dead_run` on what the ring holds: results.csv gets exactly the
bytes an unbroken writer gives for the same rows, and summary.json names the call in the trace.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from pptc.master.calls import FUNCTIONS, STRIDE, call_code
from pptc.results.ring import RowRing, read_ring, row_format
from pptc.results.writer import FLUSH_ROWS, ResultsWriter
from pptc.runner.watcher import finish_dead_run

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
NAMES = ["plant.x1", "controller.status", "plant.flag"]
TYPES = ["Real", "Integer", "Boolean"]


def _rows(n):
    return [(k * 1e-3, math.sin(k) * 10 ** (k % 7 - 3) if k % 50 else float("nan"), k % 3, k % 2) for k in range(n)]


def _meta(out):
    return {"results": str(out / "results.csv"), "out_dir": str(out), "instances": ["plant", "controller"],
            "functions": list(FUNCTIONS), "stride": STRIDE, "start": 0.0, "step": 1e-3, "pid": 1,
            "summary": {"scenario": "s", "status": "ok", "message": "", "rows": 0}}


@pytest.mark.parametrize("n", [1, 7, FLUSH_ROWS - 1, FLUSH_ROWS, FLUSH_ROWS + 3, 3 * FLUSH_ROWS + 250])
def test_the_rows_a_dead_writer_held_are_recovered_byte_for_byte(tmp_path, n):
    (tmp_path / "ref").mkdir()
    (tmp_path / "dead").mkdir()
    reference = ResultsWriter(tmp_path / "ref", NAMES, numeric=True)
    for row in _rows(n):
        reference.add(row)
    reference.flush()
    reference.close()
    ring = RowRing(row_format(TYPES), _meta(tmp_path / "dead"))
    ring.trace[0], ring.trace[1] = call_code(1, "fmi2DoStep"), n - 1
    dead = ResultsWriter(tmp_path / "dead", NAMES, numeric=True, ring=ring)
    for row in _rows(n):
        dead.add(row)                   # no last flush, no close: the process "dies" here
    held = read_ring(ring.fd)
    assert held["rows_on_disk"] == n - n % FLUSH_ROWS and len(held["rows"]) == n % FLUSH_ROWS
    line = finish_dead_run(held)
    assert (tmp_path / "dead" / "results.csv").read_bytes() == (tmp_path / "ref" / "results.csv").read_bytes()
    s = json.loads((tmp_path / "dead" / "summary.json").read_text())
    assert s["status"] == "error" and s["rows"] == n and s["t_end"] == _rows(n)[-1][0]
    assert (s["failed_instance"], s["failed_call"]) == ("controller", "fmi2DoStep")
    assert s["process_died"]["t"] == pytest.approx((n - 1) * 1e-3) and "controller was in fmi2DoStep" in line
    ring.close()


def test_a_torn_last_write_is_cut_back_before_the_rows_are_appended(tmp_path):
    """A write the process died in the middle of: the file is cut back to its last complete row on
    record, then the held rows follow."""
    (tmp_path / "ref").mkdir()
    reference = ResultsWriter(tmp_path / "ref", NAMES, numeric=True)
    ring = RowRing(row_format(TYPES), _meta(tmp_path))
    dead = ResultsWriter(tmp_path, NAMES, numeric=True, ring=ring)
    for row in _rows(10):
        reference.add(row)
        dead.add(row)
    reference.flush()
    with open(tmp_path / "results.csv", "ab") as f:
        f.write(b"0.009,1.2")           # half a row, not on record
    finish_dead_run(read_ring(ring.fd))
    assert (tmp_path / "results.csv").read_bytes() == (tmp_path / "ref" / "results.csv").read_bytes()
    ring.close()


def test_no_call_in_the_trace_is_said_so(tmp_path):
    ring = RowRing(row_format(TYPES), _meta(tmp_path))
    ResultsWriter(tmp_path, NAMES, numeric=True, ring=ring)
    line = finish_dead_run(read_ring(ring.fd))
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["failed_instance"] is None and "in the master's own code" in line and s["rows"] == 0
    assert s["t_end"] is None
    ring.close()


def test_string_columns_keep_no_rows_but_the_trace():
    assert row_format(["Real", "String"]) is None
    ring = RowRing(None, {"results": "", "start": 0.0, "step": 1.0, "instances": []})
    assert not ring.keeps_rows
    ring.trace[0] = 5
    assert read_ring(ring.fd)["code"] == 5 and read_ring(ring.fd)["rows"] == []
    ring.close()


def test_a_run_that_ends_itself_leaves_the_watcher_nothing_to_do(tmp_path, built_fmus):
    """A whole run with the watch on: its watcher ends without touching summary.json (the run set
    the ring's state before it let the watcher go)."""
    import dataclasses

    from pptc.fmubuild import BUILTIN_NAMES
    from pptc.config.scenario import load_scenario
    from pptc.runner import run_in_folder

    scenario = dataclasses.replace(load_scenario(SCENARIOS / "example1.toml", BUILTIN_NAMES), stop=0.05)
    outcome = run_in_folder(scenario, tmp_path / "r", figures=False, quiet=True, watch=True)
    assert outcome.status == "ok"
    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert s["status"] == "ok" and "process_died" not in s and s["rows"] == 51


def test_the_watcher_reads_the_ring_header_as_the_ring_writes_it():
    """The watcher script checks the ring's state without importing pptc.results (numpy): its two
    constants are the ring's."""
    from pptc.results import ring
    from pptc.runner import watcher

    assert (ring.H_MAGIC, ring.H_STATE) == (0, 1)
    assert watcher.MAGIC == ring.MAGIC and watcher.RUNNING_STATE == ring.RUNNING


def test_the_watcher_script_starts_on_the_standard_library_alone():
    """Started as a file with -P it imports no pptc module until a run has died (a normal run's end
    does not wait for numpy's import)."""
    import subprocess
    import sys

    from pptc.runner.deathwatch import WATCHER

    code = (f"import runpy, sys; sys.argv = ['w']; g = runpy.run_path({str(WATCHER)!r}); "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('pptc', 'numpy', 'fmpy')))")
    done = subprocess.run([sys.executable, "-P", "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and done.stdout.strip() == "[]", done.stderr
