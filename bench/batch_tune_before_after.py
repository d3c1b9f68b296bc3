"""A tuning on the batch engine of two trees: the same designs for the same seed and evaluations, and the time.

Usage: python bench/batch_tune_before_after.py [--before SPEC] [--after SPEC] [--tuning FILE]
                                               [--evaluations N] [--repeat R] [--workers W]

SPEC is a source folder or a git revision (``bench/trees.py``; default ``0c6b2fc`` against ``HEAD``).
Each tree (its own FMU folder and kernel cache) runs ``pptc tune FILE --evaluations N --seconds
1e9 --no-check --no-figures --quiet`` (default ``scenarios/tune-example4.toml``, 200 evaluations:
its generations of 20 designs on its 32 draws over 50 s), once untimed (kernels compiled), then R
rounds (default 1), the trees' order turned each round. Prints the wall and CPU time of each, and
whether the two trees' ``tuned.toml`` and ``designs.csv`` are the same, each tree's folders read as
``<tree>`` and ``<out>`` (the same designs evaluated, the same values, the same tuned design).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from trees import ready_tree  # noqa: E402

DONE = (0, 3)
"""Exit codes of a tuning that ran: 0, or 3 when no design held on every draw (a result, not a failure)."""


def _tune(tree: Path, env: dict, tuning: str, out: Path, evaluations: int, workers: int) -> tuple[float, float]:
    """(wall s, CPU s of the command and its children)."""
    args = [sys.executable, "-m", "pptc.cli", "tune", str(tree / tuning), "--out", str(out), "--evaluations",
            str(evaluations), "--seconds", "1e9", "--no-check", "--no-figures", "--quiet", "--workers", str(workers)]
    began = time.perf_counter()
    proc = subprocess.Popen(args, cwd=tree, env=env, stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - began
    if os.waitstatus_to_exitcode(status) not in DONE:
        raise SystemExit(f"{' '.join(args)} exited with {os.waitstatus_to_exitcode(status)}")
    return wall, usage.ru_utime + usage.ru_stime


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--before", default="0c6b2fc")
    ap.add_argument("--after", default="HEAD")
    ap.add_argument("--tuning", default="scenarios/tune-example4.toml")
    ap.add_argument("--evaluations", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="pptc-tune-before-after-"))
    setups = {}
    for key, spec in (("before", args.before), ("after", args.after)):
        tree, label, env = ready_tree(spec, tmp, key)
        _tune(tree, env, args.tuning, tmp / key / "warm", 20, args.workers)      # one generation: kernels compiled
        setups[key] = (tree, label, env)
        print(f"{key}: {label}")
    times = {key: [] for key in setups}
    for rnd in range(args.repeat):
        for key in (list(setups) if rnd % 2 == 0 else list(reversed(setups))):
            tree, _, env = setups[key]
            times[key].append(_tune(tree, env, args.tuning, tmp / key / f"run-{rnd}", args.evaluations, args.workers))
    for key, values in times.items():
        print(f"{key:6s} wall median {statistics.median(w for w, _ in values):7.1f} s, "
              f"CPU median {statistics.median(c for _, c in values):7.1f} s ({len(values)} runs)")
    ratio = [a[0] / b[0] for a, b in zip(times["after"], times["before"])]
    print(f"after/before wall median {statistics.median(ratio):.3f}")
    last = args.repeat - 1
    for name in ("tuned.toml", "designs.csv"):
        a, b = (_text(tmp / key / f"run-{last}", name, setups[key][0]) for key in ("after", "before"))
        print(f"{name}: the same in both trees (each tree's folders read as <tree>, <out>): {a == b}")


def _text(out: Path, name: str, tree: Path) -> str:
    return (out / name).read_text().replace(str(out), "<out>").replace(str(tree), "<tree>")


if __name__ == "__main__":
    main()
