"""Per-call cost of doStep, get and set of the Real (Float64) variables through fmpy, FMI 2.0 and 3.0.

Usage: python bench/fmu_calls.py [--calls N] [--repeat R] [--out DIR] [--fmu-dir DIR] [--fmi 2|3|both]

Each FMU is instantiated through fmpy (FMU2Slave, or FMU3Slave for the FMI 3.0 build) with the
parameters its example's scenario sets, and driven, on signals recorded from the in-process
closed loop of its example, with the calls a co-simulation master makes per step: set of all
inputs, get of all Real outputs (one batched call each: fmi2SetReal/fmi2GetReal,
fmi3SetFloat64/fmi3GetFloat64) and doStep(h = 1e-3), every other step through fmpy's
``doStep`` and through the raw C function with preallocated arguments (``doStep (raw)``, as
the master calls it). Prints the median over R runs of the mean
microseconds per call, with the spread (min-max); with ``--fmi both`` the FMI 2.0 and 3.0 runs
alternate and the ratio 3/2 of the medians is printed. A controller get right after the set
includes the evaluation of the law (direct feedthrough); a second get without new inputs shows
the cached cost. ``--fmu-dir`` takes FMI 2.0 FMUs built elsewhere (e.g. at another commit) instead
of building them.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
import tomllib
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from pptc.fmubuild import build_all
from pptc.oracle import make_case, simulate_sampled

ROOT = Path(__file__).resolve().parent.parent
CASE = {"PptcPlantExample1": "example1", "PptcControllerN3": "example1",
        "PptcPlantExample2": "example2", "PptcControllerN2": "example2"}
CALLS = ("set", "get (after set)", "get (cached)", "doStep", "doStep (raw)")


def _parameters(name: str) -> dict:
    """The parameters the example's scenario sets on this FMU's instance (reals only)."""
    data = tomllib.loads((ROOT / "scenarios" / f"{CASE[name]}.toml").read_text())
    for inst in data["instances"].values():
        if inst["fmu"] == name:
            return {k: v for k, v in inst.get("parameters", {}).items() if isinstance(v, float)}
    return {}


def _recorded_inputs(name: str, calls: int, h: float) -> list[list[float]]:
    rec = simulate_sampled(make_case(CASE[name]), h, calls * h)
    if "Plant" in name:
        return [[v] for v in rec.v]
    return [list(x) + [0.0] for x in rec.x]   # x1..xn and yr_in (unused by default)


def _measure(path: Path, calls: int, fmi: int) -> dict[str, float]:
    """One run: mean microseconds per call of each kind."""
    md = read_model_description(str(path))
    real = ("Real", "Float64")
    variables = {v.name: v for v in md.modelVariables}
    in_vr = [v.valueReference for v in md.modelVariables if v.causality == "input" and v.type in real]
    out_vr = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type in real]
    params = _parameters(path.stem)
    h = 1e-3
    recorded = _recorded_inputs(path.stem, calls, h)
    d = extract(str(path))
    cls = FMU2Slave if fmi == 2 else FMU3Slave
    fmu = cls(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    fmu.instantiate(loggingOn=True)
    if fmi == 2:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setReal([variables[k].valueReference for k in params], list(params.values()))
        set_, get = fmu.setReal, fmu.getReal
    else:
        fmu.enterInitializationMode(startTime=0.0)
        fmu.setFloat64([variables[k].valueReference for k in params], list(params.values()))
        set_, get = fmu.setFloat64, fmu.getFloat64
    fmu.exitInitializationMode()
    # the raw C function with preallocated arguments, as pptc/master/instance2.py calls it
    if fmi == 2:
        raw, component = fmu._functions["fmi2DoStep"], fmu.component

        def raw_step(t, h):
            return raw(component, t, h, 1)
    else:
        from ctypes import byref

        from fmpy.fmi3 import fmi3Boolean, fmi3Float64

        raw, component = fmu._functions["fmi3DoStep"], fmu.component
        refs = tuple(byref(f) for f in (fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64()))

        def raw_step(t, h):
            return raw(component, t, h, True, *refs)
    acc = dict.fromkeys(CALLS, 0.0)
    clock = time.perf_counter
    for k in range(calls):
        t = k * h
        vals = recorded[k]
        t0 = clock()
        set_(in_vr, vals)
        t1 = clock()
        get(out_vr)
        t2 = clock()
        get(out_vr)
        t3 = clock()
        if k % 2:                   # alternate: fmpy's doStep, the raw call
            fmu.doStep(t, h)
            acc["doStep"] += clock() - t3
        else:
            if raw_step(t, h) > 1:
                raise RuntimeError(f"{path.name}: doStep failed at t = {t}")
            acc["doStep (raw)"] += clock() - t3
        acc["set"] += t1 - t0
        acc["get (after set)"] += t2 - t1
        acc["get (cached)"] += t3 - t2
    fmu.terminate()
    fmu.freeInstance()
    shutil.rmtree(d, ignore_errors=True)
    counts = {"doStep": calls // 2, "doStep (raw)": calls - calls // 2}
    return {key: 1e6 * value / counts.get(key, calls) for key, value in acc.items()}, len(in_vr), len(out_vr)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--calls", type=int, default=5000, help="calls per run (default 5000)")
    ap.add_argument("--repeat", type=int, default=5, help="runs (default 5); medians are reported")
    ap.add_argument("--out", help="build the FMUs here (default: a temporary folder)")
    ap.add_argument("--fmu-dir", help="take the FMI 2.0 FMUs from here instead of building them")
    ap.add_argument("--fmi", choices=("2", "3", "both"), default="2", help="FMI version(s) to measure (default 2)")
    args = ap.parse_args(argv)
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="pptc_bench_"))
    versions = (2, 3) if args.fmi == "both" else (int(args.fmi),)
    names = list(CASE)
    paths = {}
    if 2 in versions:
        built = ([Path(args.fmu_dir) / f"{n}.fmu" for n in names] if args.fmu_dir
                 else build_all(out, names=names, log=lambda *_: None))
        paths[2] = {p.stem: p for p in built}          # build_all returns them in its own order
    if 3 in versions:
        paths[3] = {p.stem: p for p in build_all(out / "fmi3", names=names, log=lambda *_: None, fmi=3)}
    ratio = " ratio 3/2" if len(versions) == 2 else ""
    print(f"{'FMU':20} {'FMI':>3} {'in':>3} {'out':>4} {'call':18} {'median us':>10} {'min-max us':>14}{ratio}")
    for name in names:
        runs = {fmi: [] for fmi in versions}
        for _ in range(args.repeat):          # the versions alternate: load drifts hit both alike
            for fmi in versions:
                res, n_in, n_out = _measure(paths[fmi][name], args.calls, fmi)
                runs[fmi].append(res)
        medians = {fmi: {key: statistics.median(r[key] for r in runs[fmi]) for key in CALLS} for fmi in versions}
        for fmi in versions:
            for key in CALLS:
                vals = [r[key] for r in runs[fmi]]
                extra = f" {medians[3][key] / medians[2][key]:8.2f}" if ratio and fmi == 3 else ""
                print(f"{name:20} {fmi:3d} {n_in:3d} {n_out:4d} {key:18} {medians[fmi][key]:10.2f} "
                      f"{min(vals):6.2f}-{max(vals):<7.2f}{extra}")


if __name__ == "__main__":
    main()
