"""Controller FMUs of every order: build time, MTN size and the closed-loop cost per step.

For each n = 2..8: the median of 3 forced builds of ``PptcControllerN<n>``, and one
``pptc run`` (a subprocess, as a user runs it) of a chain plant x_i' = x_{i+1}, x_n' = aleph - x_n
under that controller for 2 s at h = 1 ms (2,000 steps, y_r = 0.05 sin t), reporting the loop's
``wall_s`` per step from summary.json and the outcome.

    python bench/controller_orders.py [--stop 2]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop", type=float, default=2.0)
    args = parser.parse_args()
    from pptc.fmubuild import build_fmu, controller_variant

    tmp = Path(tempfile.mkdtemp(prefix="pptc_orders_"))
    env = {**os.environ, "PPTC_FMU_DIR": str(tmp / "fmus")}
    print(f"| n | MTN weights (m = 3) | build (median of 3) | loop per step | status, max abs(e1)/edge |")
    print("|---|---|---|---|---|")
    for n in range(2, 9):
        times = []
        for _ in range(3):
            start = time.perf_counter()
            build_fmu(controller_variant(n), tmp / "fmus", force=True)
            times.append(time.perf_counter() - start)
        f = ", ".join(['"0"'] * (n - 1) + [f'"-x{n}"'])
        (tmp / f"chain{n}.toml").write_text(f'name = "BenchChain{n}"\nf = [{f}]\n')
        conns = "".join(f'[[connections]]\nfrom = "plant.x{i}"\nto = "controller.x{i}"\n' for i in range(1, n + 1))
        scenario = tmp / f"loop{n}.toml"
        scenario.write_text(f'[experiment]\nstop = {args.stop}\nstep = 1e-3\n[instances.plant]\nfmu = "chain{n}.toml"\n'
                            f'[instances.controller]\nfmu = "PptcControllerN{n}"\n'
                            f'parameters = {{ yr_amplitude = 0.05 }}\n{conns}'
                            f'[[connections]]\nfrom = "controller.v"\nto = "plant.v"\n'
                            f'[[analysis]]\ne1 = "controller.e1"\nbound_ratio = "controller.bound_ratio"\n'
                            f'v = "controller.v"\nstatus = "controller.status"\n')
        out = tmp / f"run{n}"
        subprocess.run([sys.executable, "-m", "pptc.cli", "run", str(scenario), "--out", str(out), "--quiet",
                        "--no-figures"], env=env, cwd=ROOT, check=False, stderr=subprocess.DEVNULL)
        summary = json.loads((out / "summary.json").read_text())
        weights = sum(math.comb(i + 3, 3) - 1 for i in range(1, n + 1))
        per_step = summary["wall_s"] / max(summary["steps"], 1) * 1e6
        print(f"| {n} | {weights} | {statistics.median(times) * 1e3:.0f} ms | {per_step:.0f} us | "
              f"{summary['status']} at t = {summary['t_end']:.3f} s, {summary.get('max_bound_ratio') or float('nan'):.3f} |")


if __name__ == "__main__":
    main()
