"""The batch engine of two source trees side by side: the long Monte Carlo and a short study.

Usage: python bench/batch_before_after.py [--before SPEC] [--after SPEC] [--repeat N] [--workers W]

SPEC is a source folder or a git revision (``bench/trees.py``); ``--before`` defaults to ``cbef854``
(the last commit whose kernels were made by matching the scalar code's text), ``--after`` to
``HEAD``. Two whole ``pptc sweep ... --no-figures --quiet`` commands, as a user runs them:

- **long**: ``scenarios/study-montecarlo-example2.toml``, 10,000 draws of Example 2 over 10 s;
- **short**: the same study cut to 200 draws over 0.067 s, where start-up, the points' checks and
  the load of the cached kernels are most of the time.

Each tree has its own FMU folder and its own cache folder (``XDG_CACHE_HOME``: the kernels one tree
compiles are not the other's); one untimed run of each command per tree compiles and caches its
kernels. Then N rounds (default 3), each running every command in every tree, the trees' order
turned each round. Prints per command and tree the median (min-max) wall time and CPU time (user +
system of the command and its workers: less moved by other load on the machine than the wall
time), the medians of the round-by-round ratios after/before, and how many values of the two trees' points.csv differ (every
column but ``point``, an id made from the study file's path, and ``wall_s``).
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from trees import monte_carlo_study, ready_tree, timed  # noqa: E402

def differing(a: Path, b: Path) -> int:
    """How many values differ between two points.csv (not counting ``point`` and ``wall_s``); -1 if
    their rows or columns differ in number or name."""
    with a.open(newline="") as fa, b.open(newline="") as fb:
        rows_a, rows_b = list(csv.DictReader(fa)), list(csv.DictReader(fb))
    if len(rows_a) != len(rows_b) or (rows_a and rows_a[0].keys() != rows_b[0].keys()):
        return -1
    return sum(x[k] != y[k] for x, y in zip(rows_a, rows_b) for k in x if k not in ("point", "wall_s"))


def _sweep(tree: Path, env: dict, study: Path, out: Path, workers: int) -> tuple[float, float]:
    """(wall s, CPU s of the command and its workers) of one whole sweep."""
    return timed([sys.executable, "-m", "pptc.cli", "sweep", str(study), "--out", str(out), "--workers",
                  str(workers), "--no-figures", "--quiet"], tree, env)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--before", default="cbef854", help="a source folder or git revision (default cbef854)")
    ap.add_argument("--after", default="HEAD", help="a source folder or git revision (default HEAD)")
    ap.add_argument("--repeat", type=int, default=3, help="rounds (default 3)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes of each sweep (default 2)")
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="pptc-batch-before-after-"))
    setups = {}
    for key, spec in (("before", args.before), ("after", args.after)):
        tree, label, env = ready_tree(spec, tmp, key)
        studies = {name: monte_carlo_study(tree, tmp / key, name == "short") for name in ("long", "short")}
        setups[key] = (tree, label, env, studies)
    times = {(key, name): [] for key in setups for name in ("long", "short")}
    outs = {}
    for key, (tree, _, env, studies) in setups.items():        # compile and cache the kernels, untimed
        for name, study in studies.items():
            _sweep(tree, env, study, tmp / key / f"warm-{name}", args.workers)
    for rnd in range(args.repeat):
        order = list(setups) if rnd % 2 == 0 else list(reversed(setups))
        for name in ("long", "short"):
            for key in order:
                tree, _, env, studies = setups[key]
                out = outs[key, name] = tmp / key / f"{name}-{rnd}"
                times[key, name].append(_sweep(tree, env, studies[name], out, args.workers))
    for key, (_, label, _, _) in setups.items():
        print(f"{key}: {label}")
    for name in ("long", "short"):
        for key in setups:
            wall, cpu = zip(*times[key, name])
            print(f"{name:5s} {key:6s} wall median {statistics.median(wall):7.2f} s ({min(wall):.2f}..{max(wall):.2f}), "
                  f"CPU median {statistics.median(cpu):7.2f} s ({min(cpu):.2f}..{max(cpu):.2f})")
        for what, index in (("wall", 0), ("CPU", 1)):
            ratios = [a[index] / b[index] for a, b in zip(times["after", name], times["before", name])]
            print(f"{name:5s} after/before {what} median {statistics.median(ratios):.3f} "
                  f"({min(ratios):.3f}..{max(ratios):.3f})")
        count = differing(outs["after", name] / "points.csv", outs["before", name] / "points.csv")
        print(f"{name:5s} values of points.csv that differ: {count}")


if __name__ == "__main__":
    main()
