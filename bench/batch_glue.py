"""Where a batch study's time goes around its loop, and what a point keeps in the study's process.

Usage: python bench/batch_glue.py [--samples N] [--stop S] [--repeat R] [--memory] [--tree DIR] [--collector]

The phases of ``pptc sweep`` on ``scenarios/study-montecarlo-example2.toml`` (N points, default
10,000, over S seconds, default 0.067 so that the loop is short and the rest shows), run one after
the other in this process as ``pptc.studies.sweep.run_study`` runs them (the chunks in this process):
the imports, reading the study, checking its parameters against the FMUs (their up-to-date check
included), drawing the points and their ids, their specs, checking and grouping them, the chunks'
run, the rows and points.csv. Wall seconds per phase, medians of R rounds (default 3), each round
in a fresh process (the imports counted), and the seconds the garbage collector's passes took in all
(``gc.callbacks``); ``--collector``: what the imports made frozen (``gc.freeze``) and the thresholds
(50,000, 20, 20), a setting measured and not kept (docs/performance.md). The command itself
overlaps the checking and grouping of all but its first piece of points, and its workers' start,
with the loop (:func:`pptc.studies.batch_run.pieces`); here the phases run one after the other.
``--memory``: the bytes a point keeps in the study's
process (``tracemalloc``: its point, spec and row after the run, and the peak), the figure of
:data:`pptc.studies.check.STUDY_POINT_BYTES`. ``--tree DIR``: the ``pptc`` of another source tree
(``git archive REV | tar -x -C DIR``), its FMUs in ``$PPTC_FMU_DIR``, for a before/after.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHILD = r"""
import gc, json, sys, time, tracemalloc
t0 = time.perf_counter()
collected, began = [0.0], [0.0]
def _passes(phase, info):
    if phase == "start": began[0] = time.perf_counter()
    else: collected[0] += time.perf_counter() - began[0]
gc.callbacks.append(_passes)
from pathlib import Path
from pptc.fmubuild import BUILTIN_NAMES
from pptc.config.study import load_study
from pptc.config.scenario import load_scenario
from pptc.studies.check import check_parameters
from pptc.studies import points as _points
from pptc.studies.points import table_row
from pptc.studies.batch_points import batch_setup, group_points
from pptc.studies.batch_run import run_chunk, point_summary
from pptc.studies.sweep import write_table
from pptc.batch import chunks
if sys.argv[4] == "1":                  # --collector: what the imports made frozen, rarer passes
    gc.freeze()
    gc.set_threshold(50_000, 20, 20)
times = {"imports": time.perf_counter() - t0}
mark = [time.perf_counter()]
def lap(name):
    now = time.perf_counter(); times[name] = now - mark[0]; mark[0] = now
study_file, out, memory = sys.argv[1], Path(sys.argv[2]), sys.argv[3] == "1"
study = load_study(study_file, BUILTIN_NAMES); lap("read the study")
known = check_parameters(study, BUILTIN_NAMES); lap("check its parameters (FMUs)")
scenario = load_scenario(study.scenario_path, BUILTIN_NAMES).with_overrides(order=study.order)
setup = batch_setup(scenario)
if memory:
    tracemalloc.start()
points = study.points(known.nominal); lap("draw the points")
specs = (_points.point_specs(study, points, out) if hasattr(_points, "point_specs") else   # a tree before
         [_points.point_spec(study, p, out) for p in points]); lap("their specs")
problems, refused = group_points(setup, scenario, specs); lap("check and group")
results = [run_chunk(p) for problem in problems for p in chunks(problem, parts=1)]; lap("run (in process)")
by_id, label = {s.id: s for s in specs}, scenario.analysis[0].label
rows = [table_row(by_id[i], point_summary(end, label, wall / len(ends))) for ends, wall in results
        for i, end in ends.items()]; lap("rows")
del problems, results
if memory:
    kept, peak = tracemalloc.get_traced_memory()
    times = {"kept bytes a point": kept / len(points), "peak bytes a point": peak / len(points)}
else:
    write_table(out, rows); lap("points.csv")
    times["(the collector's passes in all)"] = collected[0]
print(json.dumps(times))
"""


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=10_000)
    ap.add_argument("--stop", type=float, default=0.067)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--memory", action="store_true")
    ap.add_argument("--tree", type=Path, default=ROOT)
    ap.add_argument("--collector", action="store_true",
                    help="after the imports gc.freeze() and gc.set_threshold(50000, 20, 20) (not kept: docs/performance.md)")
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="pptc-glue-"))
    text = (ROOT / "scenarios" / "study-montecarlo-example2.toml").read_text()
    text = text.replace('scenario = "example2.toml"', f'scenario = "{ROOT / "scenarios" / "example2.toml"}"')
    text = text.replace("samples = 10000", f"samples = {args.samples}").replace("stop = 10.0", f"stop = {args.stop!r}")
    study = tmp / "study.toml"
    study.write_text(text)
    rounds = []
    try:
        for rnd in range(1 if args.memory else args.repeat):
            out = tmp / f"out-{rnd}"
            out.mkdir()
            done = subprocess.run([sys.executable, "-c", CHILD, str(study), str(out), "1" if args.memory else "0",
                                   "1" if args.collector else "0"],
                                  cwd=args.tree, capture_output=True, text=True, check=True,
                                  env={**os.environ, "PYTHONPATH": str(args.tree)})
            rounds.append(json.loads(done.stdout.strip().splitlines()[-1]))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    for name in rounds[0]:
        values = [r[name] for r in rounds]
        unit = "" if args.memory else " s"
        print(f"{name:32s} {statistics.median(values):10.3f}{unit} ({min(values):.3f}..{max(values):.3f})")
    if not args.memory:
        total = [sum(v for k, v in r.items() if not k.startswith("(")) - r["run (in process)"] for r in rounds]
        print(f"{'all but the run':32s} {statistics.median(total):10.3f} s ({min(total):.3f}..{max(total):.3f})")


if __name__ == "__main__":
    main()
