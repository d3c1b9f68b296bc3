"""Plant FMU: a strict-feedback plant with backlash-like hysteresis (paper eqs. 1-2).

Thin adapter over :class:`pptc.plant.HystereticPlant` for any plant description
(:mod:`pptc.plant.description`, embedded in the FMU's variant file); no mathematics here and no FMI
version: its interface (:func:`plant_interface`) is registered by the FMI 2.0 layer
(:mod:`pptc.fmus.fmi2_script`) or the FMI 3.0 layer (:mod:`pptc.fmus.fmi3_script`).

Variables (value references in this order, stable across builds):

- input ``v`` - actuator command, held over each step;
- outputs ``x1``..``xn``, ``y`` (= x1), ``aleph`` (hysteresis output), with actuator limits
  also ``v_applied`` (v after the limits); ``error_message`` (String, the last variable: why it failed, as
  logged; "" while all is well);
- parameters ``hbar``, ``iota``, ``Lambda``, ``aleph0``, ``v0``, ``x1_0``..``xn_0``,
  the description's ``[parameters]`` in file order (``d1``..``dn``, the disturbance
  amplitudes, for the paper's plants), ``max_substep``, then the actuator limits the
  description gives (``v_min``, ``v_max``, ``v_rate_max``). A description without limits
  has none of these variables; its ``[units]`` table sets the variables' units.

Semantics per communication step (docs/equations.md, section 6): ``aleph`` is direct
feedthrough of ``v`` - reading it after setting ``v`` returns the value after
the hysteresis jump, previewed from the memory without committing it, so setting
``v`` twice at one point is harmless. ``do_step`` commits the jump, then
integrates x over the step with aleph held.

Failures (see ``fmus/core.py`` for why): invalid parameters (also v_min >= v_max, v_rate_max <= 0,
an input gain that is 0 at the start) are logged and fail ``fmi2ExitInitializationMode`` (fmi2Error;
FMI 3.0: fmi3Error); a NaN or infinite ``v``, a state that became non-finite or an input gain
that reached 0 or changed sign (a controllability loss, :mod:`pptc.plant.gains`: the message
names the gain, the time and the state) is logged and discards the step (``do_step``
returns fmi2Discard or fmi3Discard; ``aleph`` keeps its last committed value). After a
discarded step the state is undefined: restore a saved FMU state to go on. ``error_message``
holds the reason logged.

FMU state: parameters, input, time and the whole plant state (x, the hysteresis memory, the
actuator limiter's memory, the input gains' signs at the start); serialized as JSON (exact for
floats).
"""

import importlib
import json
import math
from pathlib import Path

# in an FMU, its variant file names the (renamed) modules this adapter wraps: read at import time, before
# they are imported; imported as pptc.fmus.plant_fmu (in-process, in tests) it wraps the package's own
# (fmus.core.wrapped)
_BUILT = None if __package__ else json.loads(Path(__file__).with_name("pptc_variant.json").read_text("utf-8"))
_fmu = importlib.import_module(_BUILT["fmucore"] if _BUILT else f"{__package__}.core")
_VARIANT, _core = _fmu.wrapped(_BUILT, __package__, fmu="PptcPlantExample1", core="plant")
Variable, reporting, step_reporting = _fmu.Variable, _fmu.reporting, _fmu.step_reporting

_PARAMETER_DOCS = {
    "hbar": ("1", "hysteresis rate hbar (> 0), eq. 2"),
    "iota": ("1", "hysteresis slope iota (> Lambda), eq. 2"),
    "Lambda": ("1", "hysteresis parameter Lambda (< iota), eq. 2"),
    "aleph0": ("1", "initial hysteresis output aleph(0)"),
    "v0": ("1", "input at which the hysteresis memory starts"),
    "max_substep": ("s", "longest internal RK4 substep; substeps per step = ceil(h / max_substep)"),
}


_LIMIT_DOCS = {
    "v_min": "actuator limit: smallest v applied (v is clipped to [v_min, v_max] before the hysteresis)",
    "v_max": "actuator limit: largest v applied (v is clipped to [v_min, v_max] before the hysteresis)",
    "v_rate_max": "actuator limit: largest rate of change of the applied v between communication points, per s",
}


def plant_interface(desc):
    """The plant FMU's variables for a :class:`pptc.plant.PlantDescription`, in value-reference order."""
    n, units = desc.order, desc.variable_units()
    par = lambda name, unit, text: Variable(name, "parameter", "fixed", "Real", text,  # noqa: E731
                                            unit=units.get(name, unit))
    out = lambda name, text, **kw: Variable(name, "output", "continuous", "Real", text,  # noqa: E731
                                            unit=units.get(name, "1"), **kw)
    v = [Variable("v", "input", "continuous", "Real", "actuator command v, held over the step", start=0.0,
                  unit=units.get("v", "1"))]
    v += [out(f"x{i}", f"plant state x{i} (a start value sets x{i}(0), as x{i}_0 does)", initial="exact",
              depends_on=()) for i in range(1, n + 1)]
    v.append(out("y", "plant output y = x1", initial="calculated", depends_on=()))
    v.append(out("aleph", "hysteresis output aleph for the current v (direct feedthrough)", initial="calculated",
                 depends_on=("v",)))
    if desc.limits:
        v.append(out("v_applied", "v after the actuator limits, as the hysteresis gets it (direct feedthrough)",
                     initial="calculated", depends_on=("v",)))
    v += [par(name, *_PARAMETER_DOCS[name]) for name in ("hbar", "iota", "Lambda", "aleph0", "v0")]
    v += [par(f"x{i}_0", "1", f"initial state x{i}(0)") for i in range(1, n + 1)]
    v += [par(name, "1", f"parameter {name} of the plant description") for name in desc.parameters]
    v.append(par("max_substep", *_PARAMETER_DOCS["max_substep"]))
    v += [par(name, "1", _LIMIT_DOCS[name]) for name in desc.limits]
    v.append(_fmu.error_message_variable())
    return _fmu.Interface(tuple(v), extra_units=tuple(sorted(set(units.values()))))


