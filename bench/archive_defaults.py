"""Hosts that apply no parameter value, on the two kinds of SSP archive.

Usage: python bench/archive_defaults.py [--stop T] [--repeat N] [--scenario FILE]

Exports the scenario (default: Example 1) twice, ``--defaults scenario`` (the default: FMUs built
with the scenario's values as their own defaults) and ``--defaults generic`` (the FMUs as built),
runs each archive in every host without giving it any value - fmpy's ``simulate_ssp`` without
``parameter_set``, the ``ecos`` program without ``--parameterSet``, ecospy's ``init()`` without a
set, libcosim on the archive with its parameter bindings removed (libcosim applies those it
finds) - and prints the max abs difference against ``pptc run --order jacobi`` of the scenario
(x1; libcosim: e1), as tests/test_dropin.py compares them. Then the wall time of
``pptc export-ssp`` in both modes (a process each, medians of N runs).
"""

from __future__ import annotations

import argparse
import csv
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def _pptc(*args) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "pptc.cli", *map(str, args)], check=True, capture_output=True)
    return time.perf_counter() - t0


def _jacobi(scenario, out, stop) -> dict:
    _pptc("run", scenario, "--stop", repr(stop), "--order", "jacobi", "--out", out, "--force", "--quiet",
          "--no-figures")
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in ("plant.x1", "controller.e1")}


def _differences(ssp, tmp, ja, stop) -> dict:
    """{host: max abs difference against Jacobi} of the archive ``ssp``, nothing applied."""
    from pptc.export import dropin

    n = int(round(stop / 1e-3))
    out = {}
    r = dropin.run_fmpy_ssp(ssp, stop, 1e-3)
    out["fmpy simulate_ssp, no parameter_set (x1)"] = np.max(np.abs(r["x1"][:n] - ja["plant.x1"][1:n + 1]))
    r = dropin.run_ecos_cli(ssp, stop, 1e-3, None)
    idx = np.rint(r["t"] / 1e-3).astype(int)
    out["ecos program, no --parameterSet (x1, 6 digits)"] = np.max(np.abs(r["x1"] - ja["plant.x1"][idx]))
    r = dropin.run_ecospy(ssp, stop, 1e-3, None)
    out["ecospy, init() without a set (x1)"] = np.max(np.abs(r["x1"] - ja["plant.x1"][:len(r["x1"])]))
    r = dropin.run_libcosim(dropin.without_bindings(ssp, tmp / f"bare-{ssp.name}"), stop, 1e-3)
    idx = np.rint(r["t"] / 1e-3).astype(int)
    out["libcosim, bindings removed (e1)"] = np.max(np.abs(r["e1"] - ja["controller.e1"][idx]))
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stop", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "example1.toml")
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="pptc_archive_defaults_"))
    archives = {mode: tmp / f"{mode}.ssp" for mode in ("scenario", "generic")}
    for mode, ssp in archives.items():
        _pptc("export-ssp", args.scenario, "-o", ssp, "--stop", repr(args.stop), "--defaults", mode)
    ja = _jacobi(args.scenario, tmp / "jacobi", args.stop)
    print(f"{args.scenario.name}, 0..{args.stop:g} s at h = 1e-3: max abs difference against pptc run --order jacobi")
    print(f"{'host, nothing applied':48} {'--defaults scenario':>20} {'--defaults generic':>20}")
    found = {mode: _differences(ssp, tmp, ja, args.stop) for mode, ssp in archives.items()}
    for host in found["scenario"]:
        print(f"{host:48} {found['scenario'][host]:20.2e} {found['generic'][host]:20.2e}")
    walls = {mode: [] for mode in archives}
    for _ in range(args.repeat):            # interleaved
        for mode in walls:
            walls[mode].append(_pptc("export-ssp", args.scenario, "-o", tmp / "t.ssp", "--defaults", mode))
    print(f"pptc export-ssp, medians of {args.repeat} runs (a process each): " +
          ", ".join(f"--defaults {mode} {statistics.median(w):.2f} s" for mode, w in walls.items()))


if __name__ == "__main__":
    main()
