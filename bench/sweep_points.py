"""A study's cost per point beyond the points' own loop time, this tree against another, side by side.

Usage: python bench/sweep_points.py [--repeat N] [--baseline SRC]

16 points of Example 2 over 0..10 s (the disturbance scale over 16 values) on one worker:
``pptc sweep --workers 1`` in a subprocess. Per point: (the sweep's wall time - the sum of the
points' ``wall_s``) / 16, and the sweep's CPU time (its processes') per point. That share holds
the study's fixed costs too (start-up, the first worker's start, the figures); the same study with
4 points, run alongside, separates them: the marginal cost of a point beyond its loop is the
slope between the two, (beyond16 - beyond4) / 12, and the fixed cost what is left. ``--baseline SRC``
(a source tree, e.g. ``git archive <commit> | tar -x -C SRC``) runs the same study with that
tree first on ``PYTHONPATH``, interleaved; its FMUs are built into a folder of their own.
Medians of N (default 3).
"""

from __future__ import annotations

import argparse
import csv
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
STUDY = """name = "bench-points"
scenario = "{scenario}"
[run]
stop = 10.0
decimation = 10
[[sweep]]
name = "disturbance"
[[sweep.axis]]
parameter = ["plant.d1", "plant.d2"]
values = {values}
relative = true
"""


def _sweep(study: Path, out: Path, src: Path | None, fmu_dir: Path) -> tuple[float, float, float]:
    env = {**os.environ, "PPTC_FMU_DIR": str(fmu_dir)}
    if src is not None:
        env["PYTHONPATH"] = str(src)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "pptc.cli", "sweep", str(study), "--workers", "1", "--out", str(out),
                    "--quiet"], check=True, env=env, cwd=src or ROOT, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    with open(out / "points.csv") as f:
        loops = sum(float(r["wall_s"]) for r in csv.DictReader(f))
    return wall, loops, cpu


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--baseline", type=Path, help="another source tree to compare with")
    args = ap.parse_args(argv)
    n, few = 16, 4
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        study, small = tmp / "study.toml", tmp / "small.toml"
        study.write_text(STUDY.format(scenario=ROOT / "scenarios" / "example2.toml",
                                      values=[round(0.2 * i, 3) for i in range(n)]))
        small.write_text(STUDY.format(scenario=ROOT / "scenarios" / "example2.toml",
                                      values=[round(0.2 * i, 3) for i in range(few)]))
        trees = {"this tree": None} | ({"baseline": args.baseline.resolve()} if args.baseline else {})
        got = {name: [] for name in trees}
        fixed = {name: [] for name in trees}
        for r in range(args.repeat + 1):            # the first round builds the FMUs and is not counted
            for name, src in trees.items():
                tag = name.replace(" ", "-")
                res = _sweep(study, tmp / f"out-{tag}-{r}", src, tmp / f"fmus-{name[:4]}")
                res4 = _sweep(small, tmp / f"out4-{tag}-{r}", src, tmp / f"fmus-{name[:4]}")
                if r:
                    got[name].append(res)
                    fixed[name].append((res, res4))
        for name, runs in got.items():
            beyond = statistics.median((w - lp) / n for w, lp, _ in runs)
            loop = statistics.median(lp / n for _, lp, _ in runs)
            cpu = statistics.median(c / n for _, _, c in runs)
            slope = statistics.median(((w - lp) - (w4 - lp4)) / (n - few) for (w, lp, _), (w4, lp4, _) in fixed[name])
            base = statistics.median((w4 - lp4) - few * (((w - lp) - (w4 - lp4)) / (n - few))
                                     for (w, lp, _), (w4, lp4, _) in fixed[name])
            print(f"{name:10s}: {1e3 * beyond:6.0f} ms per point beyond its loop (loop {1e3 * loop:.0f} ms), "
                  f"CPU {1e3 * cpu:.0f} ms per point; marginal {1e3 * slope:.0f} ms per point beyond its loop, "
                  f"fixed {base:.2f} s per study")
        if args.baseline:
            ratio = statistics.median((w - lp) for w, lp, _ in got["this tree"]) / \
                statistics.median((w - lp) for w, lp, _ in got["baseline"])
            print(f"beyond-loop cost, this tree / baseline: {ratio:.2f}")


if __name__ == "__main__":
    main()
