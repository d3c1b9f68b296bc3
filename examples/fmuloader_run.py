"""Example 1's closed loop, the FMI 3.0 FMUs driven through fmuloader (a ctypes loader of FMI binaries).

    python examples/fmuloader_run.py [STOP] [--scenario FILE]      # writes fmuloader.csv here

fmuloader only calls the FMI functions, so the loop is written here: the scenario's parameters
set in initialization mode, then at every t_k = k h the Gauss-Seidel exchange of `pptc run`
(x from the plant to the controller, then v from the controller to the plant) and one doStep of
each FMU. The rows hold the same numbers as `pptc run scenarios/example1.toml`, bit for bit.
Value references come from the model description (read with fmpy, which pptc installs).
FMI 3.0 only: fmuloader 0.1.2rc0's FMI 2.0 loader also looks up the Model Exchange functions,
which a co-simulation FMU need not have (docs/interop.md, "Known not to work").
"""

import csv

from fmpy import read_model_description
from fmuloader.fmi3 import Fmi3Slave

from pptc.fmubuild import build_builtin

from _hosts import arguments, instance_parameters

FMUS = {"plant": "PptcPlantExample1", "controller": "PptcControllerN3"}
STATES = ["x1", "x2", "x3"]
RECORD = {"plant": ["x1", "x2", "x3", "aleph"], "controller": ["v", "e1", "bound_ratio"]}


class Instance:
    """One FMU instance through fmuloader, its Float64 and Int32 variables by name."""

    def __init__(self, name, fmu=None):
        path = build_builtin(fmu or FMUS[name], fmi=3, log=lambda *_: None)
        md = read_model_description(str(path))
        self.refs = {v.name: v.valueReference for v in md.modelVariables}
        self.int32 = {v.name for v in md.modelVariables if v.type == "Int32"}
        self.fmu = Fmi3Slave(path, model_identifier=md.coSimulation.modelIdentifier)
        self.fmu.instantiate_co_simulation(name, instantiation_token=md.instantiationToken, logging_on=True)

    def get(self, names):
        return self.fmu.get_float64([self.refs[n] for n in names])

    def set(self, values):
        floats = {n: v for n, v in values.items() if n not in self.int32}
        ints = {n: v for n, v in values.items() if n in self.int32}
        if floats:
            self.fmu.set_float64([self.refs[n] for n in floats], list(floats.values()))
        if ints:
            self.fmu.set_int32([self.refs[n] for n in ints], list(ints.values()))


def exchange(plant, controller):
    """The Gauss-Seidel exchange: x to the controller, v back to the plant."""
    controller.set(dict(zip(STATES, plant.get(STATES))))
    plant.set({"v": controller.get(["v"])[0]})


def run(stop, parameters, h=1e-3):
    """The rows ``[t, plant values..., controller values...]`` at every t_k = k h up to ``stop``,
    with ``parameters`` (``{instance: {name: value}}``) set in initialization mode."""
    insts = {name: Instance(name) for name in FMUS}
    plant, controller = insts["plant"], insts["controller"]
    for name, inst in insts.items():
        inst.fmu.enter_initialization_mode(start_time=0.0, stop_time=stop)
        inst.set(parameters.get(name, {}))
    exchange(plant, controller)
    for inst in insts.values():
        inst.fmu.exit_initialization_mode()
    rows, n = [], int(round(stop / h))
    for k in range(n + 1):
        t = k * h
        exchange(plant, controller)
        rows.append([t, *plant.get(RECORD["plant"]), *controller.get(RECORD["controller"])])
        if k < n:
            for inst in insts.values():
                inst.fmu.do_step(t, h)
    for inst in insts.values():
        inst.fmu.terminate()
        inst.fmu.free_instance()
    return rows


if __name__ == "__main__":
    args = arguments(__doc__)
    rows = run(args.stop, instance_parameters(args.scenario))
    with open("fmuloader.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["time"] + [f"{i}.{v}" for i, names in RECORD.items() for v in names])
        writer.writerows(rows)
    print(f"fmuloader: {len(rows)} rows to t = {rows[-1][0]:g} s, max |e1| = {max(abs(r[6]) for r in rows):.4g}; "
          "written fmuloader.csv")
