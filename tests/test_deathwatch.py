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


# -- what the watcher says when results.csv or the folder is not the run's any more ---------------------
def _dead_writer(out: Path, n: int):
    """A run folder whose writer recorded ``n`` rows and died, with the descriptor and identity the
    watch takes at the start: (ring, dir_fd, identity)."""
    import os

    out.mkdir(exist_ok=True)
    ring = RowRing(row_format(TYPES), _meta(out))
    dead = ResultsWriter(out, NAMES, numeric=True, ring=ring)
    dir_fd = os.open(out, os.O_RDONLY | os.O_DIRECTORY)
    st = os.stat(out / "results.csv")
    for row in _rows(n):
        dead.add(row)
    return ring, dir_fd, (st.st_dev, st.st_ino)


def _as_link(out: Path, tmp_path: Path):
    (out / "results.csv").unlink()
    (tmp_path / "elsewhere.csv").write_text("someone else's\n")
    (out / "results.csv").symlink_to(tmp_path / "elsewhere.csv")


def _replaced(out: Path, tmp_path: Path):
    (out / "results.csv").unlink()
    (out / "results.csv").write_text("someone else's\n")


REPLACEMENTS = {
    "link": (_as_link, "is a symbolic link"),
    "missing": (lambda out, tmp_path: (out / "results.csv").unlink(), "is missing"),
    "renamed": (lambda out, tmp_path: (out / "results.csv").rename(out / "old.csv"), "is missing"),
    "another-file": (_replaced, "not the run's own file"),
}


@pytest.mark.parametrize("how", sorted(REPLACEMENTS))
def test_a_results_file_that_is_not_the_runs_own_is_said_so_and_left_alone(tmp_path, how):
    import os

    out = tmp_path / "run"
    n = FLUSH_ROWS + 17
    ring, dir_fd, identity = _dead_writer(out, n)
    change, words = REPLACEMENTS[how]
    change(out, tmp_path)
    before = {p.name: p.read_bytes() for p in tmp_path.rglob("*.csv") if p.is_file()}
    line = finish_dead_run(read_ring(ring.fd), dir_fd, identity)
    os.close(dir_fd)
    assert {p.name: p.read_bytes() for p in tmp_path.rglob("*.csv") if p.is_file()} == before   # nothing written
    s = json.loads((out / "summary.json").read_text())
    assert words in s["message"] and words in line and f"{n} rows were recorded" in s["message"]
    assert "are in results.csv" not in s["message"] and "they are not in it" in s["message"]
    assert s["rows"] == 0 and s["rows_recorded"] == n and s["results_problem"]
    assert not (out / "summary.json").is_symlink()
    ring.close()


def test_a_folder_moved_and_replaced_gets_its_summary_in_the_runs_own_folder(tmp_path):
    import os

    out = tmp_path / "run"
    n = 2 * FLUSH_ROWS + 5
    ring, dir_fd, identity = _dead_writer(out, n)
    out.rename(tmp_path / "moved")
    out.mkdir()
    (out / "results.csv").write_text("a new run's\n")
    line = finish_dead_run(read_ring(ring.fd), dir_fd, identity)
    os.close(dir_fd)
    assert (out / "results.csv").read_text() == "a new run's\n" and not (out / "summary.json").exists()
    s = json.loads((tmp_path / "moved" / "summary.json").read_text())
    assert s["rows"] == n and len((tmp_path / "moved" / "results.csv").read_text().splitlines()) == n + 1
    assert s["t_end"] == _rows(n)[-1][0]
    assert "moved or replaced" in s["message"] and str(tmp_path / "moved") in s["message"]
    assert "the run's own folder" in line
    ring.close()


def test_a_folder_removed_is_said_so(tmp_path):
    import os
    import shutil

    out = tmp_path / "run"
    ring, dir_fd, identity = _dead_writer(out, 10)
    shutil.rmtree(out)
    line = finish_dead_run(read_ring(ring.fd), dir_fd, identity)
    os.close(dir_fd)
    assert "10 rows were recorded" in line and "could not be written" in line and not out.exists()
    ring.close()
