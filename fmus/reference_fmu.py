"""Reference FMU: a reference signal y_r(t) with an optional smoothing prefilter.

Thin adapter over :class:`pptc.reference.ReferenceGenerator`; no mathematics here (equations:
``reference/README.md``) and no FMI version: its interface (:func:`reference_interface`) is
registered by the FMI 2.0 layer (:mod:`pptc.fmus.fmi2_script`) or the FMI 3.0 layer (:mod:`pptc.fmus.fmi3_script`). Connect ``yr`` to the controller's ``yr_in`` and set the
controller's ``yr_from_input = true``.

Variables (value references in this order, stable across builds):

- no inputs;
- outputs ``yr`` (the reference: the prefilter's output yf, or the raw signal when
  ``wn = 0``), ``yr_raw`` (the unfiltered signal r), ``yr_dot`` (dy_r/dt: the filter state
  yf', or r's right-hand derivative when ``wn = 0``); none depends on an input;
  ``error_message`` (String, the last variable: why it failed, as logged; "" while all is well);
- parameters ``signal`` (Integer: 0 = sine, 1 = step, 2 = square, 3 = ramp, 4 = table, the
  last only in an FMU built with ``pptc build --reference-table``), ``amplitude``,
  ``frequency``, ``phase``, ``offset`` (sine, square; step uses amplitude and offset),
  ``step_time`` (step), ``start_time``, ``slope`` (ramp; ramp uses offset too), ``wn``,
  ``zeta`` (prefilter; ``wn = 0``: no filter), ``max_substep`` (the prefilter's RK4 substep
  bound).

The outputs at a communication point t are those of the state at t; before
``fmi2ExitInitializationMode`` they are computed from the parameters set so far (the filter at
rest on r(start), so yr = yr_raw = r(start)): a master that exchanges values during
initialization gives the controller y_r(start) for its initial band check.

Failures (see ``fmus/core.py`` for why): invalid parameters (an unknown ``signal``, a
non-finite value, ``wn < 0``, ``zeta < 0``, ``max_substep <= 0``, the table signal in an FMU
without a table) are logged and fail ``fmi2ExitInitializationMode`` (fmi2Error, fmi3Error); outputs read
before that with such parameters are NaN. A state that became non-finite during a step is
logged and discards the step (fmi2Discard, fmi3Discard) with the state left as it was at the start of the
step.

FMU state: parameters, time and the prefilter state (yf, yf'); serialized as JSON (exact for
floats). The table is part of the FMU (its variant file), not of the state.
"""

import importlib
import json
import math
from pathlib import Path
from typing import Any

# in an FMU, its variant file names the (renamed) modules this adapter wraps: read at import time, before
# they are imported; imported as pptc.fmus.reference_fmu (in-process, in tests) it wraps the package's own
# (fmus.core.wrapped)
_BUILT = None if __package__ else json.loads(Path(__file__).with_name("pptc_variant.json").read_text("utf-8"))
_fmu = importlib.import_module(_BUILT["fmucore"] if _BUILT else f"{__package__}.core")
_VARIANT, _core = _fmu.wrapped(_BUILT, __package__, fmu="PptcReference", core="reference")
Variable, reporting, step_reporting = _fmu.Variable, _fmu.reporting, _fmu.step_reporting

_SIGNAL_DOC = "signal: 0 = sine, 1 = step, 2 = square, 3 = ramp, 4 = table (only in a table FMU)"
_OUTPUTS = (("yr", "1", "reference y_r: the prefilter output yf (the raw signal when wn = 0)"),
            ("yr_raw", "1", "the unfiltered signal r(t)"),
            ("yr_dot", "1/s", "dy_r/dt: the prefilter state yf' (r's right-hand derivative when wn = 0)"))
_PARAMETERS = {  # name: (unit, default, description)
    "amplitude": ("1", 1.0, "sine, square: amplitude A; step: height of the step"),
    "frequency": ("rad/s", 1.0, "sine, square: angular frequency w (the square wave jumps every pi/w)"),
    "phase": ("rad", 0.0, "sine, square: phase phi (square: phi = pi starts on the lower level)"),
    "offset": ("1", 0.0, "sine, square: mean value; step: value before the step; ramp: value before start_time"),
    "step_time": ("s", 1.0, "step: time of the step (the upper value from step_time on)"),
    "start_time": ("s", 0.0, "ramp: time where the ramp leaves offset"),
    "slope": ("1/s", 1.0, "ramp: rate of rise after start_time"),
    "wn": ("rad/s", 0.0, "prefilter yf'' + 2 zeta wn yf' + wn^2 yf = wn^2 r: natural frequency wn (>= 0; 0 = no filter)"),
    "zeta": ("1", 1.0, "prefilter: damping zeta (>= 0; 1 = critical, no overshoot)"),
    "max_substep": ("s", _core.DEFAULT_MAX_SUBSTEP,
                    "prefilter: longest RK4 substep (also at most 0.05/wn); substeps per step = ceil(h / that)"),
}


