"""Example 1's closed loop in mosaik, each FMU a simulator of mosaik-fmi (which runs FMUs with FMI++).

    python examples/mosaik_fmi_run.py [STOP] [--scenario FILE]      # writes mosaik_fmi.csv here

Needs FMI++ (PyPI `fmipp`), which builds from source with swig and Boost's headers and a
change to its setup.py (docs/interop.md, "More hosts"), then `pip install mosaik mosaik-fmi`.
mosaik counts time in integers: one unit is a step of 1 ms (`step_factor` turns it into FMI
time). Both connections are time-shifted, so each simulator gets the other's outputs of the step
before: Jacobi, the rows of `pptc run --order jacobi` from t_1 on, to rounding (FMI++ passes
its own time to fmi2DoStep, added up step by step).
"""

import csv
import os
import shutil
import sys
from pathlib import Path

import mosaik
import mosaik_api_v3

from pptc.fmubuild import build_builtin

from _hosts import arguments, instance_parameters

H = 1e-3
FMUS = {"plant": "PptcPlantExample1", "controller": "PptcControllerN3"}
STATES = ["x1", "x2", "x3"]
RECORD = {"plant": ["x1", "x2", "x3", "aleph"], "controller": ["v", "e1"]}
ROWS = []


class Recorder(mosaik_api_v3.Simulator):
    """A mosaik simulator that keeps what it is given, one row per step."""

    def __init__(self):
        super().__init__({"type": "time-based", "models": {"Recorder": {"public": True, "params": [],
                                                                       "attrs": [], "any_inputs": True}}})

    def create(self, num, model):
        return [{"eid": "recorder", "type": model}]

    def step(self, time, inputs, max_advance):
        values = {attr: next(iter(by_source.values())) for attr, by_source in inputs["recorder"].items()}
        ROWS.append({"time": (time + 1) * H, **values})
        return time + 1


def main():
    args = arguments(__doc__)
    parameters = instance_parameters(args.scenario)
    work = Path("mosaik_fmi_fmus")          # FMI++ extracts each FMU beside it, and reuses what it finds:
    shutil.rmtree(work, ignore_errors=True)  # start afresh, so that a rebuilt FMU is the one run
    work.mkdir()
    for fmu in FMUS.values():
        shutil.copy(build_builtin(fmu, log=lambda *_: None), work / f"{fmu}.fmu")
    world = mosaik.World({"FMI": {"python": "mosaik_components.fmi.mosaik_fmi:FmuAdapter"},
                          "Recorder": {"python": "__main__:Recorder"}}, time_resolution=H,
                         skip_greetings=True, configure_logging=False)      # quiet: no logo, no log lines
    entities = {}
    for name, fmu in FMUS.items():
        simulator = world.start("FMI", work_dir=str(work.resolve()), fmu_name=fmu, fmi_type="cs",
                                instance_name=name, step_size=1, step_factor=H, stop_time=args.stop)
        entities[name] = getattr(simulator, name)(**parameters.get(name, {}))
    recorder = world.start("Recorder").Recorder()
    plant, controller = entities["plant"], entities["controller"]
    world.connect(plant, controller, *STATES, time_shifted=True, initial_data={x: 0.0 for x in STATES})
    world.connect(controller, plant, "v", time_shifted=True, initial_data={"v": 0.0})
    for name, attrs in RECORD.items():
        world.connect(entities[name], recorder, *((a, f"{name}.{a}") for a in attrs))
    world.run(until=int(round(args.stop / H)), print_progress=False)
    with open("mosaik_fmi.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(ROWS[0]))
        writer.writeheader()
        writer.writerows(ROWS)
    e1 = [r["controller.e1"] for r in ROWS]
    print(f"mosaik-fmi: {len(ROWS)} rows to t = {ROWS[-1]['time']:g} s, max |e1| = {max(map(abs, e1)):.4g}; "
          "written mosaik_fmi.csv")


if __name__ == "__main__":
    main()
    # mosaik-fmi's finalize (called when the run ends) has FMI++ terminate and free each instance,
    # and FMI++ 2.1.0 does both once more when the object is destroyed, on the freed instance: a
    # double free at exit. The instances are already freed here, so leave without destroying them.
    sys.stdout.flush()
    os._exit(0)
