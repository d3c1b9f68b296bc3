"""Per-call cost of doStep, getReal and setReal through fmpy for each built FMU.

Usage: python bench/fmu_calls.py [--calls N] [--repeat R] [--out DIR]

Each FMU is instantiated through fmpy (FMU2Slave) and driven, on signals
recorded from the in-process closed loop of its example, with the calls a
co-simulation master makes per step: setReal of all inputs, getReal of all
outputs (one batched call each) and doStep(h = 1e-3). Prints the median over R
runs of the mean microseconds per call, with the spread (min-max). A controller
getReal right after setReal includes the evaluation of the law (direct
feedthrough); a second getReal without new inputs shows the cached cost.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from pptc.build import build_all
from pptc.oracle import make_case, simulate_sampled

CASE = {"PptcPlantExample1": "example1", "PptcControllerN3": "example1",
        "PptcPlantExample2": "example2", "PptcControllerN2": "example2"}


def _recorded_inputs(name: str, calls: int, h: float) -> list[list[float]]:
    rec = simulate_sampled(make_case(CASE[name]), h, calls * h)
    if "Plant" in name:
        return [[v] for v in rec.v]
    return [list(x) + [0.0] for x in rec.x]   # x1..xn and yr_in (unused by default)


def _measure(path: Path, calls: int, repeat: int) -> dict[str, list[float]]:
    md = read_model_description(str(path))
    inputs = [v for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
    outputs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    in_vr = [v.valueReference for v in inputs]
    out_vr = [v.valueReference for v in outputs]
    results: dict[str, list[float]] = {"setReal": [], "getReal (after set)": [], "getReal (cached)": [], "doStep": []}
    h = 1e-3
    recorded = _recorded_inputs(path.stem, calls, h)
    for r in range(repeat):
        d = extract(str(path))
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName=f"bench{r}")
        fmu.instantiate(loggingOn=True)
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        acc = dict.fromkeys(results, 0.0)
        clock = time.perf_counter
        for k in range(calls):
            t = k * h
            vals = recorded[k]
            t0 = clock()
            fmu.setReal(in_vr, vals)
            t1 = clock()
            fmu.getReal(out_vr)
            t2 = clock()
            fmu.getReal(out_vr)
            t3 = clock()
            fmu.doStep(t, h)
            t4 = clock()
            acc["setReal"] += t1 - t0
            acc["getReal (after set)"] += t2 - t1
            acc["getReal (cached)"] += t3 - t2
            acc["doStep"] += t4 - t3
        fmu.terminate()
        fmu.freeInstance()
        shutil.rmtree(d, ignore_errors=True)
        for key in results:
            results[key].append(1e6 * acc[key] / calls)
    return results, len(in_vr), len(out_vr)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--calls", type=int, default=5000, help="calls per run (default 5000)")
    ap.add_argument("--repeat", type=int, default=5, help="runs (default 5); medians are reported")
    ap.add_argument("--out", help="build the FMUs here (default: a temporary folder)")
    args = ap.parse_args(argv)
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="pptc_bench_"))
    paths = build_all(out, log=lambda *_: None)
    print(f"{'FMU':20} {'in':>3} {'out':>4} {'call':22} {'median us':>10} {'min-max us':>14}")
    for path in paths:
        res, n_in, n_out = _measure(path, args.calls, args.repeat)
        for key, vals in res.items():
            print(f"{path.stem:20} {n_in:3d} {n_out:4d} {key:22} {statistics.median(vals):10.2f} "
                  f"{min(vals):6.2f}-{max(vals):<7.2f}")


if __name__ == "__main__":
    main()
