"""The 10,000-point Monte Carlo of Example 2 (10 s each) on the batch engine, against the FMU engine.

Usage: python bench/batch_speed.py [--repeat N] [--sample S] [--workers 2]

The study is ``scenarios/study-montecarlo-example2.toml`` (hbar, iota, Lambda +-30 %, d1, d2 in
0..2 x, 10,000 draws, 10 s, decimation 10). The batch engine runs it whole, as a user would:
``pptc sweep STUDY --workers 2 --no-figures --quiet`` in a subprocess (start-up, the points'
checks, the table included), N times (default 3). The FMU engine runs the first S draws (default
24; the same seed draws them in the same order, so they are the study's first S points) with
``--engine fmu``, also N times, interleaved with the batch runs; its time for 10,000 points is
scaled from those: (wall - fixed) / S * 10,000 + fixed, the fixed cost (start-up, building nothing:
the FMUs are built first, outside the timing) measured as the wall time of a 2-point run.

Prints the medians (and min-max) of each, the scaled FMU-engine time, the ratio fmu/batch of the
medians, and the batch engine's peak memory (the largest resident set of the command and its
worker processes, ``ru_maxrss`` of the children).
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
STUDY = ROOT / "scenarios" / "study-montecarlo-example2.toml"


def _sweep(study: Path, out: Path, workers: int, *extra) -> float:
    began = time.perf_counter()
    subprocess.run([sys.executable, "-m", "pptc.cli", "sweep", str(study), "--out", str(out), "--workers",
                    str(workers), "--no-figures", "--quiet", *extra], check=True, cwd=ROOT)
    return time.perf_counter() - began


def _sample_study(folder: Path, samples: int) -> Path:
    """The study with its first ``samples`` draws (same seed, same axes)."""
    text = STUDY.read_text(encoding="utf-8")
    text = re.sub(r"^samples = \d+$", f"samples = {samples}", text, flags=re.M)
    text = text.replace('scenario = "example2.toml"', f'scenario = "{ROOT / "scenarios" / "example2.toml"}"')
    path = folder / f"sample{samples}.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _spread(values) -> str:
    return f"{statistics.median(values):.1f} s ({min(values):.1f}-{max(values):.1f})"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--sample", type=int, default=24)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    subprocess.run([sys.executable, "-m", "pptc.cli", "build"], check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
    batch, fmu, fixed = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        sample, two = _sample_study(tmp, args.sample), _sample_study(tmp, 2)
        for i in range(args.repeat):
            batch.append(_sweep(STUDY, tmp / f"batch{i}", args.workers))
            fmu.append(_sweep(sample, tmp / f"fmu{i}", args.workers, "--engine", "fmu"))
            fixed.append(_sweep(two, tmp / f"two{i}", args.workers, "--engine", "fmu"))
            print(f"round {i + 1}: batch {batch[-1]:.1f} s, fmu {args.sample} points {fmu[-1]:.1f} s, "
                  f"fmu 2 points {fixed[-1]:.1f} s", flush=True)
    peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    f0 = statistics.median(fixed)
    scaled = (statistics.median(fmu) - f0) / (args.sample - 2) * 10_000 + f0
    print(f"batch engine, 10,000 points: {_spread(batch)}  (the bar: 30 s; aim 15 s)")
    print(f"fmu engine, {args.sample} points: {_spread(fmu)}; 2 points: {_spread(fixed)}; scaled to 10,000 points: "
          f"{scaled:.0f} s ({scaled / 3600:.2f} h)")
    print(f"ratio fmu/batch (medians): {scaled / statistics.median(batch):.0f}x; peak resident set of one process: "
          f"{peak_mb:.0f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
