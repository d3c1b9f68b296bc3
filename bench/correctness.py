"""Correctness figures of the FMU co-simulation (the numbers the tests bound).

Usage: python bench/correctness.py

1. pptc run of Examples 1 and 2 (0..50 s, h = 1e-3) against the in-process sampled-data loop:
   max abs difference in e1, v and aleph.
2. Convergence to the continuous-time reference over 0..10 s for h = 2e-3, 1e-3, 5e-4.
3. Gauss-Seidel against Jacobi over 0..10 s at h = 1e-3 and 5e-4 (Example 1).
"""

from __future__ import annotations

import csv
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def _run(name, out, **overrides):
    from pptc.fmubuild import VARIANTS
    from pptc.runner.execute import run_scenario
    from pptc.config.scenario import load_scenario

    sc = load_scenario(ROOT / "scenarios" / f"{name}.toml", [v.name for v in VARIANTS]).with_overrides(**overrides)
    out.mkdir(parents=True)
    outcome = run_scenario(sc, out, quiet=True, figures=False)
    with open(out / "results.csv") as f:
        rows = list(csv.reader(f))
    data = np.array(rows[1:], dtype=float)
    return outcome, {h: data[:, i] for i, h in enumerate(rows[0])}


def main() -> None:
    from pptc.oracle import make_case, simulate_continuous, simulate_sampled

    tmp = Path(tempfile.mkdtemp(prefix="pptc_correct_"))
    print("1. FMU co-simulation (Gauss-Seidel) against the in-process sampled loop, 0..50 s, h = 1e-3")
    for name in ("example1", "example2"):
        outcome, c = _run(name, tmp / name)
        ref = simulate_sampled(make_case(name), 1e-3, 50.0)
        d = [np.max(np.abs(c[k] - r)) for k, r in (("controller.e1", ref.e1), ("controller.v", ref.v),
                                                    ("plant.aleph", ref.aleph))]
        print(f"   {name}: status {outcome.status}, max_bound_ratio {outcome.summary['max_bound_ratio']:.3f}; "
              f"max |de1| {d[0]:.2e}, max |dv| {d[1]:.2e}, max |daleph| {d[2]:.2e}")
    print("2. max |e1 - e1 continuous| over 0..10 s")
    for name in ("example1", "example2"):
        ref = simulate_continuous(make_case(name), 10.0)
        errs = []
        for h in (2e-3, 1e-3, 5e-4):
            _, c = _run(name, tmp / f"{name}-{h}", step=h, stop=10.0)
            idx = np.rint(c["time"] / 1e-3).astype(int)
            keep = np.abs(idx * 1e-3 - c["time"]) < 1e-9
            errs.append(np.max(np.abs(c["controller.e1"][keep] - ref.e1[idx[keep]])))
        print(f"   {name}: h = 2e-3 {errs[0]:.3e}, 1e-3 {errs[1]:.3e}, 5e-4 {errs[2]:.3e}; "
              f"ratios {errs[0] / errs[1]:.2f}, {errs[1] / errs[2]:.2f}")
    print("3. max |e1 Gauss-Seidel - e1 Jacobi| over 0..10 s, example1")
    diffs = []
    for h in (1e-3, 5e-4):
        _, gs = _run("example1", tmp / f"gs-{h}", step=h, stop=10.0, order="gauss-seidel")
        _, ja = _run("example1", tmp / f"ja-{h}", step=h, stop=10.0, order="jacobi")
        diffs.append(np.max(np.abs(gs["controller.e1"] - ja["controller.e1"])))
    print(f"   h = 1e-3 {diffs[0]:.3e}, h = 5e-4 {diffs[1]:.3e}; ratio {diffs[0] / diffs[1]:.2f}")


if __name__ == "__main__":
    main()
