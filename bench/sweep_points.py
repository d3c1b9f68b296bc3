"""A study's cost per point beyond the points' own loop time, this tree against another, side by side.

Usage: python bench/sweep_points.py [--repeat N] [--tree SPEC] [--baseline SPEC]

SPEC: a source folder or a git revision (``git archive REV | tar -x -C tmpdir``, ``bench/trees.py``);
``--tree`` defaults to ``HEAD``. Each tree runs with ``cwd`` and ``PYTHONPATH`` = the tree, its own
``PPTC_FMU_DIR`` and ``PPTC_EXTRACT_DIR``; its FMUs are built first, outside the timing.

16 points of Example 2 over 0..10 s (the disturbance scale over 16 values) on one worker:
``pptc sweep --workers 1`` in a subprocess, study figures included. Per point: (the sweep's wall
time - the sum of the points' ``wall_s``) / 16, and the sweep's CPU time (its processes', from
``os.wait4``) per point. That share holds the study's fixed costs too (start-up, the first worker's
start, the figures); the same study with 4 points, run alongside, separates them: the marginal cost
of a point is the slope between the two, in all (wall16 - wall4) / 12 and beyond its loop
(beyond16 - beyond4) / 12, and the fixed cost what is left. One untimed round first, then N
rounds (default 3), both trees in each; medians. ``bench/mechanisms.py`` uses :func:`studies` and
:func:`sweep` for the per-point mechanisms.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from trees import ROOT, build, check_tree, make_tree, timed, tree_env  # noqa: E402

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
N, FEW = 16, 4


def studies(tmp: Path) -> tuple[Path, Path]:
    """The two study files (16 and 4 points) in ``tmp``."""
    out = []
    for n in (N, FEW):
        path = tmp / f"study{n}.toml"
        path.write_text(STUDY.format(scenario=ROOT / "scenarios" / "example2.toml",
                                     values=[round(0.2 * i, 3) for i in range(n)]))
        out.append(path)
    return out[0], out[1]


def sweep(study: Path, out: Path, tree: Path, env: dict) -> dict:
    """One ``pptc sweep --workers 1`` of ``study``: wall s, CPU s, the sum of its points' ``wall_s``."""
    import shutil

    shutil.rmtree(out, ignore_errors=True)
    wall, cpu = timed([sys.executable, "-m", "pptc.cli", "sweep", str(study), "--workers", "1", "--out", str(out),
                       "--quiet"], tree, env)
    with open(out / "points.csv") as f:
        loops = sum(float(r["wall_s"]) for r in csv.DictReader(f))
    return {"wall": wall, "cpu": cpu, "loops": loops}


def point_costs(big: dict, small: dict) -> dict:
    """From one 16-point and one 4-point run: a point's marginal cost in all and beyond its loop, the
    fixed cost, the share beyond the loop per point of the 16-point study (seconds)."""
    all_in = (big["wall"] - small["wall"]) / (N - FEW)
    beyond = ((big["wall"] - big["loops"]) - (small["wall"] - small["loops"])) / (N - FEW)
    return {"point": all_in, "beyond": beyond, "fixed": small["wall"] - small["loops"] - FEW * beyond,
            "share16": (big["wall"] - big["loops"]) / N, "loop": big["loops"] / N, "cpu16": big["cpu"] / N,
            "study4": small["wall"]}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--tree", default="HEAD", help="the tree measured (default HEAD)")
    ap.add_argument("--baseline", help="another source folder or git revision to compare with")
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="pptc-sweep-points-"))
    study, small = studies(tmp)
    specs = {"this tree": args.tree} | ({"baseline": args.baseline} if args.baseline else {})
    trees, envs = {}, {}
    for name, spec in specs.items():
        tag = name.replace(" ", "-")
        trees[name], _ = make_tree(spec, tmp, f"tree-{tag}")
        envs[name] = tree_env(trees[name], tmp / f"fmus-{tag}", tmp / f"extract-{tag}")
        check_tree(trees[name], envs[name])
        build(trees[name], envs[name])
    got = {name: [] for name in specs}
    for r in range(args.repeat + 1):            # the first round warms the caches and is not counted
        for name in specs:
            tag = name.replace(" ", "-")
            big = sweep(study, tmp / f"out-{tag}", trees[name], envs[name])
            few = sweep(small, tmp / f"out4-{tag}", trees[name], envs[name])
            if r:
                got[name].append(point_costs(big, few))
    for name, runs in got.items():
        med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
        print(f"{name:10s}: {1e3 * med['share16']:6.0f} ms per point beyond its loop in the 16-point study "
              f"(loop {1e3 * med['loop']:.0f} ms), CPU {1e3 * med['cpu16']:.0f} ms per point; marginal "
              f"{1e3 * med['point']:.0f} ms per point in all, {1e3 * med['beyond']:.0f} ms beyond its loop; "
              f"fixed {med['fixed']:.2f} s per study")
    if args.baseline:
        ratio = statistics.median(a["beyond"] / b["beyond"] for a, b in zip(got["this tree"], got["baseline"]))
        print(f"marginal beyond-loop cost, this tree / baseline (median of run-by-run ratios): {ratio:.2f}")


if __name__ == "__main__":
    main()
