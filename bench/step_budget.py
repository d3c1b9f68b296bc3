"""Per-step budget of Example 1's loop (50,000 steps), this tree against another, side by side.

Usage: python bench/step_budget.py [--repeat N] [--stop T] [--tree SPEC] [--baseline SPEC]

CPU time (``time.process_time``: the machine's load matters less than for wall time) per step of
each part, medians of N interleaved runs, each part measured in a subprocess with the tree first on
``PYTHONPATH``:

- ``loop`` - ``run_scenario`` of example1 without figures (instantiation to the last row, metrics);
- ``controller maths`` - the in-process sampled loop (``pptc.oracle.simulate_sampled``: the same
  plant and controller objects, no FMI) minus the plant's share, measured by replaying the run's v
  through the plant alone (``plant maths``: RK4 with the hysteresis);
- ``rows`` - formatting the 19 recorded values (csv module, or the tree's ``pptc.results.rowformat``);
- ``FMI calls and the master's loop`` - the same run with two trivial pythonfmu FMUs (``bench/floor/``:
  the same variables, connections, recorded values and calls per step, doing no work) through the
  tree's master, minus its rows;
- ``adapters, observer, metrics`` - what is left of the loop.

SPEC: a source folder or a git revision (``git archive REV | tar -x -C tmpdir``, ``bench/trees.py``);
``--tree`` defaults to ``HEAD``, ``--baseline`` to none. Each tree's FMUs are built into a folder of
their own (a first, untimed probe of 1 s); each probe runs with ``PYTHONPATH`` = its tree and the
tree's layout's module names (``pptc.runner.execute`` ..., or ``pptc.run`` ... before ab25b3d).
Whole-command wall time: ``bench/run_example1.py``, ``bench/before_after.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from trees import ROOT, make_tree, new_layout, tree_env  # noqa: E402

PROBE = r"""
import csv, io, json, sys, tempfile, time
from pathlib import Path
stop = float(sys.argv[1]); root = Path(sys.argv[2])
from pptc.fmubuild import VARIANTS
from pptc.oracle import make_case, simulate_sampled
if sys.argv[4] == "new":            # the layout since ab25b3d
    from pptc.config.scenario import load_scenario
    from pptc.runner.execute import run_scenario, prepare_run
    ROWFORMAT = "pptc.results.rowformat"
else:                               # never try one and fall back: the editable install would lend ours
    from pptc.scenario import load_scenario
    from pptc.run import run_scenario, prepare_run
    ROWFORMAT = "pptc.rowformat"
sc = load_scenario(root / "scenarios" / "example1.toml", [v.name for v in VARIANTS]).with_overrides(stop=stop)
prepare_run(sc, lambda *_: None)                       # builds what is missing, outside the timing
out = Path(tempfile.mkdtemp())
c = time.process_time(); o = run_scenario(sc, out, quiet=True, figures=False); loop = time.process_time() - c
steps = o.summary["steps"]
c = time.process_time(); simulate_sampled(make_case("example1"), 1e-3, stop); models = time.process_time() - c
def read_rows(path):
    with open(path) as f:
        r = csv.reader(f); header = next(r)
        return header, [tuple(float(x) if any(ch in x for ch in ".en") else int(x) for x in row) for row in r]
try:
    import importlib
    rowformat = importlib.import_module(ROWFORMAT)
    # an editable install resolves a module the tree lacks from the installed project: not the tree's
    if not Path(rowformat.__file__).resolve().is_relative_to(root.resolve()):
        raise ImportError("the tree has no " + ROWFORMAT)
    format_rows = rowformat.format_rows
    def fmt(rows):
        for i in range(0, len(rows), 500): format_rows(rows[i:i + 500])
except ImportError:
    def fmt(rows):
        w = csv.writer(io.StringIO(), lineterminator="\n").writerow
        for row in rows: w(row)
def fmt_time(rows):
    c = time.process_time(); fmt(rows); return time.process_time() - c
header, rows = read_rows(out / "results.csv")
rf = fmt_time(rows)
# the plant alone, driven by the run's own v (the controller's share is the rest of the sampled loop)
v = [row[header.index("controller.v")] for row in rows]
plant, h = make_case("example1").make_plant(0.0), 1e-3
c = time.process_time()
for k in range(steps):
    plant.set_input(v[k])
    plant.step(k * h, h)
plant_s = time.process_time() - c
# the floor: two trivial FMUs, the same calls and recorded values, through this tree's master
floor_sc = load_scenario(Path(sys.argv[3]), []).with_overrides(stop=stop)
fout = Path(tempfile.mkdtemp())
c = time.process_time(); run_scenario(floor_sc, fout, quiet=True, figures=False); floor = time.process_time() - c
floor -= fmt_time(read_rows(fout / "results.csv")[1])         # its rows (of zeros) are formatted too
us = lambda s: 1e6 * s / steps
print(json.dumps({"loop": us(loop), "controller maths": us(models - plant_s), "plant maths": us(plant_s),
                  "rows": us(rf), "FMI calls and the master's loop": us(floor),
                  "adapters, observer, metrics": us(loop - models - rf - floor)}))
"""


def _probe(src: Path, fmu_dir: Path, stop: float, floor: Path) -> dict:
    env = tree_env(src, fmu_dir, fmu_dir.with_name(fmu_dir.name + "-extract"))
    out = subprocess.run([sys.executable, "-c", PROBE, repr(stop), str(src), str(floor),
                          "new" if new_layout(src) else "old"], env=env,
                         check=True, capture_output=True, text=True, cwd=tempfile.gettempdir()).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--stop", type=float, default=50.0)
    ap.add_argument("--tree", default="HEAD", help="the tree measured: a folder or git revision (default HEAD)")
    ap.add_argument("--baseline", help="another source folder or git revision")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        specs = {"this tree": args.tree} | ({"baseline": args.baseline} if args.baseline else {})
        trees = {name: make_tree(spec, Path(tmp), f"tree-{name[:4]}")[0] for name, spec in specs.items()}
        from run_example1 import _build_floor

        floor = _build_floor(Path(tmp))
        for name, src in trees.items():       # warm-up, not counted: builds the FMUs, fills the caches
            _probe(src, Path(tmp) / f"fmus-{name[:4]}", 1.0, floor)
        got = {name: [] for name in trees}
        for _ in range(args.repeat):
            for name, src in trees.items():
                got[name].append(_probe(src, Path(tmp) / f"fmus-{name[:4]}", args.stop, floor))
    parts = list(got["this tree"][0])
    names = list(trees)
    print("| part | " + " | ".join(f"{n} (us/step)" for n in names) + (" | ratio |" if len(names) > 1 else " |"))
    print("|---" * (len(names) + 1 + (len(names) > 1)) + "|")
    for part in parts:
        med = [statistics.median(r[part] for r in got[n]) for n in names]
        ratio = f" | {med[0] / med[1]:.2f}" if len(med) > 1 and med[1] else ""
        print(f"| {part} | " + " | ".join(f"{m:.1f}" for m in med) + ratio + " |")


if __name__ == "__main__":
    main()
