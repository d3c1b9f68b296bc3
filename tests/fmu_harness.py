"""A thin test harness over fmpy's FMU2Slave: variables by name, captured log, cleanup.

:func:`closed_loop` is a second, minimal Gauss-Seidel loop beside the master on purpose: the FMU
tests drive the instances through raw fmpy calls, so that a defect of the master cannot hide (or
fake) a defect of an FMU; the master itself is tested against fmpy's own ``simulate_fmu``.
"""

from __future__ import annotations

import shutil

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from pptc.master import FmuLog


ERROR, FATAL = 3, 4


class _Guarded:
    """Proxy of an FMU2Slave that remembers an error status (after which FMI allows the get functions and
    freeing, not terminating) and a fatal one (no call at all)."""

    def __init__(self, fmu, owner):
        self._fmu, self._owner = fmu, owner

    def __getattr__(self, name):
        attr = getattr(self._fmu, name)
        if not callable(attr):
            return attr

        def call(*args, **kwargs):
            try:
                return attr(*args, **kwargs)
            except FMICallException as exc:
                if exc.status >= FATAL:
                    self._owner.fatal = True
                elif exc.status == ERROR:
                    self._owner.errored = True
                raise
        return call


class Instance:
    """One FMU instance through fmpy; use as a context manager.

    Parameters set with ``start`` are applied before initialization. After an
    error status the instance is freed without being terminated, after a fatal
    status neither (FMI 2.0 forbids any further call).
    """

    def __init__(self, path, name="inst", start=None, t0=0.0, log=None, initialize=True):
        self.md = read_model_description(str(path))
        self.dir = extract(str(path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.log = log or FmuLog()
        self.name = name
        self.fatal = self.errored = False
        self.fmu = _Guarded(FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                                      modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name), self)
        # pythonfmu delivers no message at all (not even errors) unless logging is on
        self.fmu.instantiate(callbacks=self.log.callbacks(), loggingOn=True)
        if initialize:
            self.initialize(start or {}, t0)

    def initialize(self, start, t0=0.0):
        self.fmu.setupExperiment(startTime=t0)
        self.fmu.enterInitializationMode()
        self.set(start)
        self.fmu.exitInitializationMode()

    def vr(self, names):
        return [self.vars[n].valueReference for n in names]

    def set(self, values: dict):
        by_type = {}
        for name, value in values.items():
            by_type.setdefault(self.vars[name].type, []).append((self.vars[name].valueReference, value))
        for typ, items in by_type.items():
            vrs, vals = [i[0] for i in items], [i[1] for i in items]
            {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger, "Boolean": self.fmu.setBoolean}[typ](vrs, vals)

    def get(self, names):
        return self.fmu.getReal(self.vr(names))

    def error_message(self) -> str:
        """The FMU's ``error_message`` output."""
        return self.fmu.getString(self.vr(["error_message"]))[0].decode()

    def close(self):
        try:
            if not self.fatal:
                if not self.errored:
                    self.fmu.terminate()
                self.fmu.freeInstance()
        finally:
            shutil.rmtree(self.dir, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def paper_design(case: str) -> dict:
    """The controller FMU parameters of a paper example's design (Table 1): the start values that turn the
    generic controller FMU into that example's controller, from the in-process preset."""
    from pptc.controller import preset

    p = preset(case)
    values = {"m": p.m, "iota_c": p.iota_c, "yr_amplitude": p.yr_amplitude}
    for name in ("k", "r", "sigma"):
        values.update({f"{name}{i}": v for i, v in enumerate(getattr(p, name), start=1)})
    values.update({f"rbf_centres{i}": c for i, c in enumerate(p.rbf_centres, start=1)})
    values.update({f"rbf_half_width{i}": w for i, w in enumerate(p.rbf_half_widths, start=1)})
    return values


def closed_loop(plant: Instance, ctrl: Instance, n: int, h: float, steps: int, k0: int = 0):
    """Gauss-Seidel loop over two instances; returns rows (t, x.., v, aleph, e1)."""
    xs = [f"x{i}" for i in range(1, n + 1)]
    pvr, cxvr = plant.vr(xs), ctrl.vr(xs)
    cout = ctrl.vr(["v", "e1"])
    pin, pal = plant.vr(["v"]), plant.vr(["aleph"])
    rows = []
    for k in range(k0, k0 + steps):
        t = k * h
        x = plant.fmu.getReal(pvr)
        ctrl.fmu.setReal(cxvr, x)
        v, e1 = ctrl.fmu.getReal(cout)
        plant.fmu.setReal(pin, [v])
        (aleph,) = plant.fmu.getReal(pal)
        rows.append((t, *x, v, aleph, e1))
        plant.fmu.doStep(t, h)
        ctrl.fmu.doStep(t, h)
    return rows