def reference_interface():
    """The reference FMU's variables, in value-reference order (no inputs; no output depends on one)."""
    v = [Variable(name, "output", "continuous", "Real", text, unit=unit, initial="calculated", depends_on=())
         for name, unit, text in _OUTPUTS]
    v.append(Variable("signal", "parameter", "fixed", "Integer", _SIGNAL_DOC))
    v += [Variable(name, "parameter", "fixed", "Real", text, unit=unit) for name, (unit, _, text) in _PARAMETERS.items()]
    v.append(_fmu.error_message_variable())
    return _fmu.Interface(tuple(v))


class ReferenceAdapter(_fmu.Adapter):       # type: ignore[name-defined]  # the core module is loaded by name
    """The reference FMU without its FMI layer (a mixin before ``Fmi2Layer``/``Fmi3Layer``)."""

    def __init__(self, **kwargs):
        variant = {**_VARIANT, **kwargs.pop("variant", {})}
        super().__init__(**kwargs)
        self.modelName = variant["fmu"]
        rows = variant.get("table")
        self.table = _core.Table([r[0] for r in rows], [r[1] for r in rows]) if rows else None
        if self.table is None:
            self.description = "Reference signal y_r (sine, step, square, ramp) with a second-order prefilter"
        else:
            self.description = (f"Reference signal y_r from a table of {len(self.table.times)} points "
                                f"({self.table.times[0]:g}..{self.table.times[-1]:g} s, linear, held at the ends), "
                                f"or sine, step, square, ramp; with a second-order prefilter")
        self.params = {"signal": 4 if self.table is not None else 0}
        self.params.update({name: default for name, (_, default, _) in _PARAMETERS.items()})
        self.params.update(variant.get("defaults", {}))      # an archive's variant (pptc.fmubuild.defaults)
        self.time = 0.0
        self.initialized = False
        self.gen: Any = None       # the ReferenceGenerator once initialized
        self._preview = None       # (params, time, generator or None) before initialization
        interface = reference_interface()
        self.register_interface(interface, self.accessors(interface))
        self.bind_accessors()

    # -- variables: name -> (getter, setter) ------------------------------------------------
    def accessors(self, interface):
        acc = {name: (self._output_getter(name), None) for name, _, _ in _OUTPUTS}
        acc.update({name: self.parameter_accessors(name) for name in interface.names("parameter")})
        return acc

    def _output_getter(self, name):
        def getter():
            gen = self.gen if self.initialized else self._previewed()
            return getattr(gen, name) if gen is not None else float("nan")
        return getter

    def _previewed(self):
        """The generator the current parameters give at the current time (None if they are invalid)."""
        key = (tuple(self.params.items()), self.time)
        if self._preview is None or self._preview[0] != key:
            try:
                gen = self._make_generator()
            except ValueError:
                gen = None           # reported at fmi2ExitInitializationMode
            self._preview = (key, gen)
        return self._preview[1]

    # -- model ------------------------------------------------------------------------------
    def _make_generator(self):
        p = dict(self.params)
        return _core.ReferenceGenerator.from_parameters(p.pop("signal"), t0=self.time, table=self.table, **p)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.time = float(start_time)

    @reporting
    def exit_initialization_mode(self):
        try:
            self.gen = self._make_generator()
        except ValueError as exc:
            _fmu.fail(self, f"invalid parameter: {exc}")
        self.initialized = True
        self._preview = None

    @step_reporting
    def do_step(self, current_time, step_size):
        before = self.gen.get_state()
        self.gen.advance(current_time, step_size)
        if not (math.isfinite(self.gen.yf) and math.isfinite(self.gen.yfd)):
            state = self.gen.get_state()
            self.gen.set_state(before)
            self.log_error(f"prefilter state became non-finite over the step from "
                           f"t = {current_time:.9g} s (yf = {state['yf']}, yf' = {state['yfd']}); "
                           f"step discarded")
            return False
        self.time = self.gen.time
        return True

    # -- FMU state --------------------------------------------------------------------------
    def _get_fmu_state(self):
        return {"params": dict(self.params), "time": self.time, "initialized": self.initialized,
                "generator": None if self.gen is None else self.gen.get_state(),
                _fmu.ERROR_MESSAGE: self._get_error_message()}

    @reporting
    def _set_fmu_state(self, state):
        self.params = dict(state["params"])
        self.time, self.initialized = state["time"], state["initialized"]
        self._error_message = state.get(_fmu.ERROR_MESSAGE, "")
        self._preview = None
        if state["generator"] is None:
            self.gen = None
        else:
            self.gen = self._make_generator()
            self.gen.set_state(state["generator"])


Adapter = ReferenceAdapter
