"""Wall time of ``pptc run scenarios/example1.toml`` (50 s at 1 ms) against the in-process loop and
the FMI floor, measured side by side (interleaved runs), medians of N.

Usage: python bench/run_example1.py [--repeat N] [--profile]

Rows:

- ``pptc run`` command - the whole command in a subprocess (FMUs already built, figures included);
- ``pptc run`` loop - ``wall_s`` of summary.json: instantiation to termination;
- in-process sampled loop - ``pptc.oracle.simulate_sampled`` (same plant and controller objects);
- FMI floor - ``pptc run`` of two trivial pythonfmu FMUs (``bench/floor/``) with the same
  variables, connections, recorded values and calls per step, doing no work.

``--profile`` adds a cProfile of a 10 s run, by function (own time), to show where the time goes.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
FLOOR_SCENARIO = """
connections = [ {{ from = "plant.x1", to = "controller.x1" }}, {{ from = "plant.x2", to = "controller.x2" }},
  {{ from = "plant.x3", to = "controller.x3" }}, {{ from = "controller.v", to = "plant.v" }} ]
[experiment]
stop = 50.0
step = 1e-3
[instances.plant]
fmu = "{plant}"
[instances.controller]
fmu = "{controller}"
[output]
record = {record}
"""


def _build_floor(tmp: Path) -> Path:
    from pythonfmu import FmuBuilder

    saved = list(sys.path)
    try:
        paths = [FmuBuilder.build_FMU(HERE / "floor" / f"{m}.py", dest=tmp, needsExecutionTool=False)
                 for m in ("pptc_floor_plant", "pptc_floor_controller")]
    finally:
        sys.path[:] = saved
    import tomllib

    record = tomllib.loads((ROOT / "scenarios" / "example1.toml").read_text())["output"]["record"]
    scenario = tmp / "floor.toml"
    scenario.write_text(FLOOR_SCENARIO.format(plant=paths[0], controller=paths[1], record=json.dumps(record)))
    return scenario


def _pptc_run(scenario: Path, out: Path, figures: bool = True) -> tuple[float, float]:
    args = [sys.executable, "-m", "pptc.cli", "run", str(scenario), "--out", str(out), "--force", "--quiet"]
    if not figures:
        args.append("--no-figures")
    t = time.perf_counter()
    subprocess.run(args, check=True, cwd=ROOT)
    total = time.perf_counter() - t
    return total, json.loads((out / "summary.json").read_text())["wall_s"]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5, help="runs per row (default 5); medians reported")
    ap.add_argument("--profile", action="store_true", help="also profile a 10 s run")
    args = ap.parse_args(argv)
    from pptc.fmubuild import build_all
    from pptc.oracle import make_case, simulate_sampled

    build_all(log=lambda *_: None)
    tmp = Path(tempfile.mkdtemp(prefix="pptc_bench_"))
    floor = _build_floor(tmp)
    example1 = ROOT / "scenarios" / "example1.toml"
    rows = {"pptc run command": [], "pptc run loop": [], "in-process sampled loop": [], "FMI floor loop": []}
    for i in range(args.repeat):
        total, loop = _pptc_run(example1, tmp / "ex1")
        rows["pptc run command"].append(total)
        rows["pptc run loop"].append(loop)
        t = time.perf_counter()
        simulate_sampled(make_case("example1"), 1e-3, 50.0)
        rows["in-process sampled loop"].append(time.perf_counter() - t)
        rows["FMI floor loop"].append(_pptc_run(floor, tmp / "floor", figures=False)[1])
    med = {k: statistics.median(v) for k, v in rows.items()}
    print(f"Example 1, 50 s at h = 1e-3 (50,000 steps), medians of {args.repeat} interleaved runs, "
          f"{os.cpu_count()} cores")
    print(f"{'':26} {'median s':>9} {'min-max s':>13} {'steps/s':>9}")
    for key, vals in rows.items():
        print(f"{key:26} {med[key]:9.3f} {min(vals):6.3f}-{max(vals):<6.3f} {50000 / med[key]:9.0f}")
    print(f"\nloop / in-process = {med['pptc run loop'] / med['in-process sampled loop']:.2f}x, "
          f"loop / FMI floor = {med['pptc run loop'] / med['FMI floor loop']:.2f}x, "
          f"command - loop = {med['pptc run command'] - med['pptc run loop']:.2f} s "
          f"(start-up, FMU up-to-date check, extraction, metrics, figures)")
    if args.profile:
        _profile()


def _profile() -> None:
    import cProfile
    import pstats

    from pptc.fmubuild import VARIANTS
    from pptc.runner.execute import run_scenario
    from pptc.config.scenario import load_scenario

    sc = load_scenario(ROOT / "scenarios" / "example1.toml", [v.name for v in VARIANTS]).with_overrides(stop=10.0)
    out = Path(tempfile.mkdtemp(prefix="pptc_prof_"))
    prof = cProfile.Profile()
    prof.enable()
    run_scenario(sc, out, quiet=True, figures=False)
    prof.disable()
    print("\nprofile of a 10 s run (own time; C++/ctypes time of an FMI call is inside its Python caller):")
    pstats.Stats(prof).sort_stats("tottime").print_stats(15)


if __name__ == "__main__":
    main()
