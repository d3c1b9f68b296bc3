"""Scaling of pptc sweep: a 64-point study serially, with 2 local workers, and on a Dask LocalCluster
of 2 workers started here, measured one after the other on fresh folders.

Usage: python bench/sweep_scaling.py [--points N] [--stop T]

Each point is Example 2 over 0..T s (default 10 s) with iota and Lambda drawn in +-50 % (Monte Carlo,
seed 1). Prints the wall time of each mode, the speedups over serial, the Dask cluster's start-up
time and the per-point overhead of the Dask path against the local pool.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

STUDY = """
name = "scaling"
scenario = "{scenario}"
[run]
stop = {stop}
decimation = 10
[[montecarlo]]
name = "mc"
samples = {points}
seed = 1
[[montecarlo.axis]]
parameter = "plant.iota"
low = 0.5
high = 1.5
relative = true
[[montecarlo.axis]]
parameter = "plant.Lambda"
low = 0.5
high = 1.5
relative = true
"""


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, default=64)
    ap.add_argument("--stop", type=float, default=10.0)
    args = ap.parse_args(argv)
    from dask.distributed import LocalCluster

    from pptc.fmubuild import build_all
    from pptc.cli import main as pptc

    build_all(log=lambda *_: None)
    tmp = Path(tempfile.mkdtemp(prefix="pptc_scaling_"))
    study = tmp / "scaling.toml"
    study.write_text(STUDY.format(scenario=ROOT / "scenarios" / "example2.toml", stop=args.stop, points=args.points))
    base = ["sweep", str(study), "--quiet", "--no-figures"]
    times = {}
    for label, extra in (("serial (1 worker)", ["--workers", "1"]), ("2 local workers", ["--workers", "2"])):
        t = time.perf_counter()
        assert pptc(base + extra + ["--out", str(tmp / label.split()[0])]) == 0
        times[label] = time.perf_counter() - t
    t = time.perf_counter()
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        startup = time.perf_counter() - t
        t = time.perf_counter()
        assert pptc(base + ["--scheduler", cluster.scheduler_address, "--out", str(tmp / "dask")]) == 0
        times["Dask LocalCluster, 2 workers"] = time.perf_counter() - t
    serial = times["serial (1 worker)"]
    print(f"{args.points} points, Example 2 over 0..{args.stop:g} s each, one pptc run process per point")
    for label, wall in times.items():
        print(f"  {label:30} {wall:7.1f} s  {wall / args.points:6.2f} s/point  speedup {serial / wall:4.2f}x")
    overhead = (times["Dask LocalCluster, 2 workers"] - times["2 local workers"]) * 2 / args.points
    print(f"  Dask cluster start-up {startup:.1f} s (not included above); per-point overhead of the Dask path "
          f"against the local pool: {overhead * 1000:+.0f} ms of worker time")


if __name__ == "__main__":
    main()