class PlantAdapter(_fmu.Adapter):       # type: ignore[name-defined]  # the core module is loaded by name
    """The plant FMU without its FMI layer (a mixin before ``Fmi2Layer``/``Fmi3Layer``)."""

    def __init__(self, **kwargs):
        variant = {**_VARIANT, **kwargs.pop("variant", {})}
        super().__init__(**kwargs)
        desc = self.plant_description = (_core.parse_description(variant["description"], variant["fmu"])
                                         if "description" in variant else _core.example_description("example1"))
        self.modelName = variant["fmu"]
        self.description = desc.title
        n = self.order = desc.order
        # an archive's variant carries the scenario's values as its defaults (pptc.fmubuild.defaults)
        self.params = {**_core.plant_settings(desc), **variant.get("defaults", {})}
        self.v = 0.0
        self.time = 0.0
        self.plant = self._make_plant()
        interface = plant_interface(desc)
        self.register_interface(interface, self.accessors(interface))
        self.bind_accessors()
        # value reference -> index in the state, for x1..xn and y (= x1)
        self._state_index = {interface.value_reference(f"x{i}"): i - 1 for i in range(1, n + 1)}
        self._state_index[interface.value_reference("y")] = 0
        self._aleph_vr = interface.value_reference("aleph")

    # -- variables: name -> (getter, setter); v is the attribute of that name ---------------
    def accessors(self, interface):
        acc = {f"x{i + 1}": (self._state_getter(i), self._initial_state_setter(i)) for i in range(self.order)}
        acc["y"] = (self._state_getter(0), None)
        acc["aleph"] = (self._get_aleph, None)
        if self.plant_description.limits:
            acc["v_applied"] = (self._get_v_applied, None)
        acc.update({name: self.parameter_accessors(name) for name in interface.names("parameter")})
        return acc

    def _state_getter(self, i):
        return lambda: self.plant.x[i]

    def _initial_state_setter(self, i):
        """x_i has initial="exact": before initialization a host may set it; it is the initial state x_i(0)."""
        def setter(value):
            self.params[f"x{i + 1}_0"] = value
            self.plant.x[i] = float(value)
        return setter

    def _get_aleph(self):
        if not math.isfinite(self.v):
            return self.plant.aleph   # the step that uses this v will be discarded
        return self.plant.aleph_for(self.v)

    def _get_v_applied(self):
        if not math.isfinite(self.v):
            return self.plant.hysteresis.v   # the last value applied (the step that uses this v is discarded)
        return self.plant.applied_for(self.v)

    # -- compiled requests (fmus.core.Adapter) ------------------------------------------------
    def float_reader(self, vrs):
        """States and y (the master's read of x1..xn) come from the plant's state in one read (floats
        already), aleph alone from :meth:`_get_aleph`; anything else goes through the getters."""
        index = self._state_index
        if vrs and all(vr in index for vr in vrs):
            picks = [index[vr] for vr in vrs]
            if picks == list(range(self.order)):
                return lambda: list(self.plant.x)

            def read():
                x = self.plant.x
                return [x[i] for i in picks]
            return read
        if vrs == (self._aleph_vr,):
            get_aleph = self._get_aleph
            return lambda: [get_aleph()]
        return super().float_reader(vrs)

    # -- model ------------------------------------------------------------------------------
    def _make_plant(self, signs=None):
        """The plant for the current parameters (``signs``: the input gains' signs at the start, when
        restoring a state; otherwise those at the current time and x0)."""
        return _core.make_plant(self.plant_description, self.params, self.time, signs)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.time = float(start_time)

    @reporting
    def exit_initialization_mode(self):
        try:
            self.plant = self._make_plant()
        except ValueError as exc:
            _fmu.fail(self, f"invalid parameter: {exc}")

    @step_reporting
    def do_step(self, current_time, step_size):
        if not math.isfinite(self.v):
            self.log_error(f"input v = {self.v} is not finite at "
                           f"t = {current_time:.9g} s; step discarded")
            return False
        self.plant.set_input(self.v)
        try:
            x = self.plant.step(current_time, step_size)
        except _core.ControllabilityLoss as exc:
            self.log_error(f"{exc}; step from t = {current_time:.9g} s discarded")
            return False
        self.time = current_time + step_size
        if not math.isfinite(sum(x)):     # any NaN or inf makes the sum non-finite
            self.log_error(f"plant state became non-finite over the step from "
                           f"t = {current_time:.9g} s (x = {x}, v = {self.v}); step discarded")
            return False
        return True

    # -- FMU state --------------------------------------------------------------------------
    def _get_fmu_state(self):
        return {"params": dict(self.params), "v": self.v, "time": self.time,
                "plant": self.plant.get_state(), _fmu.ERROR_MESSAGE: self._get_error_message()}

    @reporting
    def _set_fmu_state(self, state):
        self.params = dict(state["params"])
        self.v, self.time = state["v"], state["time"]
        self._error_message = state.get(_fmu.ERROR_MESSAGE, "")
        self.plant = self._make_plant(state["plant"].get("gain_signs"))
        self.plant.set_state(state["plant"])



Adapter = PlantAdapter
