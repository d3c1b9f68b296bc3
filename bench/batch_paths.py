"""The batch engine's two paths side by side: compiled kernels (numba) against numpy arrays.

Usage: python bench/batch_paths.py [--rounds N]

For each case (Example 2 at 5,000 points, the order-4 plant of Example 4 at 640 points: a tuning
generation's size), one process runs the same batch of 1,000 steps on both paths
(``PPTC_BATCH_KERNELS`` = 1 and 0), interleaved, N rounds (default 3) after one untimed round of each
(the kernels' compilation, or their load from the cache, is outside the timing). Prints the medians
of the nanoseconds per point and step, and the ratio numpy / kernels of the medians.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pptc.batch import run_problem  # noqa: E402
from pptc.fmubuild import BUILTIN_NAMES  # noqa: E402
from pptc.config.scenario import load_scenario  # noqa: E402
from pptc.config.study import load_study  # noqa: E402
from pptc.runner.prepare import resolve_fmus  # noqa: E402
from pptc.studies.batch_points import batch_setup, group_points  # noqa: E402
from pptc.studies.check import check_parameters  # noqa: E402
from pptc.studies.points import point_spec  # noqa: E402

CASES = (("study-montecarlo-example2.toml", 5000), ("study-example4-gains.toml", 640))
STEPS = 1000


def problem(name: str, size: int):
    study = load_study(ROOT / "scenarios" / name, BUILTIN_NAMES)
    known = check_parameters(study, BUILTIN_NAMES)
    points = study.points(known.nominal)
    specs = [point_spec(study, points[i % len(points)], Path("/nonexistent")) for i in range(size)]
    specs = [dataclasses.replace(s, id=str(i)) for i, s in enumerate(specs)]
    scenario = load_scenario(study.scenario_path, BUILTIN_NAMES)
    resolve_fmus(scenario, log=lambda *a: None)
    problems, _ = group_points(batch_setup(scenario), scenario, specs)
    return dataclasses.replace(problems[0], steps=STEPS)


def timed(p, kernels: str) -> float:
    os.environ["PPTC_BATCH_KERNELS"] = kernels
    began = time.perf_counter()
    run_problem(p)
    return (time.perf_counter() - began) / p.size / STEPS * 1e9


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    for name, size in CASES:
        p = problem(name, size)
        timed(p, "1"), timed(p, "0")            # compile (or load) the kernels; warm numpy
        results = {"1": [], "0": []}
        for _ in range(args.rounds):
            for mode in ("1", "0"):
                results[mode].append(timed(p, mode))
        k, n = statistics.median(results["1"]), statistics.median(results["0"])
        print(f"{name} ({p.size} points, n = {p.order}): kernels {k:.0f} ns, numpy {n:.0f} ns per point-step; "
              f"numpy / kernels {n / k:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
