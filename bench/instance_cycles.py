"""What instantiate/free cycles leave behind in the host process: sys.path and memory, per cycle.

Usage: python bench/instance_cycles.py [--cycles N] [--warmup W] [--repeat R] [--fmu-dir DIR] [--names A,B]

Each measurement runs in a fresh Python process: the FMU is extracted once, instantiated and freed
W times (warm-up: the first instantiation imports the FMU's code), then N times more through fmpy
(``FMU2Slave``/``FMU3Slave``: instantiate, setupExperiment/enterInitializationMode,
exitInitializationMode, one doStep, terminate, freeInstance; a new fmpy object each cycle, as
fmpy's ``simulate_fmu`` makes). After ``gc.collect()`` at both ends it reports

- ``sys.path``: entries added over the N cycles;
- ``rss``: the resident set's growth (``/proc/self/statm``) per cycle, bytes;
- ``python heap``: what tracemalloc sees still allocated, per cycle (a separate process: tracing
  changes the resident set), bytes.

Measured for the project's FMUs (FMI 2.0 and 3.0), for a bare pythonfmu / pythonfmu3 FMU (one Real
output, built here with the builder's defaults, its exit-time double release disabled as
``pptc build`` does so that its processes end cleanly), and for fmpy alone (the bare FMU's library
loaded and freed, never instantiated: the host's own share). Medians of R processes (the resident
set moves in pages). The FMUs are built into a temporary folder unless ``--fmu-dir`` gives a folder
of FMI 2.0 FMUs with their FMI 3.0 versions in its ``fmi3/`` (e.g. built at another commit).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

BARE = {2: '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class BareFmi2(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        return True
''', 3: '''
from pythonfmu3 import Fmi3Causality, Fmi3Slave, Float64


class BareFmi3(Fmi3Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        self.time = 0.0
        self.register_variable(Float64("time", causality=Fmi3Causality.independent))
        self.register_variable(Float64("y", causality=Fmi3Causality.output))

    def do_step(self, current_time, step_size):
        return True
'''}

CHILD = r'''
import gc, json, os, shutil, sys, tracemalloc
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

path, warmup, cycles, mode = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
md = read_model_description(path)
fmi3 = md.fmiVersion.startswith("3")
folder = extract(path)


def rss():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def cycle(n):
    for i in range(n):
        fmu = (FMU3Slave if fmi3 else FMU2Slave)(guid=md.guid, unzipDirectory=folder, instanceName=f"i{i}",
                                                modelIdentifier=md.coSimulation.modelIdentifier)
        if mode == "library":
            fmu.freeLibrary()
            continue
        fmu.instantiate()
        if fmi3:
            fmu.enterInitializationMode(startTime=0.0)
        else:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.doStep(0.0, 1e-3)
        fmu.terminate()
        fmu.freeInstance()


cycle(warmup)
if mode == "heap":
    tracemalloc.start()
gc.collect()
path0, rss0 = len(sys.path), rss()
heap0 = tracemalloc.get_traced_memory()[0] if mode == "heap" else 0
cycle(cycles)
gc.collect()
heap1 = tracemalloc.get_traced_memory()[0] if mode == "heap" else 0
print(json.dumps({"path": len(sys.path) - path0, "rss": (rss() - rss0) / cycles, "heap": (heap1 - heap0) / cycles}))
shutil.rmtree(folder, ignore_errors=True)
os._exit(0)         # the figures are out: the exit itself is not measured
'''


def bare_fmus(out: Path) -> dict:
    """``{fmi: path}`` of the bare FMUs, built into ``out``."""
    from pythonfmu import FmuBuilder
    from pythonfmu3 import FmuBuilder as Fmu3Builder

    from pptc.fmubuild.unload_hook import disable_unload_hook

    fmus = {}
    for fmi, builder in ((2, FmuBuilder), (3, Fmu3Builder)):
        script = out / f"bare_fmi{fmi}.py"
        script.write_text(BARE[fmi], encoding="utf-8")
        saved = list(sys.path)
        try:
            path = Path(builder.build_FMU(script, dest=out, needsExecutionTool=False))
        finally:
            sys.path[:] = saved
        disable_unload_hook(path)
        fmus[fmi] = path
    return fmus


def measure(path: Path, args, mode: str) -> dict:
    """Medians over ``args.repeat`` processes of one measurement."""
    runs = []
    for _ in range(args.repeat):
        got = subprocess.run([sys.executable, "-c", CHILD, str(path), str(args.warmup), str(args.cycles), mode],
                             capture_output=True, text=True, timeout=1800)
        if got.returncode != 0:
            raise SystemExit(f"{path.name} ({mode}): exit {got.returncode}: {got.stderr.strip()[-500:]}")
        runs.append(json.loads(got.stdout.strip().splitlines()[-1]))
    return {key: statistics.median(r[key] for r in runs) for key in runs[0]}


def project_fmus(args, tmp: Path) -> dict:
    """``{(name, fmi): path}`` of the project's FMUs to measure."""
    names = args.names.split(",")
    if args.fmu_dir:
        folder = Path(args.fmu_dir)
        return {(n, fmi): (folder / "fmi3" if fmi == 3 else folder) / f"{n}.fmu" for n in names for fmi in (2, 3)}
    from pptc.fmubuild import build_all

    paths = {}
    for fmi in (2, 3):
        for p in build_all(tmp / f"fmi{fmi}", names=names, log=lambda *_: None, fmi=fmi):
            paths[(p.stem, fmi)] = p
    return paths


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cycles", type=int, default=400)
    ap.add_argument("--warmup", type=int, default=50)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--fmu-dir", default=None)
    ap.add_argument("--names", default="PptcReference,PptcPlantExample1,PptcControllerN3")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="pptc_cycles_") as tmp:
        bare = bare_fmus(Path(tmp))
        rows = [(f"fmpy alone (library loaded, freed)", fmi, bare[fmi], ("library",)) for fmi in (2, 3)]
        rows += [(f"bare pythonfmu{'3' if fmi == 3 else ''} FMU", fmi, bare[fmi], ("cycle", "heap")) for fmi in (2, 3)]
        rows += [(name, fmi, path, ("cycle", "heap")) for (name, fmi), path in sorted(project_fmus(args, Path(tmp)).items(),
                                                                                     key=lambda kv: (kv[0][1], kv[0][0]))]
        print(f"{args.cycles} instantiate/free cycles after {args.warmup}, medians of {args.repeat} processes "
              f"(python {sys.version.split()[0]})")
        print(f"{'FMU':40} {'FMI':>4} {'sys.path':>9} {'rss B/cycle':>12} {'python heap B/cycle':>20}")
        for label, fmi, path, modes in rows:
            cyc = measure(path, args, modes[0])
            heap = measure(path, args, "heap")["heap"] if "heap" in modes else float("nan")
            print(f"{label:40} {fmi:>4} {cyc['path']:>+9d} {cyc['rss']:>12.0f} {heap:>20.0f}", flush=True)


if __name__ == "__main__":
    main()
