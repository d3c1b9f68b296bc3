"""Per-step budget of Example 1's loop (50,000 steps), this tree against another, side by side.

Usage: python bench/step_budget.py [--repeat N] [--stop T] [--baseline SRC]

CPU time (``time.process_time``: the machine's load matters less than for wall time) per step of
each part, medians of N interleaved runs, each part measured in a subprocess with the tree first on
``PYTHONPATH``:

- ``loop`` - ``run_scenario`` of example1 without figures (instantiation to the last row, metrics);
- ``plant and controller maths`` - the in-process sampled loop (``pptc.oracle.simulate_sampled``:
  the same plant and controller objects, no FMI);
- ``rows`` - formatting the 19 recorded values (csv module, or the tree's ``pptc.rowformat``);
- ``FMI, adapters, master, metrics`` - loop minus the two above.

``--baseline SRC``: a source tree (``git archive <commit> | tar -x -C SRC``); its FMUs are built
into a folder of their own. Whole-command wall time: ``bench/run_example1.py``.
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

ROOT = Path(__file__).resolve().parent.parent

PROBE = r"""
import csv, io, json, sys, tempfile, time
from pathlib import Path
stop = float(sys.argv[1]); root = Path(sys.argv[2])
from pptc.build import VARIANTS
from pptc.scenario import load_scenario
from pptc.run import run_scenario, prepare_run
from pptc.oracle import make_case, simulate_sampled
sc = load_scenario(root / "scenarios" / "example1.toml", [v.name for v in VARIANTS]).with_overrides(stop=stop)
prepare_run(sc, lambda *_: None)                       # builds what is missing, outside the timing
out = Path(tempfile.mkdtemp())
c = time.process_time(); o = run_scenario(sc, out, quiet=True, figures=False); loop = time.process_time() - c
steps = o.summary["steps"]
c = time.process_time(); simulate_sampled(make_case("example1"), 1e-3, stop); models = time.process_time() - c
with open(out / "results.csv") as f:
    r = csv.reader(f); next(r)
    rows = [tuple(float(x) if any(ch in x for ch in ".en") else int(x) for x in row) for row in r]
try:
    import pptc.rowformat
    # an editable install resolves a module the tree lacks from the installed project: not the tree's
    if not Path(pptc.rowformat.__file__).resolve().is_relative_to(root.resolve()):
        raise ImportError("the tree has no pptc.rowformat")
    from pptc.rowformat import format_rows
    def fmt(buf):     # str (older trees) or bytes
        for i in range(0, len(rows), 500): format_rows(rows[i:i + 500])
except ImportError:
    def fmt(buf):
        w = csv.writer(buf, lineterminator="\n").writerow
        for row in rows: w(row)
c = time.process_time(); fmt(io.StringIO()); rf = time.process_time() - c
us = lambda s: 1e6 * s / steps
print(json.dumps({"loop": us(loop), "plant and controller maths": us(models), "rows": us(rf),
                  "FMI, adapters, master, metrics": us(loop - models - rf)}))
"""


def _probe(src: Path | None, fmu_dir: Path, stop: float) -> dict:
    env = {**os.environ, "PPTC_FMU_DIR": str(fmu_dir)}
    if src is not None:
        env["PYTHONPATH"] = str(src)
    out = subprocess.run([sys.executable, "-c", PROBE, repr(stop), str(src or ROOT)], env=env, check=True,
                         capture_output=True, text=True, cwd=tempfile.gettempdir()).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--stop", type=float, default=50.0)
    ap.add_argument("--baseline", type=Path)
    args = ap.parse_args(argv)
    trees = {"this tree": None} | ({"baseline": args.baseline.resolve()} if args.baseline else {})
    with tempfile.TemporaryDirectory() as tmp:
        got = {name: [] for name in trees}
        for _ in range(args.repeat):
            for name, src in trees.items():
                got[name].append(_probe(src, Path(tmp) / f"fmus-{name[:4]}", args.stop))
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
