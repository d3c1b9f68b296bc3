"""Example 1's plant as a gymnasium environment (fmugym), the project's controller as its policy.

    python examples/fmugym_run.py [STOP] [--fmi 3] [--scenario FILE]      # writes fmugym.csv here

fmugym wraps one FMU as an environment: an action sets the plant's input v and steps it, an
observation reads its outputs. The policy here is the controller FMU itself (through fmpy), so
an episode is Example 1's closed loop in Gauss-Seidel order: at each t_k the observed x goes to
the controller, its v is the action. Two episodes are run, each after `reset()` (which
instantiates the plant again); both give the same rows, equal to `pptc run
scenarios/example1.toml` to rounding (fmugym adds up its time step by step).
fmugym casts observations to float32; this environment reads them in full precision instead
(`_get_obs` is meant to be overridden).
"""

import csv

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmugym import FMUGym, FMUGymConfig, VarSpace

from pptc.fmubuild import build_builtin

from _hosts import arguments, instance_parameters

STATES = ["x1", "x2", "x3"]
H = 1e-3


class PlantEnv(FMUGym):
    """The plant FMU as an environment: action v, observation x1..x3 (float64); the scenario's
    plant parameters are set at every (re)initialization."""

    def __init__(self, config, parameters):
        refs = {v.name: v.valueReference for v in read_model_description(config.fmu_path).modelVariables}
        self.init_states = {refs[name]: value for name, value in parameters.items()}
        super().__init__(config)

    def _noisy_init(self):
        return self.init_states

    def _get_obs(self):
        refs = list(self.output_dict.values())
        return np.array(self.fmu.getFloat64(refs) if self.is_fmi3 else self.fmu.getReal(refs))

    def compute_reward(self, obs, info):
        return -float(obs[0]) ** 2


class Controller:
    """The controller FMU through fmpy, the policy: x in, v and e1 out."""

    def __init__(self, fmi, stop, parameters):
        path = str(build_builtin("PptcControllerN3", fmi=fmi, log=lambda *_: None))
        md = read_model_description(path)
        self.refs = {v.name: v.valueReference for v in md.modelVariables}
        kind = FMU3Slave if fmi == 3 else FMU2Slave
        self.fmu = kind(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName="controller")
        self.fmi = fmi
        self.fmu.instantiate(loggingOn=True)
        if fmi == 2:
            self.fmu.setupExperiment(startTime=0.0, stopTime=stop)
        self.fmu.enterInitializationMode()
        for name, value in parameters.items():
            setter = ("setInt32" if fmi == 3 else "setInteger") if isinstance(value, int) else \
                ("setFloat64" if fmi == 3 else "setReal")
            getattr(self.fmu, setter)([self.refs[name]], [value])
        self.fmu.exitInitializationMode()

    def act(self, x):
        """v and e1 for the plant state ``x``."""
        self._set([self.refs[n] for n in STATES], list(x))
        return self._get([self.refs["v"], self.refs["e1"]])

    def _set(self, refs, values):
        (self.fmu.setFloat64 if self.fmi == 3 else self.fmu.setReal)(refs, values)

    def _get(self, refs):
        return (self.fmu.getFloat64 if self.fmi == 3 else self.fmu.getReal)(refs)

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def make_env(fmi, stop, parameters):
    """The environment of Example 1's plant, with the plant ``parameters`` (``{name: value}``)."""
    config = FMUGymConfig(fmu_path=str(build_builtin("PptcPlantExample1", fmi=fmi, log=lambda *_: None)),
                          start_time=0.0, stop_time=stop + 1.0, sim_step_size=H, action_step_size=H,
                          inputs=VarSpace("inputs"), outputs=VarSpace("outputs"),
                          random_vars=VarSpace("random_vars"))
    config.inputs.add_var_box("v", -1e3, 1e3)
    for name in STATES:
        config.outputs.add_var_box(name, -1e3, 1e3)
    return PlantEnv(config, parameters)


def episode(env, fmi, stop, controller_parameters):
    """One episode after ``env.reset()``: rows ``[t, x1, x2, x3, v, e1]`` at t_k = k h up to ``stop``."""
    obs, _ = env.reset()
    controller = Controller(fmi, stop, controller_parameters)
    rows, n = [], int(round(stop / H))
    for k in range(n + 1):
        v, e1 = controller.act(obs)
        rows.append([k * H, *obs, v, e1])
        if k < n:
            obs, *_ = env.step(np.array([v]))
            controller.fmu.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
    controller.close()
    return rows


if __name__ == "__main__":
    args = arguments(__doc__, fmi=True)
    fmi, stop, parameters = args.fmi, args.stop, instance_parameters(args.scenario)
    env = make_env(fmi, stop, parameters.get("plant", {}))
    first, second = (episode(env, fmi, stop, parameters.get("controller", {})) for _ in range(2))
    env.close()
    with open("fmugym.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["episode", "time", *(f"plant.{n}" for n in STATES), "controller.v", "controller.e1"])
        writer.writerows([i, *row] for i, rows in enumerate((first, second), 1) for row in rows)
    print(f"fmugym (FMI {fmi}.0): 2 episodes of {len(first)} rows to t = {first[-1][0]:g} s, "
          f"max |e1| = {max(abs(r[5]) for r in first):.4g}, episodes {'equal' if first == second else 'DIFFER'}; "
          "written fmugym.csv")
