"""Example 1 over 0..10 s at h = 1e-3 in every tool, side by side: wall time and the difference
in the result against pptc run.

Usage: python bench/tools.py [--repeat N] [--stop T]

Each round runs every tool once (interleaved); medians of N rounds (default 3). Wall times are
each tool's own simulation time (loading the archive or FMU to the end of the run); for pptc run
it is summary.json's wall_s (instantiation to termination). The difference is the max abs
difference in e1 (x1 where the tool cannot give e1) against pptc run in the order that tool
uses.
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def _pptc(scenario, out, stop, order):
    subprocess.run([sys.executable, "-m", "pptc.cli", "run", str(scenario), "--stop", repr(stop), "--order", order,
                    "--out", str(out), "--force", "--quiet", "--no-figures"], check=True)
    s = json.loads((out / "summary.json").read_text())
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    return s["wall_s"], {k: np.array([float(r[k]) for r in rows]) for k in ("plant.x1", "controller.e1",
                                                                            "controller.yr")}


def _container(fmu, stop):
    code = f"""
import json, time
from fmpy import simulate_fmu
t0 = time.perf_counter()
res = simulate_fmu({str(fmu)!r}, stop_time={stop!r}, step_size=1e-3, output_interval=1e-3, output=["controller.e1"])
print(json.dumps({{"wall_s": time.perf_counter() - t0, "e1": res["controller.e1"].tolist()}}))
import os, sys
sys.stdout.flush()
os._exit(0)      # skip pythonfmu's exit-time destructor (see pptc.cli.process)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    data = json.loads(out.stdout.strip().splitlines()[-1])
    return data["wall_s"], np.array(data["e1"])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--stop", type=float, default=10.0)
    args = ap.parse_args(argv)
    from pptc.export import dropin
    from pptc.cli import main as pptc

    tmp = Path(tempfile.mkdtemp(prefix="pptc_tools_"))
    scenario = ROOT / "scenarios" / "example1.toml"
    ssp, container = tmp / "example1.ssp", tmp / "example1_loop.fmu"
    assert pptc(["export-ssp", str(scenario), "-o", str(ssp), "--stop", repr(args.stop)]) == 0
    assert pptc(["export-container", str(scenario), "-o", str(container), "--stop", repr(args.stop)]) == 0
    walls: dict[str, list[float]] = {}
    diffs: dict[str, float] = {}
    n = int(round(args.stop / 1e-3))
    for _ in range(args.repeat):
        w, gs = _pptc(scenario, tmp / "gs", args.stop, "gauss-seidel")
        walls.setdefault("pptc run (Gauss-Seidel)", []).append(w)
        w, ja = _pptc(scenario, tmp / "ja", args.stop, "jacobi")
        walls.setdefault("pptc run --order jacobi", []).append(w)
        r = dropin.run_libcosim(ssp, args.stop, 1e-3)
        walls.setdefault("libcosimpy (libcosim)", []).append(r["wall_s"])
        idx = np.rint(r["t"] / 1e-3).astype(int)
        diffs["libcosimpy (libcosim)"] = float(np.max(np.abs(r["e1"] - ja["controller.e1"][idx])))
        r = dropin.run_ecospy(ssp, args.stop, 1e-3)
        walls.setdefault("ecospy (Ecos, in-process)", []).append(r["wall_s"])
        fresh = ja["plant.x1"][:n] - ja["controller.yr"][:n]
        diffs["ecospy (Ecos, in-process)"] = float(np.max(np.abs(r["e1"] - fresh)))
        r = dropin.run_ecos_cli(ssp, args.stop, 1e-3)
        walls.setdefault("ecos program (native host)", []).append(r["wall_s"])
        idx = np.rint(r["t"] / 1e-3).astype(int)
        diffs["ecos program (native host)"] = float(np.max(np.abs(r["e1"] - (ja["plant.x1"] - ja["controller.yr"])[idx])))
        r = dropin.run_fmpy_ssp(ssp, args.stop, 1e-3)
        walls.setdefault("fmpy simulate_ssp", []).append(r["wall_s"])
        diffs["fmpy simulate_ssp"] = float(np.max(np.abs(r["x1"][:n] - ja["plant.x1"][1:n + 1])))
        w, e1 = _container(container, args.stop)
        walls.setdefault("fmpy container FMU", []).append(w)
        diffs["fmpy container FMU"] = float(np.max(np.abs(e1 - gs["controller.e1"][:len(e1)])))
    ref = statistics.median(walls["pptc run (Gauss-Seidel)"])
    compared = {"libcosimpy (libcosim)": "e1 vs Jacobi",
                "ecospy (Ecos, in-process)": "e1 vs Jacobi x1 - y_r (read after the transfer)",
                "ecos program (native host)": "e1 vs Jacobi x1 - y_r; CSV has 6 digits",
                "fmpy simulate_ssp": "x1 vs Jacobi (e1 is not a connector)",
                "fmpy container FMU": "e1 vs Gauss-Seidel"}
    print(f"Example 1, 0..{args.stop:g} s at h = 1e-3, medians of {args.repeat} interleaved rounds")
    print(f"{'tool':30} {'wall s':>7} {'vs pptc run':>11}  {'max abs difference':>18}  compared")
    for tool, vals in walls.items():
        m = statistics.median(vals)
        d = diffs.get(tool)
        print(f"{tool:30} {m:7.2f} {m / ref:10.2f}x  {'' if d is None else format(d, '18.2e')}  {compared.get(tool, '')}")


if __name__ == "__main__":
    main()
