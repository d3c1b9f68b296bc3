"""Statistics and wall time of the two reference simulators on Examples 1 and 2 (0..50 s).

Usage: python bench/oracles.py [--repeat N]

Prints, per example and simulator, max |e1|/edge, RMS e1 over 40-50 s, max |v|, max |aleph| and
the median wall time of N runs (default 3), plus the sampled-loop convergence over 0..10 s.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from pptc.oracle import make_case, simulate_continuous, simulate_sampled, summarize


def _timed(fn, repeat):
    walls, res = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        res = fn()
        walls.append(time.perf_counter() - t)
    return res, statistics.median(walls)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3, help="runs per measurement (median reported)")
    args = ap.parse_args(argv)
    print(f"{'case':10} {'simulator':18} {'max ratio':>9} {'RMS e1':>9} {'max|v|':>8} {'max|aleph|':>10} {'wall s':>7}")
    for name in ("example1", "example2"):
        case = make_case(name)
        for label, fn in (("continuous", lambda: simulate_continuous(case, 50.0)),
                          ("sampled h=1e-3", lambda: simulate_sampled(case, 1e-3, 50.0))):
            res, wall = _timed(fn, args.repeat)
            s = summarize(res)
            print(f"{name:10} {label:18} {s['max_bound_ratio']:9.3f} {s['rms_e1']:9.3g} {s['max_abs_v']:8.1f} "
                  f"{s['max_abs_aleph']:10.1f} {wall:7.2f}")
    print("\nmax |e1 sampled - e1 continuous| over 0..10 s")
    for name in ("example1", "example2"):
        case = make_case(name)
        ref = simulate_continuous(case, 10.0)
        errs = []
        for h in (1e-3, 1e-4):
            res = simulate_sampled(case, h, 10.0)
            stride = int(round(1e-3 / h))
            errs.append(float(np.max(np.abs(res.e1[::stride] - ref.e1))))
        print(f"{name}: h=1e-3 {errs[0]:.3g}, h=1e-4 {errs[1]:.3g}, ratio {errs[0] / errs[1]:.1f}")


if __name__ == "__main__":
    main()
